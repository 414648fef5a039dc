//! `dbc/ads.dbc`, the project's own bus: it loads through can-dbc, holds
//! every message and signal of the team brief with the documented layout
//! rules (classical CAN, 11-bit ids, 8 bytes, Intel), every message carries
//! E2E_CRC (bits 0..7) and E2E_Counter (bits 8..11), and the resolutions meet
//! issue 2's requirements.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use ads_gateway::can::dbc::{ByteOrder, Database, MuxRole, ValueType, ADS_DBC};
use ads_gateway::can::e2e;
use ads_gateway::{CanFrame, CanId};
use approx::assert_abs_diff_eq;

const ARCSEC_PER_RAD: f64 = 180.0 * 3600.0 / std::f64::consts::PI;

fn ads() -> Database {
    Database::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("dbc/ads.dbc")).unwrap()
}

/// Messages and signals named in the team brief (besides the E2E pair), and
/// the calibration uncertainty frames of issue 11.
const BRIEF_MESSAGES: &[(u16, &str, &[&str])] = &[
    (0x100, "IMU_Increment_XY", &["DeltaAngleX", "DeltaAngleY"]),
    (
        0x101,
        "IMU_Increment_Z",
        &["IMU_Status", "DeltaAngleZ", "IMU_SampleIndex"],
    ),
    (
        0x102,
        "IMU_Time",
        &["IMU_Time_SampleIndex", "IMU_Time_TimeOfValidity"],
    ),
    (0x120, "ST_Quaternion_W", &["ST_QuatW"]),
    (0x121, "ST_Quaternion_X", &["ST_QuatX"]),
    (0x122, "ST_Quaternion_Y", &["ST_QuatY"]),
    (0x123, "ST_Quaternion_Z", &["ST_QuatZ"]),
    (
        0x124,
        "ST_Time",
        &["ST_Valid", "ST_NumStars", "ST_TimeOfValidity"],
    ),
    (0x128, "ST2_Quaternion_W", &["ST2_QuatW"]),
    (0x129, "ST2_Quaternion_X", &["ST2_QuatX"]),
    (0x12A, "ST2_Quaternion_Y", &["ST2_QuatY"]),
    (0x12B, "ST2_Quaternion_Z", &["ST2_QuatZ"]),
    (
        0x12C,
        "ST2_Time",
        &["ST2_Valid", "ST2_NumStars", "ST2_TimeOfValidity"],
    ),
    (0x130, "ST3_Quaternion_W", &["ST3_QuatW"]),
    (0x131, "ST3_Quaternion_X", &["ST3_QuatX"]),
    (0x132, "ST3_Quaternion_Y", &["ST3_QuatY"]),
    (0x133, "ST3_Quaternion_Z", &["ST3_QuatZ"]),
    (
        0x134,
        "ST3_Time",
        &["ST3_Valid", "ST3_NumStars", "ST3_TimeOfValidity"],
    ),
    (0x200, "ADS_Attitude_W", &["ADS_QuatW"]),
    (0x201, "ADS_Attitude_X", &["ADS_QuatX"]),
    (0x202, "ADS_Attitude_Y", &["ADS_QuatY"]),
    (0x203, "ADS_Attitude_Z", &["ADS_QuatZ"]),
    (
        0x204,
        "ADS_Attitude_Time",
        &["ADS_Mode", "ADS_TimeOfValidity", "ADS_HealthFlags"],
    ),
    (0x205, "ADS_Rate_XY", &["ADS_RateX", "ADS_RateY"]),
    (0x206, "ADS_Rate_Z", &["ADS_RateZ"]),
    (
        0x207,
        "ADS_GyroBias",
        &["ADS_BiasX", "ADS_BiasY", "ADS_BiasZ"],
    ),
    (0x208, "ADS_OrbitAngles_RollYaw", &["ADS_Roll", "ADS_Yaw"]),
    (0x209, "ADS_OrbitAngles_Pitch", &["ADS_Pitch"]),
    (
        0x20A,
        "ADS_Calibration_Alignment",
        &["ADS_CalibValid", "ADS_AlignX", "ADS_AlignY", "ADS_AlignZ"],
    ),
    (
        0x20B,
        "ADS_Calibration_Scale",
        &[
            "ADS_ScaleValid",
            "ADS_ScaleFactorError",
            "ADS_CalibrationCount",
            "ADS_CalibrationTime",
        ],
    ),
    (
        0x20C,
        "ADS_AttitudeSigma_XY",
        &["ADS_AttSigmaX", "ADS_AttSigmaY"],
    ),
    (0x20D, "ADS_AttitudeSigma_Z", &["ADS_AttSigmaZ"]),
    (
        0x20E,
        "ADS_BiasSigma",
        &["ADS_BiasSigmaX", "ADS_BiasSigmaY", "ADS_BiasSigmaZ"],
    ),
    (
        0x20F,
        "ADS_Status",
        &["ADS_StatusPage", "ADS_OutputSaturated"],
    ),
    (
        0x210,
        "ADS_Calibration_Sigma",
        &[
            "ADS_CalibSigmaValid",
            "ADS_AlignSigmaX",
            "ADS_AlignSigmaY",
            "ADS_AlignSigmaZ",
        ],
    ),
    (
        0x211,
        "ADS_Calibration_Observability",
        &[
            "ADS_CalibObservable",
            "ADS_CalibLive",
            "ADS_ScaleSigma",
            "ADS_CalibWorstSigma",
        ],
    ),
    (
        0x212,
        "ADS_Calibration_Head2Mounting",
        &[
            "ADS_Head2MountValid",
            "ADS_Head2MountX",
            "ADS_Head2MountY",
            "ADS_Head2MountZ",
        ],
    ),
    (
        0x213,
        "ADS_Calibration_Head2MountSigma",
        &[
            "ADS_Head2MountSigmaX",
            "ADS_Head2MountSigmaY",
            "ADS_Head2MountSigmaZ",
        ],
    ),
    (
        0x214,
        "ADS_Calibration_Head3Mounting",
        &[
            "ADS_Head3MountValid",
            "ADS_Head3MountX",
            "ADS_Head3MountY",
            "ADS_Head3MountZ",
        ],
    ),
    (
        0x215,
        "ADS_Calibration_Head3MountSigma",
        &[
            "ADS_Head3MountSigmaX",
            "ADS_Head3MountSigmaY",
            "ADS_Head3MountSigmaZ",
        ],
    ),
    (
        0x216,
        "ADS_Calibration_AxisScale",
        &[
            "ADS_AxisScaleValid",
            "ADS_AxisScaleX",
            "ADS_AxisScaleY",
            "ADS_AxisScaleZ",
        ],
    ),
    (
        0x217,
        "ADS_Calibration_NonOrthogonality",
        &[
            "ADS_NonOrthValid",
            "ADS_NonOrthA",
            "ADS_NonOrthB",
            "ADS_NonOrthC",
        ],
    ),
    (
        0x218,
        "ADS_Calibration_AxisScaleSigma",
        &[
            "ADS_AxisScaleSigmaValid",
            "ADS_AxisScaleSigmaX",
            "ADS_AxisScaleSigmaY",
            "ADS_AxisScaleSigmaZ",
        ],
    ),
    (
        0x219,
        "ADS_Calibration_NonOrthSigma",
        &[
            "ADS_NonOrthSigmaValid",
            "ADS_NonOrthSigmaA",
            "ADS_NonOrthSigmaB",
            "ADS_NonOrthSigmaC",
        ],
    ),
    (0x220, "ADS_Now_Attitude_W", &["ADS_NowQuatW"]),
    (0x221, "ADS_Now_Attitude_X", &["ADS_NowQuatX"]),
    (0x222, "ADS_Now_Attitude_Y", &["ADS_NowQuatY"]),
    (0x223, "ADS_Now_Attitude_Z", &["ADS_NowQuatZ"]),
    (0x224, "ADS_Now_Rate_XY", &["ADS_NowRateX", "ADS_NowRateY"]),
    (0x225, "ADS_Now_Rate_Z", &["ADS_NowRateZ"]),
    (
        0x226,
        "ADS_Now_Time",
        &[
            "ADS_NowMode",
            "ADS_NowTimeOfValidity",
            "ADS_NowPendingCorrection",
        ],
    ),
];

#[test]
fn every_brief_message_is_there_with_its_signals() {
    let database = ads();
    for (id, name, signals) in BRIEF_MESSAGES {
        let message = database
            .message_by_id(CanId::Standard(*id))
            .unwrap_or_else(|| panic!("no message with id {id:#X}"));
        assert_eq!(message.name, *name);
        for signal in *signals {
            assert!(
                message.signal(signal).is_some(),
                "{name} has no signal {signal}"
            );
        }
    }
    assert_eq!(database.messages().len(), BRIEF_MESSAGES.len());
}

#[test]
fn bus_rules_hold_for_every_message() {
    let database = ads();
    for message in database.messages() {
        let name = &message.name;
        assert!(matches!(message.id, CanId::Standard(_)), "{name}");
        assert_eq!(message.size, 8, "{name}");
        assert!(!message.is_fd, "{name}");
        assert!(message.comment.is_some(), "{name} has no CM_ BO_");
        for signal in &message.signals {
            assert_eq!(signal.byte_order(), ByteOrder::LittleEndian, "{name}");
            assert!(
                signal.comment.as_deref().is_some_and(|c| !c.is_empty()),
                "{name}.{} has no CM_ SG_",
                signal.name
            );
        }
        let crc = message.signal("E2E_CRC").unwrap();
        assert_eq!((crc.start_bit(), crc.size()), (0, 8), "{name}");
        assert_eq!(crc.value_type(), ValueType::Unsigned);
        let counter = message.signal("E2E_Counter").unwrap();
        assert_eq!((counter.start_bit(), counter.size()), (8, 4), "{name}");
        assert_eq!(counter.value_type(), ValueType::Unsigned);
    }
}

#[test]
fn builtin_is_the_file() {
    let builtin = Database::builtin_ads();
    let file = ads();
    assert_eq!(
        builtin.messages(),
        file.messages()
            .iter()
            .map(|m| {
                let mut m = m.clone();
                m.source = "dbc/ads.dbc".to_string();
                m
            })
            .collect::<Vec<_>>()
            .as_slice()
    );
}

#[test]
fn can_dbc_parses_every_statement() {
    // can-dbc has no warnings; check it kept every comment and value table
    // the file writes, i.e. nothing was skipped.
    let dbc = can_dbc::Dbc::try_from(ADS_DBC).unwrap();
    let lines_starting = |prefix: &str| {
        ADS_DBC
            .lines()
            .filter(|line| line.starts_with(prefix))
            .count()
    };
    assert_eq!(dbc.comments.len(), lines_starting("CM_ "));
    assert_eq!(dbc.value_descriptions.len(), lines_starting("VAL_ "));
    assert_eq!(dbc.messages.len(), lines_starting("BO_ "));
    let signals: usize = dbc.messages.iter().map(|m| m.signals.len()).sum();
    assert_eq!(signals, lines_starting(" SG_ "));
}

#[test]
fn resolutions_meet_issue_2() {
    let database = ads();
    let signal = |message: &str, name: &str| {
        database
            .message_by_name(message)
            .unwrap()
            .signal(name)
            .unwrap()
            .clone()
    };
    // IMU increments: 1e-4 arcsec or finer, at least +-30 deg/s at 128 Hz.
    let max_increment_arcsec = 30.0 * 3600.0 / 128.0;
    for (message, name) in [
        ("IMU_Increment_XY", "DeltaAngleX"),
        ("IMU_Increment_XY", "DeltaAngleY"),
        ("IMU_Increment_Z", "DeltaAngleZ"),
    ] {
        let s = signal(message, name);
        assert_eq!(s.unit, "arcsec");
        assert!(s.factor <= 1e-4, "{name}");
        assert!(s.min <= -max_increment_arcsec && s.max >= max_increment_arcsec);
        let range = s.raw_range();
        assert!(*range.start() as f64 * s.factor <= s.min);
        assert!(*range.end() as f64 * s.factor >= s.max - s.factor * 0.5);
    }
    // Star-tracker quaternion: 1e-3 arcsec or finer. A vector component of
    // a unit quaternion is sin(phi/2) e, so one LSB is 2 * factor rad of
    // rotation.
    for name in ["ST_QuatW", "ST_QuatX", "ST_QuatY", "ST_QuatZ"] {
        let message = format!("ST_Quaternion_{}", &name[7..]);
        let s = signal(&message, name);
        assert!(2.0 * s.factor * ARCSEC_PER_RAD <= 1e-3, "{name}");
        assert!(s.min <= -1.0 && s.max >= 1.0);
    }
}

#[test]
fn status_is_multiplexed_by_page() {
    let database = ads();
    let status = database.message_by_name("ADS_Status").unwrap();
    assert_eq!(status.multiplexor().unwrap().name, "ADS_StatusPage");
    assert_eq!(status.mux_values(), [0, 1, 2, 3, 4, 5, 6, 7]);
    assert_eq!(
        status.signal("ADS_ImuGaps").unwrap().mux(),
        MuxRole::Multiplexed(1)
    );
    // The fault pages: flags, outlier rate and the per-class fault counters.
    for (signal, page) in [
        ("ADS_FaultFlags", 4),
        ("ADS_StOutlierRate", 4),
        ("ADS_ImuRestarts", 4),
        ("ADS_ClockSteps", 5),
        ("ADS_ImuImplausible", 5),
        ("ADS_ImuStatusBad", 6),
        ("ADS_CoreRestarts", 6),
        ("ADS_OutputSaturated", 7),
    ] {
        assert_eq!(
            status.signal(signal).unwrap().mux(),
            MuxRole::Multiplexed(page),
            "{signal}"
        );
    }
    let frame = database
        .encode(
            "ADS_Status",
            &[("ADS_StatusPage", 4.0), ("ADS_FaultFlags", 5.0)],
        )
        .unwrap();
    assert_eq!(
        database.decode(&frame).unwrap().get("ADS_FaultFlags"),
        Some(5.0)
    );
    let frame = database
        .encode(
            "ADS_Status",
            &[("ADS_StatusPage", 1.0), ("ADS_ImuGaps", 42.0)],
        )
        .unwrap();
    let decoded = database.decode(&frame).unwrap();
    assert_eq!(decoded.get("ADS_ImuGaps"), Some(42.0));
    assert_eq!(decoded.get("ADS_RejectedCrc"), None);
}

#[test]
fn every_message_seals_and_checks() {
    let database = ads();
    for (n, message) in database.messages().iter().enumerate() {
        let crc = message.signal("E2E_CRC").unwrap();
        let counter = message.signal("E2E_Counter").unwrap();
        let mut payload = [0xA5u8 ^ n as u8; 8];
        e2e::seal(&mut payload, message.id, crc, counter, n as u8);
        assert_eq!(counter.decode_raw(&payload).unwrap(), (n % 16) as i64);
        let frame = CanFrame::classic(message.id, &payload).unwrap();
        assert_eq!(e2e::check(&frame, crc), Ok(()), "{}", message.name);
        let mut corrupted = payload;
        corrupted[7] ^= 0x10;
        let frame = CanFrame::classic(message.id, &corrupted).unwrap();
        assert!(e2e::check(&frame, crc).is_err(), "{}", message.name);
    }
}

/// (message, physical values, payload hex).
type Vector = (&'static str, &'static [(&'static str, f64)], &'static str);

/// Random in-range values encoded by python cantools 45.1 from dbc/ads.dbc
/// (`random.seed(20240602)`, `random.uniform(min, max)` per scaled signal,
/// `random.randint` per unscaled one, `message.encode(values, strict=True)`).
#[rustfmt::skip]
const CANTOOLS_ADS_VECTORS: &[Vector] = &[
    ("IMU_Increment_XY", &[("E2E_CRC", 138.0), ("E2E_Counter", 8.0), ("DeltaAngleX", 464.97614567364803), ("DeltaAngleY", 1079.7896613356104)], "8A3864DE48A46152"),
    ("IMU_Increment_XY", &[("E2E_CRC", 214.0), ("E2E_Counter", 10.0), ("DeltaAngleX", -448.26424453233903), ("DeltaAngleY", 282.07919703351104)], "D6BA3573375C8515"),
    ("IMU_Increment_Z", &[("E2E_CRC", 56.0), ("E2E_Counter", 15.0), ("IMU_Status", 5.0), ("DeltaAngleZ", -101.59075457416543), ("IMU_SampleIndex", 153.0)], "385F39FFE0670200"),
    ("IMU_Increment_Z", &[("E2E_CRC", 128.0), ("E2E_Counter", 15.0), ("IMU_Status", 1.0), ("DeltaAngleZ", -240.58014372727325), ("IMU_SampleIndex", 59860.0)], "801FAD94B653A703"),
    ("IMU_Time", &[("E2E_CRC", 178.0), ("E2E_Counter", 15.0), ("IMU_Time_SampleIndex", 24276.0), ("IMU_Time_TimeOfValidity", 2229049276.0)], "B20FD45EBC97DC84"),
    ("IMU_Time", &[("E2E_CRC", 11.0), ("E2E_Counter", 6.0), ("IMU_Time_SampleIndex", 22562.0), ("IMU_Time_TimeOfValidity", 1661151436.0)], "0B062258CC280363"),
    ("ST_Quaternion_W", &[("E2E_CRC", 105.0), ("E2E_Counter", 8.0), ("ST_QuatW", 0.16778289719648676)], "69087AF4BC0A0000"),
    ("ST_Quaternion_W", &[("E2E_CRC", 185.0), ("E2E_Counter", 10.0), ("ST_QuatW", 0.49257158311838656)], "B90AF64A861F0000"),
    ("ST_Quaternion_X", &[("E2E_CRC", 88.0), ("E2E_Counter", 8.0), ("ST_QuatX", 0.20349858459931736)], "5808ED1E060D0000"),
    ("ST_Quaternion_X", &[("E2E_CRC", 136.0), ("E2E_Counter", 13.0), ("ST_QuatX", 0.05657663760374709)], "880D9EF39E030000"),
    ("ST_Quaternion_Y", &[("E2E_CRC", 8.0), ("E2E_Counter", 9.0), ("ST_QuatY", -0.7121134562085687)], "0809AFBB6CD20000"),
    ("ST_Quaternion_Y", &[("E2E_CRC", 197.0), ("E2E_Counter", 9.0), ("ST_QuatY", 0.47091624641112206)], "C509E57D231E0000"),
    ("ST_Quaternion_Z", &[("E2E_CRC", 151.0), ("E2E_Counter", 7.0), ("ST_QuatZ", 0.5508005360582509)], "9707E45040230000"),
    ("ST_Quaternion_Z", &[("E2E_CRC", 204.0), ("E2E_Counter", 10.0), ("ST_QuatZ", -0.42919078771720676)], "CC0A5D2388E40000"),
    ("ST_Time", &[("E2E_CRC", 127.0), ("E2E_Counter", 8.0), ("ST_Valid", 1.0), ("ST_NumStars", 8.0), ("ST_TimeOfValidity", 3107179414.0)], "7F18080096CB33B9"),
    ("ST_Time", &[("E2E_CRC", 13.0), ("E2E_Counter", 12.0), ("ST_Valid", 1.0), ("ST_NumStars", 45.0), ("ST_TimeOfValidity", 832551672.0)], "0D1C2D00F8BA9F31"),
    ("ADS_Attitude_W", &[("E2E_CRC", 44.0), ("E2E_Counter", 2.0), ("ADS_QuatW", 0.040293799971060196)], "2C02722C94020000"),
    ("ADS_Attitude_W", &[("E2E_CRC", 157.0), ("E2E_Counter", 5.0), ("ADS_QuatW", 0.7989432514425558)], "9D05E0E221330000"),
    ("ADS_Attitude_X", &[("E2E_CRC", 204.0), ("E2E_Counter", 13.0), ("ADS_QuatX", 0.4378009015332496)], "CC0D13EE041C0000"),
    ("ADS_Attitude_X", &[("E2E_CRC", 118.0), ("E2E_Counter", 12.0), ("ADS_QuatX", 0.7499262738639063)], "760CC5CAFE2F0000"),
    ("ADS_Attitude_Y", &[("E2E_CRC", 103.0), ("E2E_Counter", 0.0), ("ADS_QuatY", 0.8962598035345308)], "670014525C390000"),
    ("ADS_Attitude_Y", &[("E2E_CRC", 68.0), ("E2E_Counter", 13.0), ("ADS_QuatY", -0.9074736447792386)], "440DA9F3EBC50000"),
    ("ADS_Attitude_Z", &[("E2E_CRC", 193.0), ("E2E_Counter", 15.0), ("ADS_QuatZ", 0.997729919136334)], "C10F97CEDA3F0000"),
    ("ADS_Attitude_Z", &[("E2E_CRC", 244.0), ("E2E_Counter", 8.0), ("ADS_QuatZ", -0.11551106903943764)], "F40876779BF80000"),
    ("ADS_Attitude_Time", &[("E2E_CRC", 3.0), ("E2E_Counter", 11.0), ("ADS_Mode", 5.0), ("ADS_TimeOfValidity", 4159779665.0), ("ADS_HealthFlags", 43977.0)], "035B5133F1F7C9AB"),
    ("ADS_Attitude_Time", &[("E2E_CRC", 66.0), ("E2E_Counter", 2.0), ("ADS_Mode", 2.0), ("ADS_TimeOfValidity", 4247748943.0), ("ADS_HealthFlags", 1613.0)], "42224F812FFD4D06"),
    ("ADS_OrbitAngles_RollYaw", &[("E2E_CRC", 131.0), ("E2E_Counter", 11.0), ("ADS_Roll", -134.153806120926), ("ADS_Yaw", -38.46795885493731)], "83BBC234335D53F1"),
    ("ADS_OrbitAngles_RollYaw", &[("E2E_CRC", 65.0), ("E2E_Counter", 4.0), ("ADS_Roll", 55.65493968377575), ("ADS_Yaw", 313.62653666121224)], "4164C34E8597A377"),
    ("ADS_OrbitAngles_Pitch", &[("E2E_CRC", 9.0), ("E2E_Counter", 1.0), ("ADS_Pitch", 44.31731367029255)], "0901739F43000000"),
    ("ADS_OrbitAngles_Pitch", &[("E2E_CRC", 68.0), ("E2E_Counter", 9.0), ("ADS_Pitch", -142.54589111240819)], "4409037E26030000"),
    ("ADS_Calibration_Scale", &[("E2E_CRC", 46.0), ("E2E_Counter", 4.0), ("ADS_ScaleValid", 0.0), ("ADS_ScaleFactorError", -0.07394045500259434), ("ADS_CalibrationCount", 142.0), ("ADS_CalibrationTime", 24370.0)], "2E04022D8F8E325F"),
    ("ADS_Calibration_Scale", &[("E2E_CRC", 19.0), ("E2E_Counter", 0.0), ("ADS_ScaleValid", 0.0), ("ADS_ScaleFactorError", -0.0767417529752963), ("ADS_CalibrationCount", 254.0), ("ADS_CalibrationTime", 1742.0)], "1300C1E68AFECE06"),
    ("ADS_AttitudeSigma_XY", &[("E2E_CRC", 63.0), ("E2E_Counter", 11.0), ("ADS_AttSigmaX", 2655.0922), ("ADS_AttSigmaY", 861.6763000000001)], "3FAB2852D9CEDE20"),
    ("ADS_AttitudeSigma_XY", &[("E2E_CRC", 90.0), ("E2E_Counter", 15.0), ("ADS_AttSigmaX", 2458.5959000000003), ("ADS_AttSigmaY", 6322.1076)], "5A7F6E7217552BF1"),
    ("ADS_AttitudeSigma_Z", &[("E2E_CRC", 69.0), ("E2E_Counter", 5.0), ("ADS_AttSigmaZ", 4198.8175)], "45054FB080020000"),
    ("ADS_AttitudeSigma_Z", &[("E2E_CRC", 133.0), ("E2E_Counter", 4.0), ("ADS_AttSigmaZ", 6030.134)], "85041C2098030000"),
    ("ADS_BiasSigma", &[("E2E_CRC", 120.0), ("E2E_Counter", 5.0), ("ADS_BiasSigmaX", 15.011800000000001), ("ADS_BiasSigmaY", 7.695), ("ADS_BiasSigmaZ", 13.840200000000001)], "78355372C9529443"),
    ("ADS_BiasSigma", &[("E2E_CRC", 28.0), ("E2E_Counter", 2.0), ("ADS_BiasSigmaX", 14.346), ("ADS_BiasSigmaY", 16.879), ("ADS_BiasSigmaZ", 23.6814)], "1C22837135E9A173"),
    ("ADS_Status", &[("E2E_CRC", 235.0), ("E2E_Counter", 2.0), ("ADS_StatusMode", 0.0), ("ADS_StatusPage", 3.0), ("ADS_TxRetries", 18360.0), ("ADS_LogDropped", 26629.0)], "EB0203B847056800"),
    ("ADS_Status", &[("E2E_CRC", 126.0), ("E2E_Counter", 4.0), ("ADS_StatusMode", 2.0), ("ADS_StatusPage", 2.0), ("ADS_StRejected", 7674.0), ("ADS_BusErrorFrames", 16766.0)], "7E2402FA1D7E4100"),
    // Star-tracker heads 2 and 3, encoded the same way with random.seed(20261215).
    ("ST2_Quaternion_W", &[("E2E_CRC", 182.0), ("E2E_Counter", 3.0), ("ST2_QuatW", -0.02974697548517402)], "B60324A018FE0000"),
    ("ST2_Quaternion_W", &[("E2E_CRC", 168.0), ("E2E_Counter", 4.0), ("ST2_QuatW", 0.5143470649562791)], "A804F40FEB200000"),
    ("ST2_Quaternion_X", &[("E2E_CRC", 33.0), ("E2E_Counter", 8.0), ("ST2_QuatX", -0.814152799000454)], "2108A9EBE4CB0000"),
    ("ST2_Quaternion_X", &[("E2E_CRC", 144.0), ("E2E_Counter", 1.0), ("ST2_QuatX", -0.5027153534699178)], "9001FB82D3DF0000"),
    ("ST2_Quaternion_Y", &[("E2E_CRC", 55.0), ("E2E_Counter", 13.0), ("ST2_QuatY", 0.5880696100223826)], "370DB8EEA2250000"),
    ("ST2_Quaternion_Y", &[("E2E_CRC", 76.0), ("E2E_Counter", 14.0), ("ST2_QuatY", -0.34186600511930676)], "4C0E0CDE1EEA0000"),
    ("ST2_Quaternion_Z", &[("E2E_CRC", 145.0), ("E2E_Counter", 2.0), ("ST2_QuatZ", 0.05228321343022979)], "9102B19B58030000"),
    ("ST2_Quaternion_Z", &[("E2E_CRC", 98.0), ("E2E_Counter", 8.0), ("ST2_QuatZ", 0.4177247503661845)], "62089700BC1A0000"),
    ("ST2_Time", &[("E2E_CRC", 199.0), ("E2E_Counter", 4.0), ("ST2_Valid", 1.0), ("ST2_NumStars", 186.0), ("ST2_TimeOfValidity", 3799758323.0)], "C714BA00F3B57BE2"),
    ("ST2_Time", &[("E2E_CRC", 215.0), ("E2E_Counter", 7.0), ("ST2_Valid", 0.0), ("ST2_NumStars", 121.0), ("ST2_TimeOfValidity", 805186982.0)], "D7077900A62DFE2F"),
    ("ST3_Quaternion_W", &[("E2E_CRC", 40.0), ("E2E_Counter", 13.0), ("ST3_QuatW", -0.012548185978667803)], "280D186932FF0000"),
    ("ST3_Quaternion_W", &[("E2E_CRC", 57.0), ("E2E_Counter", 15.0), ("ST3_QuatW", 0.3654769914343263)], "390F9BF963170000"),
    ("ST3_Quaternion_X", &[("E2E_CRC", 37.0), ("E2E_Counter", 4.0), ("ST3_QuatX", 0.34251930338973446)], "250416D6EB150000"),
    ("ST3_Quaternion_X", &[("E2E_CRC", 138.0), ("E2E_Counter", 1.0), ("ST3_QuatX", 0.8892127761713331)], "8A01B4DCE8380000"),
    ("ST3_Quaternion_Y", &[("E2E_CRC", 44.0), ("E2E_Counter", 15.0), ("ST3_QuatY", 0.6732112660716314)], "2C0FB5E4152B0000"),
    ("ST3_Quaternion_Y", &[("E2E_CRC", 236.0), ("E2E_Counter", 1.0), ("ST3_QuatY", 0.5169299753270684)], "EC01776115210000"),
    ("ST3_Quaternion_Z", &[("E2E_CRC", 67.0), ("E2E_Counter", 1.0), ("ST3_QuatZ", 0.6164121837599403)], "4301174C73270000"),
    ("ST3_Quaternion_Z", &[("E2E_CRC", 165.0), ("E2E_Counter", 8.0), ("ST3_QuatZ", -0.6514341467576719)], "A50827E74ED60000"),
    ("ST3_Time", &[("E2E_CRC", 144.0), ("E2E_Counter", 11.0), ("ST3_Valid", 0.0), ("ST3_NumStars", 157.0), ("ST3_TimeOfValidity", 3692005383.0)], "900B9D0007880FDC"),
    ("ST3_Time", &[("E2E_CRC", 20.0), ("E2E_Counter", 9.0), ("ST3_Valid", 0.0), ("ST3_NumStars", 227.0), ("ST3_TimeOfValidity", 1864788730.0)], "1409E300FA6A266F"),
    ("ADS_Now_Attitude_W", &[("E2E_CRC", 16.0), ("E2E_Counter", 13.0), ("ADS_NowQuatW", -0.034876650898288286)], "100DB994C4FD0000"),
    ("ADS_Now_Attitude_W", &[("E2E_CRC", 7.0), ("E2E_Counter", 6.0), ("ADS_NowQuatW", -0.0748389838141017)], "07068DD635FB0000"),
    ("ADS_Now_Attitude_X", &[("E2E_CRC", 251.0), ("E2E_Counter", 8.0), ("ADS_NowQuatX", 0.30694506780235153)], "FB08EDFCA4130000"),
    ("ADS_Now_Attitude_X", &[("E2E_CRC", 82.0), ("E2E_Counter", 1.0), ("ADS_NowQuatX", 0.04133871927984911)], "5201284BA5020000"),
    ("ADS_Now_Attitude_Y", &[("E2E_CRC", 167.0), ("E2E_Counter", 2.0), ("ADS_NowQuatY", -0.5000066466271993)], "A7021FE4FFDF0000"),
    ("ADS_Now_Attitude_Y", &[("E2E_CRC", 184.0), ("E2E_Counter", 1.0), ("ADS_NowQuatY", -0.15920759945867902)], "B801EE8ACFF50000"),
    ("ADS_Now_Attitude_Z", &[("E2E_CRC", 71.0), ("E2E_Counter", 11.0), ("ADS_NowQuatZ", -0.23678802816176425)], "470B0777D8F00000"),
    ("ADS_Now_Attitude_Z", &[("E2E_CRC", 145.0), ("E2E_Counter", 8.0), ("ADS_NowQuatZ", -0.08633769788338874)], "9108737179FA0000"),
    ("ADS_Now_Time", &[("E2E_CRC", 122.0), ("E2E_Counter", 10.0), ("ADS_NowMode", 14.0), ("ADS_NowTimeOfValidity", 1872738711.0), ("ADS_NowPendingCorrection", 4.2593933324731506)], "7AEA97B99F6FA310"),
    ("ADS_Now_Time", &[("E2E_CRC", 166.0), ("E2E_Counter", 5.0), ("ADS_NowMode", 7.0), ("ADS_NowTimeOfValidity", 4165189048.0), ("ADS_NowPendingCorrection", 15.621840257308417)], "A675B8BD43F8063D"),
    // Rows of the messages whose layout issue 11 changed or added (rates, bias,
    // alignment, the calibration 1σ and observability frames, status page 7),
    // encoded the same way with random.seed(20261216).
    ("ADS_Rate_XY", &[("E2E_CRC", 39.0), ("E2E_Counter", 14.0), ("ADS_RateX", -198085.05829404792), ("ADS_RateY", 34486.47212368029)], "276EF01BEDD1270D"),
    ("ADS_Rate_XY", &[("E2E_CRC", 254.0), ("E2E_Counter", 15.0), ("ADS_RateX", -229298.97349753528), ("ADS_RateY", -167410.53219610386)], "FE7FE121EA5023C0"),
    ("ADS_Rate_Z", &[("E2E_CRC", 25.0), ("E2E_Counter", 14.0), ("ADS_RateZ", 2176.079240785155)], "190E085203000000"),
    ("ADS_Rate_Z", &[("E2E_CRC", 157.0), ("E2E_Counter", 13.0), ("ADS_RateZ", 151006.42729060672)], "9D0DE36AE6000000"),
    // ADS_GyroBias at 0.004″/s LSB, encoded the same way with random.seed(20261217).
    ("ADS_GyroBias", &[("E2E_CRC", 42.0), ("E2E_Counter", 10.0), ("ADS_BiasX", -55.99006923552571), ("ADS_BiasY", -234.123611093168), ("ADS_BiasZ", -64.71437278073114)], "2A2A95BC6B633370"),
    ("ADS_GyroBias", &[("E2E_CRC", 16.0), ("E2E_Counter", 10.0), ("ADS_BiasX", -241.62494591779767), ("ADS_BiasY", 159.66687471612352), ("ADS_BiasZ", -226.10010558736434)], "10AA40B17DD3CC48"),
    ("ADS_Calibration_Alignment", &[("E2E_CRC", 213.0), ("E2E_Counter", 1.0), ("ADS_CalibValid", 0.0), ("ADS_AlignX", -519.0289945591835), ("ADS_AlignY", -353.2952381367057), ("ADS_AlignZ", -372.95455726990417)], "D521A8A67FDD28B7"),
    ("ADS_Calibration_Alignment", &[("E2E_CRC", 196.0), ("E2E_Counter", 3.0), ("ADS_CalibValid", 1.0), ("ADS_AlignX", 421.7511966952926), ("ADS_AlignY", -596.610667301532), ("ADS_AlignZ", -588.574623182423)], "C4F397D4BCC50B8D"),
    ("ADS_Calibration_Sigma", &[("E2E_CRC", 224.0), ("E2E_Counter", 5.0), ("ADS_CalibSigmaValid", 1.0), ("ADS_AlignSigmaX", 53.78291797049359), ("ADS_AlignSigmaY", 60.41920812742095), ("ADS_AlignSigmaZ", 9.099255572067566)], "E01517D203EC8B23"),
    ("ADS_Calibration_Sigma", &[("E2E_CRC", 8.0), ("E2E_Counter", 11.0), ("ADS_CalibSigmaValid", 0.0), ("ADS_AlignSigmaX", 9.754775937203318), ("ADS_AlignSigmaY", 28.12141681513087), ("ADS_AlignSigmaZ", 11.596464379857492)], "080B1B26D96D4C2D"),
    ("ADS_Calibration_Observability", &[("E2E_CRC", 241.0), ("E2E_Counter", 14.0), ("ADS_CalibObservable", 1.0), ("ADS_ScaleSigma", 0.0008955191868277265), ("ADS_CalibWorstSigma", 1572.5320504437057)], "F11E38A58809F3EF"),
    ("ADS_Calibration_Observability", &[("E2E_CRC", 3.0), ("E2E_Counter", 2.0), ("ADS_CalibObservable", 1.0), ("ADS_ScaleSigma", 0.00027017750490898476), ("ADS_CalibWorstSigma", 307.73690295965713)], "0312CF3929F9F42E"),
    // The heads' mounting frames (issue 11, item 5), encoded the same way with
    // random.seed(20261225).
    ("ADS_Calibration_Head2Mounting", &[("E2E_CRC", 201.0), ("E2E_Counter", 2.0), ("ADS_Head2MountValid", 1.0), ("ADS_Head2MountX", 345.28545322593584), ("ADS_Head2MountY", -253.0229019449738), ("ADS_Head2MountZ", 181.60845891345605)], "C932DC904AE77823"),
    ("ADS_Calibration_Head2Mounting", &[("E2E_CRC", 178.0), ("E2E_Counter", 8.0), ("ADS_Head2MountValid", 0.0), ("ADS_Head2MountX", -103.10230472477758), ("ADS_Head2MountY", 380.14722081839875), ("ADS_Head2MountZ", 565.8692480286701)], "B248F7FA1FA5856E"),
    ("ADS_Calibration_Head2MountSigma", &[("E2E_CRC", 124.0), ("E2E_Counter", 6.0), ("ADS_Head2MountSigmaX", 39.86463252610324), ("ADS_Head2MountSigmaY", 17.988181765609408), ("ADS_Head2MountSigmaZ", 46.02560872539116)], "7C06B99B4446CAB3"),
    ("ADS_Calibration_Head2MountSigma", &[("E2E_CRC", 176.0), ("E2E_Counter", 14.0), ("ADS_Head2MountSigmaX", 12.67236691271508), ("ADS_Head2MountSigmaY", 50.23461674778335), ("ADS_Head2MountSigmaZ", 58.339619077888564)], "B00E80313BC4E4E3"),
    ("ADS_Calibration_Head3Mounting", &[("E2E_CRC", 94.0), ("E2E_Counter", 14.0), ("ADS_Head3MountValid", 0.0), ("ADS_Head3MountX", 580.7543345231128), ("ADS_Head3MountY", 593.1730417985219), ("ADS_Head3MountZ", 540.7382307381175)], "5E6E5B5CED399D69"),
    ("ADS_Calibration_Head3Mounting", &[("E2E_CRC", 252.0), ("E2E_Counter", 9.0), ("ADS_Head3MountValid", 0.0), ("ADS_Head3MountX", 452.1100174369825), ("ADS_Head3MountY", -27.526976839171994), ("ADS_Head3MountZ", 617.4783656340081)], "FC6913D64F7D9A78"),
    ("ADS_Calibration_Head3MountSigma", &[("E2E_CRC", 169.0), ("E2E_Counter", 9.0), ("ADS_Head3MountSigmaX", 64.39752479493393), ("ADS_Head3MountSigmaY", 34.514422469082845), ("ADS_Head3MountSigmaZ", 7.626168467396558)], "A9098EFBD286CA1D"),
    ("ADS_Calibration_Head3MountSigma", &[("E2E_CRC", 152.0), ("E2E_Counter", 4.0), ("ADS_Head3MountSigmaX", 22.60579802905904), ("ADS_Head3MountSigmaY", 60.633088880051076), ("ADS_Head3MountSigmaZ", 32.30659751029412)], "98044E58D9EC337E"),
    // ADS_CalibLive (bit 13, the filter's live progress) added: the second
    // ADS_Calibration_Observability row above with it set.
    ("ADS_Calibration_Observability", &[("E2E_CRC", 3.0), ("E2E_Counter", 2.0), ("ADS_CalibObservable", 1.0), ("ADS_CalibLive", 1.0), ("ADS_ScaleSigma", 0.00027017750490898476), ("ADS_CalibWorstSigma", 307.73690295965713)], "0332CF3929F9F42E"),
    ("ADS_Now_Rate_XY", &[("E2E_CRC", 112.0), ("E2E_Counter", 9.0), ("ADS_NowRateX", -37356.48373342055), ("ADS_NowRateY", -92705.16261882256)], "7009FA6F3CC3A2DC"),
    ("ADS_Now_Rate_XY", &[("E2E_CRC", 203.0), ("E2E_Counter", 8.0), ("ADS_NowRateX", -329035.05641301104), ("ADS_NowRateY", 10762.08810381667)], "CBE8EA9E60FC1A04"),
    ("ADS_Now_Rate_Z", &[("E2E_CRC", 56.0), ("E2E_Counter", 5.0), ("ADS_NowRateZ", 163820.41666310834)], "38055AF8F9000000"),
    ("ADS_Now_Rate_Z", &[("E2E_CRC", 90.0), ("E2E_Counter", 0.0), ("ADS_NowRateZ", 204557.9134562611)], "5A006F2138010000"),
    ("ADS_Status", &[("E2E_CRC", 114.0), ("E2E_Counter", 15.0), ("ADS_StatusMode", 15.0), ("ADS_StatusPage", 7.0), ("ADS_OutputSaturated", 8736.0)], "72FF072022000000"),
    // The full gyro model's frames (issue 11), encoded the same way with
    // random.seed(20261226).
    ("ADS_Calibration_AxisScale", &[("E2E_CRC", 81.0), ("E2E_Counter", 3.0), ("ADS_AxisScaleValid", 1.0), ("ADS_AxisScaleX", -0.001312926614123429), ("ADS_AxisScaleY", 0.00013645261948627653), ("ADS_AxisScaleZ", 0.0009658739493589473)], "51B32D73AA82BA25"),
    ("ADS_Calibration_AxisScale", &[("E2E_CRC", 39.0), ("E2E_Counter", 6.0), ("ADS_AxisScaleValid", 0.0), ("ADS_AxisScaleX", -0.0007971948515535922), ("ADS_AxisScaleY", 0.0023576656978867277), ("ADS_AxisScaleZ", 0.0006687814652845412)], "270637780C2E201A"),
    ("ADS_Calibration_NonOrthogonality", &[("E2E_CRC", 22.0), ("E2E_Counter", 14.0), ("ADS_NonOrthValid", 1.0), ("ADS_NonOrthA", 528.5607411238251), ("ADS_NonOrthB", 268.0951072974641), ("ADS_NonOrthC", -643.1181903434677)], "161ECF992E1A6482"),
    ("ADS_Calibration_NonOrthogonality", &[("E2E_CRC", 214.0), ("E2E_Counter", 3.0), ("ADS_NonOrthValid", 0.0), ("ADS_NonOrthA", 75.06724140051006), ("ADS_NonOrthB", -541.5404983783097), ("ADS_NonOrthC", 457.1639777442823)], "D663AA831D4B4A59"),
    ("ADS_Calibration_AxisScaleSigma", &[("E2E_CRC", 92.0), ("E2E_Counter", 4.0), ("ADS_AxisScaleSigmaValid", 0.0), ("ADS_AxisScaleSigmaX", 0.0002911032981151453), ("ADS_AxisScaleSigmaY", 9.780842173292389e-05), ("ADS_AxisScaleSigmaZ", 0.000890028202580895)], "5CC4364E8D89D5AD"),
    ("ADS_Calibration_AxisScaleSigma", &[("E2E_CRC", 112.0), ("E2E_Counter", 0.0), ("ADS_AxisScaleSigmaValid", 0.0), ("ADS_AxisScaleSigmaX", 0.0012149660820683127), ("ADS_AxisScaleSigmaY", 0.0011264633640821354), ("ADS_AxisScaleSigmaZ", 0.0009914831359314564)], "702053BB016EA6C1"),
    ("ADS_Calibration_NonOrthSigma", &[("E2E_CRC", 115.0), ("E2E_Counter", 4.0), ("ADS_NonOrthSigmaValid", 1.0), ("ADS_NonOrthSigmaA", 31.47750663524907), ("ADS_NonOrthSigmaB", 87.17167774292712), ("ADS_NonOrthSigmaC", 104.09221993226988)], "73D45E0F21554ECB"),
    ("ADS_Calibration_NonOrthSigma", &[("E2E_CRC", 141.0), ("E2E_Counter", 6.0), ("ADS_NonOrthSigmaValid", 0.0), ("ADS_NonOrthSigmaA", 66.07641453965257), ("ADS_NonOrthSigmaB", 63.53289910208073), ("ADS_NonOrthSigmaC", 18.94209153232307)], "8D8643600B3EFF24"),
];

fn hex(text: &str) -> Vec<u8> {
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn cantools_frames_of_ads_dbc_match() {
    let database = ads();
    for (message, values, bytes) in CANTOOLS_ADS_VECTORS {
        let expected = hex(bytes);
        let frame = database.encode(message, values).unwrap();
        assert_eq!(frame.data(), expected.as_slice(), "{message}");
        let decoded = database.decode(&frame).unwrap();
        for (name, value) in *values {
            let signal = decoded.message.signal(name).unwrap();
            assert_abs_diff_eq!(
                decoded.get(name).unwrap(),
                *value,
                epsilon = 0.5 * signal.factor
            );
        }
    }
    for message in database.messages() {
        let rows = CANTOOLS_ADS_VECTORS
            .iter()
            .filter(|(name, _, _)| *name == message.name)
            .count();
        assert!(rows >= 2, "{}: {rows} cantools rows", message.name);
    }
}
