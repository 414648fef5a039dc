//! `dbc/ads.dbc`, the project's own bus: it loads through can-dbc, holds
//! every message and signal of the team brief with the documented layout
//! rules (classical CAN, 11-bit ids, 8 bytes, Intel), every message carries
//! E2E_CRC (bits 0..7) and E2E_Counter (bits 8..11), and the resolutions meet
//! issue 2's requirements.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use ads_gateway::dbc::{ByteOrder, Database, MuxRole, ValueType, ADS_DBC};
use ads_gateway::{e2e, CanFrame, CanId};

const ARCSEC_PER_RAD: f64 = 180.0 * 3600.0 / std::f64::consts::PI;

fn ads() -> Database {
    Database::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("dbc/ads.dbc")).unwrap()
}

/// Messages and signals named in the team brief (besides the E2E pair).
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
    (0x20F, "ADS_Status", &["ADS_StatusPage"]),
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
    assert_eq!(status.mux_values(), [0, 1, 2, 3]);
    assert_eq!(
        status.signal("ADS_ImuGaps").unwrap().mux(),
        MuxRole::Multiplexed(1)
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
