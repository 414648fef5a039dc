//! Every output signal of `dbc/ads.dbc` covers what the estimator can
//! produce (issue 11): the extreme value of each, derived here from the
//! configuration's checked limits (the same derivation its DBC comment
//! gives), goes through the gateway's `OutputEncoder` and decodes back within
//! half an LSB with no saturation counted; a value beyond the range goes out
//! at the range end and is counted (`clamped_values`, which the status sends
//! as `ADS_OutputSaturated`). Python cantools decodes every frame the test
//! made to the same values as our codec (without python3 + cantools this
//! test FAILS and says so; scripts/test pip-installs cantools).
//!
//! Signals that are raw integers (mode, times of validity, health and fault
//! flags, counters) have no physical range to leave: their extremes (all
//! bits set) round-trip and counters saturate at their documented maximum.
//! A unit quaternion's components cannot leave [-1, 1].

#![allow(clippy::unwrap_used)]

use std::io::Write;
use std::process::{Command, Stdio};

use ads_gateway::can::dbc::Database;
use ads_gateway::estimator::calibration::gyro_model::{to_row_major, GyroModel};
use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::imu::compensation::Compensation;
use ads_gateway::estimator::output::output_predictor::CurrentAttitude;
use ads_gateway::estimator::types::{
    AttitudeOutput, Calibration, CalibrationProgress, CalibrationUncertainty, GyroMatrixSigma,
    HeadMountingError, HealthFlags, Mode,
};
use ads_gateway::gateway::mapping::OutputMapping;
use ads_gateway::gateway::output_encoder::{FaultFlags, OutputEncoder, StatusReport};
use ads_gateway::gateway::state_file::{MAX_MISALIGNMENT_RAD, MAX_SCALE_ERROR};
use ads_gateway::units::{ARCSEC, DEG};
use ads_gateway::CanFrame;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Upper bounds the configuration checks (src/estimator/config/validate.rs).
const MAX_STAR_NOISE_ARCSEC: f64 = 3600.0;
const MAX_FILTER_SIGMA_ARCSEC: f64 = 60.0;
/// ADS_NowPendingCorrection has no derived bound (see the report): its range
/// end, less a quarter LSB.
const PENDING_END_ARCSEC: f64 = 65.535 - 0.25e-3;

/// The extremes, SI, derived from the default configuration and the
/// limits it and the state file check.
struct Extremes {
    rate: f64,
    bias: f64,
    attitude_sigma: f64,
    bias_sigma: f64,
    misalignment: f64,
    calibration_sigma: f64,
    head_mounting: f64,
    head_mounting_sigma: f64,
    /// Full gyro model: s_i − m̂, the non-orthogonality, and their σ.
    axis_scale: f64,
    nonorthogonality: f64,
    axis_scale_sigma: f64,
    nonorthogonality_sigma: f64,
}

fn extremes(db: &Database) -> Extremes {
    let c = EstimatorConfig::paper();
    let signal = |message: &str, signal: &str| {
        db.message_by_name(message)
            .unwrap()
            .signal(signal)
            .unwrap()
            .clone()
    };
    let signal_max = |message: &str, name: &str| signal(message, name).max;
    // The largest increment the input bus carries, per gyro axis, at T_q.
    let gyro_axis_max = signal_max("IMU_Increment_XY", "DeltaAngleX") * ARCSEC / c.imu.period_s;
    let bias_3sigma = 3.0 * c.imu.initial_bias_sigma_arcsec_per_s * ARCSEC;
    // Compensation: (1+m)⁻¹ S^Δᵀ; Δ couples the other two axes in.
    let rate = gyro_axis_max * (1.0 + 2f64.sqrt() * MAX_MISALIGNMENT_RAD) / (1.0 - MAX_SCALE_ERROR)
        + bias_3sigma;
    let gate = c.gating.maneuver_rate_deg_per_s * DEG;
    // No configured limit keeps Δ inside the range (the comment of
    // ADS_AlignX says why it suffices): its end, less a quarter LSB so the
    // f64 unit conversion cannot step over it.
    let align = signal("ADS_Calibration_Alignment", "ADS_AlignX");
    let misalignment = (align.max - 0.25 * align.factor) * ARCSEC;
    // Nor does one keep a head's mounting error inside its range (the
    // comment of ADS_Head2MountX says what it covers): its end likewise.
    let mount = signal("ADS_Calibration_Head2Mounting", "ADS_Head2MountX");
    let head_mounting = (mount.max - 0.25 * mount.factor) * ARCSEC;
    // Nor the full model's per-axis scale about m̂ or its non-orthogonality
    // (the comments of ADS_AxisScaleX and ADS_NonOrthA say what they
    // cover): their ends likewise.
    let axis = signal("ADS_Calibration_AxisScale", "ADS_AxisScaleX");
    let axis_scale = axis.max - 0.25 * axis.factor;
    let nonorth = signal("ADS_Calibration_NonOrthogonality", "ADS_NonOrthA");
    let nonorthogonality = (nonorth.max - 0.25 * nonorth.factor) * ARCSEC;
    // Their σ: J P Jᵀ with |row of J| ≈ (1 + m)² for s_i and √2 (1 + m)²
    // for a, b, c (a sum of two elements of N), P_cc ≤ σ_worst² when
    // accepted.
    let growth = (1.0 + MAX_SCALE_ERROR).powi(2);
    let axis_scale_sigma = MAX_FILTER_SIGMA_ARCSEC * ARCSEC * growth;
    let nonorthogonality_sigma = 2f64.sqrt() * axis_scale_sigma;
    // Before a calibration the bias absorbs (m + Δ)·ω at the update rate.
    let bias = (MAX_SCALE_ERROR + misalignment) * gate + bias_3sigma;
    let k = &c.compensation;
    let absorbed_sigma = (k.scale_sigma_uncalibrated
        + 2f64.sqrt() * k.misalignment_sigma_uncalibrated_arcsec * ARCSEC)
        * gate;
    let bias_sigma = (c.imu.initial_bias_sigma_arcsec_per_s * ARCSEC).hypot(absorbed_sigma);
    Extremes {
        rate,
        bias,
        attitude_sigma: MAX_STAR_NOISE_ARCSEC * ARCSEC,
        bias_sigma,
        misalignment,
        calibration_sigma: MAX_FILTER_SIGMA_ARCSEC * ARCSEC,
        head_mounting,
        // The mounting error is constant in the filter: its σ only falls
        // from the prior.
        head_mounting_sigma: c.calibration.filter_head_mounting_sigma_arcsec * ARCSEC,
        axis_scale,
        nonorthogonality,
        axis_scale_sigma,
        nonorthogonality_sigma,
    }
}

/// The encoder of a three-head, full-gyro-model configuration: every
/// calibration frame.
fn encoder(db: &Database) -> OutputEncoder {
    OutputEncoder::new(OutputMapping::default().resolve(db, "ads.dbc").unwrap())
        .with_star_heads(3)
        .with_gyro_model(GyroModel::Full)
}

fn output(
    q: UnitQuaternion<f64>,
    rate: f64,
    bias: f64,
    sigma: (f64, f64),
    angles: [f64; 3],
) -> AttitudeOutput {
    AttitudeOutput {
        tov: 4294.967295,
        q_inertial_to_body: q,
        omega_body: Vector3::new(rate, -rate, rate),
        bias_g: Vector3::new(-bias, bias, -bias),
        attitude_sigma_body: Vector3::repeat(sigma.0),
        bias_sigma_body: Vector3::repeat(sigma.1),
        roll_yaw_pitch_orbital: angles,
        mode: Mode::Degraded,
        health: HealthFlags(u16::MAX),
    }
}

fn current(q: UnitQuaternion<f64>, rate: f64, pending: f64) -> CurrentAttitude {
    CurrentAttitude {
        tov: 4294.967295,
        q_inertial_to_body: q,
        omega_body: Vector3::new(-rate, rate, -rate),
        pending_correction: pending,
        mode: Mode::Degraded,
    }
}

/// `mounting`: (ε, σ) of heads 2 and 3, ε = (ε, −ε, ε) for head 2 and its
/// negative for head 3.
fn calibration(delta: f64, m: f64, sigma: f64, mounting: (f64, f64)) -> Calibration {
    let (epsilon, mounting_sigma) = mounting;
    let head = |e: f64| {
        Some(HeadMountingError {
            error: [e, -e, e],
            sigma: [mounting_sigma; 3],
        })
    };
    Calibration {
        misalignment: [delta, -delta, delta],
        scale_error: m,
        accepted_at: 65535.0,
        count: 255,
        uncertainty: Some(CalibrationUncertainty {
            misalignment_sigma: [sigma; 3],
            scale_error_sigma: sigma,
            worst_sigma: sigma,
            gyro_matrix_sigma: None,
        }),
        gyro_matrix: None,
        head_mounting: [head(epsilon), head(-epsilon)],
    }
}

/// `cal` with the full gyro matrix M = T·S^Δ (Δ the calibration's): T_ii =
/// 1 + m̂ + (s, −s, s)_i about the calibration's m̂ (the encoder sends s_i
/// minus the m̂ it is given), non-orthogonality (n, −n, n), and the σ's.
fn with_full_model(mut cal: Calibration, s: f64, n: f64, sigmas: (f64, f64)) -> Calibration {
    let m = cal.scale_error;
    let mut t = Matrix3::from_diagonal(&Vector3::new(1.0 + m + s, 1.0 + m - s, 1.0 + m + s));
    t[(1, 0)] = n * t[(0, 0)];
    t[(2, 0)] = -n * t[(0, 0)];
    t[(2, 1)] = n * t[(1, 1)];
    let delta = Vector3::from(cal.misalignment);
    cal.gyro_matrix = Some(to_row_major(
        &(t * Compensation::misalignment_matrix(&delta)),
    ));
    if let Some(u) = cal.uncertainty.as_mut() {
        u.gyro_matrix_sigma = Some(GyroMatrixSigma {
            scale_per_axis: [sigmas.0; 3],
            nonorthogonality: [sigmas.1; 3],
        });
    }
    cal
}

/// Every frame of one delayed group, one current-time group and one
/// calibration group.
fn frames(
    enc: &mut OutputEncoder,
    attitude: &AttitudeOutput,
    now: &CurrentAttitude,
    cal: &Calibration,
) -> Vec<CanFrame> {
    let mut out = Vec::new();
    enc.encode_attitude(attitude, &mut out).unwrap();
    enc.encode_current(now, &mut out).unwrap();
    enc.encode_calibration(Some(cal), None, &mut out).unwrap();
    out
}

/// (message, signal, value) of every decoded signal.
fn decode_all(db: &Database, frames: &[CanFrame]) -> Vec<(String, String, f64)> {
    frames
        .iter()
        .flat_map(|f| {
            let d = db.decode(f).unwrap();
            d.signals
                .iter()
                .map(|(s, v)| (d.message.name.clone(), s.name.clone(), *v))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Our value of `signal` against the expected physical value, within half
/// an LSB (the 1e-9 share absorbs f64 rounding).
fn assert_decodes(db: &Database, decoded: &[(String, String, f64)], signal: &str, expected: f64) {
    let (message, _, value) = decoded
        .iter()
        .find(|(_, s, _)| s == signal)
        .unwrap_or_else(|| panic!("no {signal} decoded"));
    let factor = db
        .message_by_name(message)
        .unwrap()
        .signal(signal)
        .unwrap()
        .factor;
    assert!(
        (value - expected).abs() <= 0.5 * factor * (1.0 + 1e-9),
        "{message}.{signal}: expected {expected}, decoded {value} (LSB {factor})"
    );
}

/// The physical (not raw-integer) output signals and the value each must
/// decode to, in DBC units, for the group made from `e` with `sign`.
fn physical_expectations(e: &Extremes, sign: f64) -> Vec<(&'static str, f64)> {
    let a = 1.0 / ARCSEC;
    let s = sign;
    vec![
        ("ADS_RateX", s * e.rate * a),
        ("ADS_RateY", -s * e.rate * a),
        ("ADS_RateZ", s * e.rate * a),
        ("ADS_NowRateX", -s * e.rate * a),
        ("ADS_NowRateY", s * e.rate * a),
        ("ADS_NowRateZ", -s * e.rate * a),
        ("ADS_BiasX", -s * e.bias * a),
        ("ADS_BiasY", s * e.bias * a),
        ("ADS_BiasZ", -s * e.bias * a),
        ("ADS_AttSigmaX", e.attitude_sigma * a),
        ("ADS_AttSigmaY", e.attitude_sigma * a),
        ("ADS_AttSigmaZ", e.attitude_sigma * a),
        ("ADS_BiasSigmaX", e.bias_sigma * a),
        ("ADS_BiasSigmaY", e.bias_sigma * a),
        ("ADS_BiasSigmaZ", e.bias_sigma * a),
        ("ADS_Roll", s * 90.0),
        ("ADS_Yaw", s * 180.0),
        ("ADS_Pitch", s * 180.0),
        ("ADS_AlignX", s * e.misalignment * a),
        ("ADS_AlignY", -s * e.misalignment * a),
        ("ADS_AlignZ", s * e.misalignment * a),
        ("ADS_ScaleFactorError", s * MAX_SCALE_ERROR),
        ("ADS_AlignSigmaX", e.calibration_sigma * a),
        ("ADS_AlignSigmaY", e.calibration_sigma * a),
        ("ADS_AlignSigmaZ", e.calibration_sigma * a),
        ("ADS_ScaleSigma", e.calibration_sigma),
        ("ADS_CalibWorstSigma", e.calibration_sigma * a),
        ("ADS_Head2MountX", s * e.head_mounting * a),
        ("ADS_Head2MountY", -s * e.head_mounting * a),
        ("ADS_Head2MountZ", s * e.head_mounting * a),
        ("ADS_Head3MountX", -s * e.head_mounting * a),
        ("ADS_Head3MountY", s * e.head_mounting * a),
        ("ADS_Head3MountZ", -s * e.head_mounting * a),
        ("ADS_Head2MountSigmaX", e.head_mounting_sigma * a),
        ("ADS_Head2MountSigmaY", e.head_mounting_sigma * a),
        ("ADS_Head2MountSigmaZ", e.head_mounting_sigma * a),
        ("ADS_Head3MountSigmaX", e.head_mounting_sigma * a),
        ("ADS_Head3MountSigmaY", e.head_mounting_sigma * a),
        ("ADS_Head3MountSigmaZ", e.head_mounting_sigma * a),
        ("ADS_AxisScaleX", s * e.axis_scale),
        ("ADS_AxisScaleY", -s * e.axis_scale),
        ("ADS_AxisScaleZ", s * e.axis_scale),
        ("ADS_NonOrthA", s * e.nonorthogonality * a),
        ("ADS_NonOrthB", -s * e.nonorthogonality * a),
        ("ADS_NonOrthC", s * e.nonorthogonality * a),
        ("ADS_AxisScaleSigmaX", e.axis_scale_sigma),
        ("ADS_AxisScaleSigmaY", e.axis_scale_sigma),
        ("ADS_AxisScaleSigmaZ", e.axis_scale_sigma),
        ("ADS_NonOrthSigmaA", e.nonorthogonality_sigma * a),
        ("ADS_NonOrthSigmaB", e.nonorthogonality_sigma * a),
        ("ADS_NonOrthSigmaC", e.nonorthogonality_sigma * a),
    ]
}

#[test]
fn the_extremes_the_estimator_can_produce_round_trip_unsaturated() {
    let db = Database::builtin_ads();
    let e = extremes(&db);
    // The figures (default configuration): 254 000″/s rate (70.6°/s), 194″/s
    // bias, 22.3″/s bias σ.
    let bias_max = db
        .message_by_name("ADS_GyroBias")
        .unwrap()
        .signal("ADS_BiasX")
        .unwrap()
        .max;
    assert!(e.bias / ARCSEC <= bias_max);
    let mut enc = encoder(&db);
    // Quaternion components at ±1 (w ≥ 0 on the wire), all four in turn.
    let quaternions = [
        Quaternion::new(1.0, 0.0, 0.0, 0.0),
        Quaternion::new(0.0, 1.0, 0.0, 0.0),
        Quaternion::new(0.0, 0.0, -1.0, 0.0),
        Quaternion::new(0.0, 0.0, 0.0, 1.0),
    ];
    let mut all = Vec::new();
    for (i, q) in quaternions.into_iter().enumerate() {
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        let q = UnitQuaternion::from_quaternion(q);
        let angles = [sign * 90.0 * DEG, sign * 180.0 * DEG, sign * 180.0 * DEG];
        let attitude = output(
            q,
            sign * e.rate,
            sign * e.bias,
            (e.attitude_sigma, e.bias_sigma),
            angles,
        );
        let now = current(q, sign * e.rate, PENDING_END_ARCSEC * ARCSEC);
        let cal = with_full_model(
            calibration(
                sign * e.misalignment,
                sign * MAX_SCALE_ERROR,
                e.calibration_sigma,
                (sign * e.head_mounting, e.head_mounting_sigma),
            ),
            sign * e.axis_scale,
            sign * e.nonorthogonality,
            (e.axis_scale_sigma, e.nonorthogonality_sigma),
        );
        let group = frames(&mut enc, &attitude, &now, &cal);
        let decoded = decode_all(&db, &group);
        for (signal, expected) in physical_expectations(&e, sign) {
            assert_decodes(&db, &decoded, signal, expected);
        }
        let component = ["ADS_QuatW", "ADS_QuatX", "ADS_QuatY", "ADS_QuatZ"][i];
        let now_component = [
            "ADS_NowQuatW",
            "ADS_NowQuatX",
            "ADS_NowQuatY",
            "ADS_NowQuatZ",
        ][i];
        let expected = if i == 2 { -1.0 } else { 1.0 };
        assert_decodes(&db, &decoded, component, expected);
        assert_decodes(&db, &decoded, now_component, expected);
        // Raw integers at all bits set.
        for (signal, expected) in [
            ("ADS_Mode", 3.0),
            ("ADS_NowMode", 3.0),
            ("ADS_TimeOfValidity", 4294967295.0),
            ("ADS_NowTimeOfValidity", 4294967295.0),
            ("ADS_HealthFlags", 65535.0),
            ("ADS_NowPendingCorrection", PENDING_END_ARCSEC),
            ("ADS_CalibValid", 1.0),
            ("ADS_ScaleValid", 1.0),
            ("ADS_CalibSigmaValid", 1.0),
            ("ADS_CalibObservable", 1.0),
            ("ADS_Head2MountValid", 1.0),
            ("ADS_Head3MountValid", 1.0),
            ("ADS_AxisScaleValid", 1.0),
            ("ADS_NonOrthValid", 1.0),
            ("ADS_AxisScaleSigmaValid", 1.0),
            ("ADS_NonOrthSigmaValid", 1.0),
            ("ADS_CalibrationCount", 255.0),
            ("ADS_CalibrationTime", 65535.0),
        ] {
            assert_decodes(&db, &decoded, signal, expected);
        }
        all.extend(group);
    }
    assert_eq!(
        enc.clamped_values(),
        0,
        "an extreme the estimator can produce was clamped"
    );
    let status = status_frames(&mut enc, 0);
    all.extend(status);
    cantools_agrees(&db, &all);
}

#[test]
fn values_beyond_the_ranges_saturate_and_are_counted() {
    let db = Database::builtin_ads();
    let mut enc = encoder(&db);
    let mut all = Vec::new();
    for sign in [1.0, -1.0] {
        let q = UnitQuaternion::identity();
        let beyond_angles = [sign * 400.0 * DEG; 3];
        let attitude = output(
            q,
            sign * 100.0 * DEG,
            sign * 700.0 * ARCSEC,
            (7000.0 * ARCSEC, 30.0 * ARCSEC),
            beyond_angles,
        );
        let now = current(q, sign * 100.0 * DEG, 70.0 * ARCSEC);
        let cal = with_full_model(
            calibration(
                sign * 700.0 * ARCSEC,
                sign * 0.1,
                2000.0 * ARCSEC,
                (sign * 700.0 * ARCSEC, 70.0 * ARCSEC),
            ),
            sign * 0.004,
            sign * 700.0 * ARCSEC,
            (2000.0 * ARCSEC, 200.0 * ARCSEC),
        );
        let before = enc.clamped_values();
        let group = frames(&mut enc, &attitude, &now, &cal);
        // 6 rates, 3 biases, 6 sigmas, 3 angles, the pending correction, 3
        // misalignments, m, 3 + 1 + 1 calibration sigmas, 2 × (3 mounting
        // errors + 3 of their sigmas), 3 + 3 per-axis scales and
        // non-orthogonalities and 3 + 3 of their sigmas.
        assert_eq!(enc.clamped_values() - before, 52);
        let decoded = decode_all(&db, &group);
        let end = |signal: &str, s: f64| {
            let (message, _, _) = decoded.iter().find(|(_, n, _)| n == signal).unwrap();
            let sig = db
                .message_by_name(message)
                .unwrap()
                .signal(signal)
                .unwrap()
                .clone();
            if s > 0.0 {
                sig.max
            } else {
                sig.min
            }
        };
        for (signal, s) in [
            ("ADS_RateX", sign),
            ("ADS_RateY", -sign),
            ("ADS_NowRateZ", -sign),
            ("ADS_BiasX", -sign),
            ("ADS_BiasY", sign),
            ("ADS_AttSigmaZ", 1.0),
            ("ADS_BiasSigmaX", 1.0),
            ("ADS_Roll", sign),
            ("ADS_Pitch", sign),
            ("ADS_NowPendingCorrection", 1.0),
            ("ADS_AlignX", sign),
            ("ADS_AlignY", -sign),
            ("ADS_ScaleFactorError", sign),
            ("ADS_AlignSigmaZ", 1.0),
            ("ADS_ScaleSigma", 1.0),
            ("ADS_CalibWorstSigma", 1.0),
            ("ADS_Head2MountX", sign),
            ("ADS_Head2MountY", -sign),
            ("ADS_Head3MountZ", -sign),
            ("ADS_Head2MountSigmaY", 1.0),
            ("ADS_Head3MountSigmaX", 1.0),
            ("ADS_AxisScaleX", sign),
            ("ADS_AxisScaleY", -sign),
            ("ADS_NonOrthB", -sign),
            ("ADS_NonOrthC", sign),
            ("ADS_AxisScaleSigmaZ", 1.0),
            ("ADS_NonOrthSigmaA", 1.0),
        ] {
            assert_decodes(&db, &decoded, signal, end(signal, s));
        }
        all.extend(group);
    }
    // Not finite: sent as 0, counted.
    let mut nan = output(UnitQuaternion::identity(), 0.0, 0.0, (0.0, 0.0), [0.0; 3]);
    nan.bias_g.x = f64::NAN;
    let before = enc.clamped_values();
    let mut group = Vec::new();
    enc.encode_attitude(&nan, &mut group).unwrap();
    assert_eq!(enc.clamped_values() - before, 1);
    assert_decodes(&db, &decode_all(&db, &group), "ADS_BiasX", 0.0);
    // The count goes out in the status, with fault flag bit 7.
    let saturated = enc.clamped_values();
    assert_eq!(saturated, 105);
    let status = status_frames(&mut enc, saturated);
    let decoded = decode_all(&db, &status);
    assert_decodes(&db, &decoded, "ADS_OutputSaturated", 105.0);
    let flags = decoded
        .iter()
        .find(|(_, s, _)| s == "ADS_FaultFlags")
        .unwrap()
        .2 as u16;
    assert!(FaultFlags(flags).contains(FaultFlags::OUTPUT_SATURATED));
    all.extend(status);
    cantools_agrees(&db, &all);
}

/// Before the first acceptance the observability frame carries the
/// calibration filter's live σ_worst (`ADS_CalibLive` 1): it starts at the
/// largest prior σ, with the default configuration 0.01/√3 = 1190.9″ of the
/// scale, inside the range; the largest prior the configuration allows
/// (0.1, validate.rs) is beyond it, saturates and is counted.
#[test]
fn the_live_calibration_progress_of_the_default_priors_fits() {
    let db = Database::builtin_ads();
    let mut enc = encoder(&db);
    let k = EstimatorConfig::paper().compensation;
    let prior = k
        .scale_sigma_uncalibrated
        .max(k.misalignment_sigma_uncalibrated_arcsec * ARCSEC);
    let mut all = Vec::new();
    for (worst_sigma, observable) in [(prior, false), (MAX_FILTER_SIGMA_ARCSEC * ARCSEC, true)] {
        let progress = CalibrationProgress {
            worst_sigma,
            observable,
        };
        let mut group = Vec::new();
        enc.encode_calibration(None, Some(&progress), &mut group)
            .unwrap();
        let decoded = decode_all(&db, &group);
        assert_decodes(&db, &decoded, "ADS_CalibLive", 1.0);
        assert_decodes(
            &db,
            &decoded,
            "ADS_CalibObservable",
            f64::from(u8::from(observable)),
        );
        assert_decodes(&db, &decoded, "ADS_CalibWorstSigma", worst_sigma / ARCSEC);
        all.extend(group);
    }
    assert_eq!(enc.clamped_values(), 0);
    let mut group = Vec::new();
    let beyond = CalibrationProgress {
        worst_sigma: 0.1,
        observable: false,
    };
    enc.encode_calibration(None, Some(&beyond), &mut group)
        .unwrap();
    assert_eq!(enc.clamped_values(), 1);
    let worst_max = db
        .message_by_name("ADS_Calibration_Observability")
        .unwrap()
        .signal("ADS_CalibWorstSigma")
        .unwrap()
        .max;
    assert_decodes(
        &db,
        &decode_all(&db, &group),
        "ADS_CalibWorstSigma",
        worst_max,
    );
    all.extend(group);
    cantools_agrees(&db, &all);
}

/// A DBC from before the live flag (its observability frame without
/// `ADS_CalibLive`, as dbc/ads.dbc was) still resolves: the frame then
/// describes the calibration in use only, and the live progress is not sent.
#[test]
fn a_dbc_without_the_live_flag_keeps_its_observability_frame() {
    let text: String = include_str!("../dbc/ads.dbc")
        .lines()
        .filter(|l| !l.contains("ADS_CalibLive"))
        .map(|l| format!("{l}\n"))
        .collect();
    let db = Database::parse(&text, "ads-without-live.dbc").unwrap();
    let mut enc = OutputEncoder::new(OutputMapping::default().resolve(&db, "ads.dbc").unwrap());
    let progress = CalibrationProgress {
        worst_sigma: 2.0 * ARCSEC,
        observable: true,
    };
    let mut group = Vec::new();
    enc.encode_calibration(None, Some(&progress), &mut group)
        .unwrap();
    let decoded = decode_all(&db, &group);
    assert!(decoded
        .iter()
        .any(|(m, _, _)| m == "ADS_Calibration_Observability"));
    assert!(!decoded.iter().any(|(_, s, _)| s == "ADS_CalibLive"));
    // No calibration in use and no live flag: nothing observable, σ 0.
    assert_decodes(&db, &decoded, "ADS_CalibObservable", 0.0);
    assert_decodes(&db, &decoded, "ADS_CalibWorstSigma", 0.0);
}

/// A DBC without the full gyro model's frames (as dbc/ads.dbc was) still
/// resolves and encodes a full-model calibration: the group is then the
/// paper view only.
#[test]
fn a_dbc_without_the_full_model_frames_keeps_its_calibration_group() {
    let full_model_ids = ["534", "535", "536", "537"];
    let mut in_message = false;
    let text: String = include_str!("../dbc/ads.dbc")
        .lines()
        .filter(|l| {
            let id_of = |prefix: &str| l.strip_prefix(prefix).and_then(|r| r.split(' ').next());
            if id_of("BO_ ").is_some() {
                in_message = id_of("BO_ ").is_some_and(|id| full_model_ids.contains(&id));
            } else if l.is_empty() {
                in_message = false;
            }
            let comment = id_of("CM_ BO_ ").or(id_of("CM_ SG_ "));
            !in_message && !comment.is_some_and(|id| full_model_ids.contains(&id))
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let db = Database::parse(&text, "ads-without-full-model.dbc").unwrap();
    assert!(db.message_by_name("ADS_Calibration_AxisScale").is_none());
    assert!(db.message_by_name("ADS_Calibration_NonOrthSigma").is_none());
    let mut enc = OutputEncoder::new(OutputMapping::default().resolve(&db, "ads.dbc").unwrap())
        .with_gyro_model(GyroModel::Full);
    let cal = with_full_model(
        calibration(20.0 * ARCSEC, 0.005, 0.1 * ARCSEC, (0.0, 0.0)),
        1e-4,
        10.0 * ARCSEC,
        (5e-7, 0.1 * ARCSEC),
    );
    let mut group = Vec::new();
    enc.encode_calibration(Some(&cal), None, &mut group)
        .unwrap();
    let names: Vec<&str> = group
        .iter()
        .map(|f| db.message_by_id(f.id()).unwrap().name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "ADS_Calibration_Alignment",
            "ADS_Calibration_Sigma",
            "ADS_Calibration_Observability",
            "ADS_Calibration_Scale"
        ]
    );
    assert_decodes(&db, &decode_all(&db, &group), "ADS_ScaleFactorError", 0.005);
}

/// The eight status pages with every counter beyond 16 bits (saturating at
/// 65535, as documented) and `saturated` values counted.
fn status_frames(enc: &mut OutputEncoder, saturated: u64) -> Vec<CanFrame> {
    let db = Database::builtin_ads();
    let big = u64::MAX;
    let report = StatusReport {
        mode: Mode::Degraded,
        rejected_crc: big,
        rejected_sequence: big,
        calibration_valid: true,
        rejected_decode: big,
        imu_gaps: big,
        st_rejected: big,
        bus_error_frames: big,
        tx_retries: big,
        log_dropped: big,
        fault_flags: FaultFlags(if saturated > 0 {
            FaultFlags::OUTPUT_SATURATED
        } else {
            0xFF7F
        }),
        st_outlier_percent: 250,
        imu_restarts: big,
        clock_steps: big,
        imu_implausible: big,
        imu_status_bad: big,
        core_restarts: big,
        output_saturated: if saturated > 0 { saturated } else { big },
    };
    let mut out = Vec::new();
    enc.encode_status(&report, &mut out).unwrap();
    assert_eq!(out.len(), 8);
    let decoded = decode_all(&db, &out);
    for (_, signal, value) in &decoded {
        let expected = match signal.as_str() {
            "E2E_CRC" | "E2E_Counter" | "ADS_StatusPage" | "ADS_FaultFlags" => continue,
            "ADS_StatusMode" => 3.0,
            "ADS_CalibrationValid" => 1.0,
            "ADS_StOutlierRate" => 100.0,
            "ADS_OutputSaturated" if saturated > 0 => saturated as f64,
            _ => 65535.0,
        };
        // Integer signals (factor 1): the decoded value is an exact integer.
        assert!(
            (value - expected).abs() < 0.5,
            "{signal}: {value} != {expected}"
        );
    }
    out
}

/// Python cantools decodes each frame to our values (same arithmetic: raw
/// times factor plus offset; the JSON text may cost an ulp).
fn cantools_agrees(db: &Database, frames: &[CanFrame]) {
    const DECODER: &str = r#"
import json, sys
import cantools
db = cantools.database.load_file(sys.argv[1])
for line in sys.stdin:
    frame = json.loads(line)
    decoded = db.decode_message(frame["id"], bytes.fromhex(frame["data"]), decode_choices=False)
    print(json.dumps({k: float(v) for k, v in decoded.items()}))
"#;
    let dbc = format!("{}/dbc/ads.dbc", env!("CARGO_MANIFEST_DIR"));
    let mut child = match Command::new("python3")
        .args(["-c", DECODER, &dbc])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(child) => child,
        Err(e) => panic!("python3 not found ({e}): install python3 and `pip install cantools` (scripts/test does)"),
    };
    let mut input = String::new();
    for f in frames {
        let id = match f.id() {
            ads_gateway::CanId::Standard(id) => u32::from(id),
            ads_gateway::CanId::Extended(id) => id,
        };
        let hex: String = f.data().iter().map(|b| format!("{b:02x}")).collect();
        input.push_str(&format!("{{\"id\": {id}, \"data\": \"{hex}\"}}\n"));
    }
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "python cantools failed or is missing (`pip install cantools`; scripts/test does): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), frames.len());
    let mut compared = 0;
    for (frame, theirs) in frames.iter().zip(&lines) {
        let ours = db.decode(frame).unwrap();
        let theirs = theirs.as_object().unwrap();
        assert_eq!(ours.signals.len(), theirs.len(), "{}", ours.message.name);
        for (signal, value) in &ours.signals {
            let t = theirs[&signal.name].as_f64().unwrap();
            assert!(
                (value - t).abs() <= 1e-15 * value.abs().max(t.abs()),
                "{}.{}: ours {value}, cantools {t}",
                ours.message.name,
                signal.name
            );
            compared += 1;
        }
    }
    assert!(
        compared >= 3 * frames.len(),
        "only {compared} values compared"
    );
}

/// Through the pipeline: a calibration from a state file beyond the
/// alignment range (the state file allows up to 5°) goes out saturated, and
/// the status that follows counts it and raises fault flag bit 7.
#[test]
fn the_pipeline_reports_saturation_in_the_status() {
    use ads_gateway::gateway::config::GatewayConfig;
    use ads_gateway::gateway::pipeline::Pipeline;
    use ads_gateway::Timestamp;

    let db = Database::builtin_ads();
    let resolved = GatewayConfig::default().resolve().unwrap();
    // One head: no mounting frames, whatever the calibration carries.
    let mut beyond = calibration(1000.0 * ARCSEC, 0.001, 0.05 * ARCSEC, (0.0, 0.0));
    beyond.misalignment[1] = 10.0 * ARCSEC;
    let mut pipeline = Pipeline::new(
        resolved.inputs,
        resolved.outputs,
        &resolved.config.estimator,
        Some(beyond),
    )
    .unwrap();
    let mut out = Vec::new();
    pipeline.handle_timeout(Timestamp::new(1_000, 0), &mut out);
    pipeline.handle_timeout(Timestamp::new(1_002, 0), &mut out);
    let frames: Vec<CanFrame> = out.iter().map(|o| o.frame).collect();
    let decoded = decode_all(&db, &frames);
    let values = |name: &str| -> Vec<f64> {
        decoded
            .iter()
            .filter(|(_, s, _)| s == name)
            .map(|(_, _, v)| *v)
            .collect()
    };
    // x and z (1000″) clamp to 655.35″ each time the group goes; y fits.
    assert!(values("ADS_AlignX")
        .iter()
        .all(|v| (v - 655.35).abs() < 1e-9));
    assert!(values("ADS_AlignY").iter().all(|v| (v - 10.0).abs() < 5e-3));
    let groups = values("ADS_AlignX").len();
    assert!(groups >= 1);
    let saturated = values("ADS_OutputSaturated");
    assert_eq!(saturated.len(), groups);
    assert_eq!(*saturated.last().unwrap() as usize, 2 * groups);
    let flags = values("ADS_FaultFlags");
    assert!(flags
        .iter()
        .all(|f| FaultFlags(*f as u16).contains(FaultFlags::OUTPUT_SATURATED)));
    cantools_agrees(&db, &frames);
}

/// Through the pipeline of a two-head configuration (examples/two-heads.toml):
/// a calibration from a state file with head 2's mounting error sends it in
/// every calibration group, valid and within half an LSB; head 3's frames
/// are not sent (no head 3 configured). Without a calibration the frames go
/// out with valid 0 and zeros.
#[test]
fn a_two_head_pipeline_sends_head_2_mounting() {
    use ads_gateway::gateway::config::GatewayConfig;

    let db = Database::builtin_ads();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/two-heads.toml");
    let run = |calibration: Option<Calibration>| {
        pipeline_frames(GatewayConfig::load(&path).unwrap(), calibration)
    };
    let mut cal = calibration(10.0 * ARCSEC, 0.001, 0.05 * ARCSEC, (0.0, 0.0));
    cal.head_mounting = [
        Some(HeadMountingError {
            error: [3.46 * ARCSEC, -3.92 * ARCSEC, 4.81 * ARCSEC],
            sigma: [0.24 * ARCSEC, 0.04 * ARCSEC, 0.24 * ARCSEC],
        }),
        None,
    ];
    let frames = run(Some(cal));
    let decoded = decode_all(&db, &frames);
    let values = |decoded: &[(String, String, f64)], name: &str| -> Vec<f64> {
        decoded
            .iter()
            .filter(|(_, s, _)| s == name)
            .map(|(_, _, v)| *v)
            .collect()
    };
    let groups = values(&decoded, "ADS_AlignX").len();
    assert!(groups >= 1);
    assert_in_every_group(
        &db,
        &decoded,
        groups,
        &[
            ("ADS_Head2MountValid", 1.0),
            ("ADS_Head2MountX", 3.46),
            ("ADS_Head2MountY", -3.92),
            ("ADS_Head2MountZ", 4.81),
            ("ADS_Head2MountSigmaX", 0.24),
            ("ADS_Head2MountSigmaY", 0.04),
            ("ADS_Head2MountSigmaZ", 0.24),
        ],
    );
    assert!(values(&decoded, "ADS_Head3MountValid").is_empty());
    // Each group: alignment, σ, observability, head 2's two, then scale.
    let names: Vec<String> = frames
        .iter()
        .map(|f| db.decode(f).unwrap().message.name.clone())
        .filter(|n| n.starts_with("ADS_Calibration"))
        .collect();
    assert_eq!(
        &names[..6],
        [
            "ADS_Calibration_Alignment",
            "ADS_Calibration_Sigma",
            "ADS_Calibration_Observability",
            "ADS_Calibration_Head2Mounting",
            "ADS_Calibration_Head2MountSigma",
            "ADS_Calibration_Scale"
        ]
    );
    let none = decode_all(&db, &run(None));
    assert!(!values(&none, "ADS_Head2MountValid").is_empty());
    assert!(values(&none, "ADS_Head2MountValid")
        .iter()
        .all(|v| *v == 0.0));
    assert!(values(&none, "ADS_Head2MountX").iter().all(|v| *v == 0.0));
    cantools_agrees(&db, &frames);
}

/// The pipeline of a full-gyro-model configuration (`calibration.gyro_model
/// = "full"`) with a full-model calibration from a state file sends its
/// split in every calibration group, before the scale frame, valid and
/// within half an LSB; the default (paper) configuration sends none of it.
#[test]
fn a_full_model_pipeline_sends_the_split_of_its_gyro_matrix() {
    use ads_gateway::gateway::config::GatewayConfig;

    let db = Database::builtin_ads();
    let run = |model: GyroModel, calibration: Calibration| {
        let mut config = GatewayConfig::default();
        config.estimator.calibration.gyro_model = model;
        pipeline_frames(config, Some(calibration))
    };
    let cal = with_full_model(
        calibration(20.0 * ARCSEC, 0.005, 0.05 * ARCSEC, (0.0, 0.0)),
        1.2e-4,
        12.0 * ARCSEC,
        (4.9e-7, 0.167 * ARCSEC),
    );
    let decoded = decode_all(&db, &run(GyroModel::Full, cal));
    let groups = decoded.iter().filter(|r| r.1 == "ADS_AlignX").count();
    assert!(groups >= 1);
    // (s, −s, s) about m̂ and (n, −n, n), as with_full_model builds them.
    assert_in_every_group(
        &db,
        &decoded,
        groups,
        &[
            ("ADS_AxisScaleValid", 1.0),
            ("ADS_AxisScaleX", 1.2e-4),
            ("ADS_AxisScaleY", -1.2e-4),
            ("ADS_NonOrthValid", 1.0),
            ("ADS_NonOrthA", 12.0),
            ("ADS_NonOrthB", -12.0),
            ("ADS_AxisScaleSigmaValid", 1.0),
            ("ADS_AxisScaleSigmaZ", 4.9e-7),
            ("ADS_NonOrthSigmaValid", 1.0),
            ("ADS_NonOrthSigmaC", 0.167),
        ],
    );
    let paper = decode_all(&db, &run(GyroModel::Paper, cal));
    assert!(paper.iter().any(|r| r.1 == "ADS_AlignX"));
    assert!(!paper
        .iter()
        .any(|r| r.0.starts_with("ADS_Calibration_AxisScale")
            || r.0.starts_with("ADS_Calibration_NonOrth")));
}

/// The frames a pipeline of `config` sends in two seconds without input
/// (its calibration groups and status), starting from `calibration`.
fn pipeline_frames(
    config: ads_gateway::gateway::config::GatewayConfig,
    calibration: Option<Calibration>,
) -> Vec<CanFrame> {
    use ads_gateway::gateway::pipeline::Pipeline;
    use ads_gateway::Timestamp;
    let resolved = config.resolve().unwrap();
    let mut pipeline = Pipeline::new(
        resolved.inputs,
        resolved.outputs,
        &resolved.config.estimator,
        calibration,
    )
    .unwrap();
    let mut out = Vec::new();
    pipeline.handle_timeout(Timestamp::new(1_000, 0), &mut out);
    pipeline.handle_timeout(Timestamp::new(1_002, 0), &mut out);
    out.iter().map(|o| o.frame).collect()
}

/// Each (signal, value) decoded once per calibration group (`groups`),
/// within half an LSB every time.
fn assert_in_every_group(
    db: &Database,
    decoded: &[(String, String, f64)],
    groups: usize,
    expectations: &[(&str, f64)],
) {
    for &(signal, expected) in expectations {
        let rows: Vec<_> = decoded.iter().filter(|r| r.1 == signal).collect();
        assert_eq!(rows.len(), groups, "{signal}");
        for row in rows {
            assert_decodes(db, std::slice::from_ref(row), signal, expected);
        }
    }
}
