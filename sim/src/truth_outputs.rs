//! The truth encoded as gateway output frames: a "perfect estimator" (plus
//! optional known constant errors) to check `score` end to end
//! (`ads-sim truth-as-output`, and the score tests).
//!
//! Outputs at run times k·T_p (k ≥ 1) with mode 1 below the paper's gating
//! rate of 1 deg/s and mode 2 above; the estimate is Λ ∘ exp(δφ/2), ω + δω,
//! b + δb. If a calibration time is given, ADS_Calibration_Alignment and
//! _Scale carry Δ + δΔ, m + δm (valid) from then on at 1 Hz (and as
//! invalid zeros before). Frames are timestamped at their time of validity
//! plus `latency_s` on the scenario's bus epoch.

use nalgebra::{UnitQuaternion, Vector3};

use crate::bus_schedule::BusFrame;
use crate::error::SimError;
use crate::output_frames::{AlignmentRecord, OutputEncoder, OutputRecord, ScaleRecord};
use crate::sensor_stream::wrap_vehicle_us;
use crate::simulation::Simulation;
use crate::units::{arcsec_to_rad, rad_to_arcsec, DEG, US_PER_S};

/// Known errors to add to the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthOutputOptions {
    pub output_period_s: f64,
    pub latency_s: f64,
    /// δφ (arcsec, body frame).
    pub attitude_error_arcsec: [f64; 3],
    /// δω (arcsec/s).
    pub rate_error_arcsec_s: [f64; 3],
    /// δb (arcsec/s, G).
    pub bias_error_arcsec_s: [f64; 3],
    /// δΔ (arcsec).
    pub alignment_error_arcsec: [f64; 3],
    /// δm (dimensionless).
    pub scale_error_error: f64,
    /// Run time from which a calibration is reported valid (s).
    pub calibration_at_s: Option<f64>,
    /// Report the truth of t + shift as the estimate at t (a time-of-validity error, s).
    pub time_shift_s: f64,
}

impl Default for TruthOutputOptions {
    fn default() -> Self {
        Self {
            output_period_s: 0.125,
            latency_s: 0.01,
            attitude_error_arcsec: [0.0; 3],
            rate_error_arcsec_s: [0.0; 3],
            bias_error_arcsec_s: [0.0; 3],
            alignment_error_arcsec: [0.0; 3],
            scale_error_error: 0.0,
            calibration_at_s: None,
            time_shift_s: 0.0,
        }
    }
}

/// Mode the paper's gating would give: astro below 1 deg/s, inertial above.
fn gated_mode(omega_norm: f64) -> u8 {
    if omega_norm < DEG {
        1
    } else {
        2
    }
}

/// All output frames of a perfect (or known-error) estimator for the run.
pub fn truth_output_frames(
    sim: &Simulation,
    options: &TruthOutputOptions,
) -> Result<Vec<BusFrame>, SimError> {
    let db = ads_gateway::can::dbc::Database::builtin_ads();
    let encoder = OutputEncoder::new(&db)?;
    let epoch_us = sim.scenario().time.bus_epoch_unix_s * 1_000_000;
    let latency_us = (options.latency_s * US_PER_S).round() as u64;
    let attitude_error = UnitQuaternion::from_scaled_axis(
        Vector3::from(options.attitude_error_arcsec).map(arcsec_to_rad),
    );
    let period_us = (options.output_period_s * US_PER_S).round() as u64;
    let duration_us = (sim.duration() * US_PER_S).round() as u64;
    let mut frames = Vec::new();
    // Output groups and calibration groups (alignment + scale) count apart.
    let mut counters = [0u8; 2];
    let next = |c: &mut u8| {
        let v = *c;
        *c = (v + 1) & 0x0F;
        v
    };
    let mut offset_us = period_us;
    let mut last_calibration_second: Option<u64> = None;
    while offset_us <= duration_us {
        let t_run = offset_us as f64 / US_PER_S;
        let tov_vehicle = sim.vehicle_start_us() + offset_us;
        let truth = sim.truth(t_run + options.time_shift_s);
        let q = (truth.q_inertial_to_body * attitude_error).into_inner();
        let omega = truth.omega_body.map(rad_to_arcsec);
        let bias = truth.bias_g.map(rad_to_arcsec);
        let angles = truth.roll_yaw_pitch_orbital.map(f64::to_degrees);
        let record = OutputRecord {
            counter: next(&mut counters[0]),
            mode: gated_mode(truth.omega_body.norm()),
            health: 0,
            tov_us: wrap_vehicle_us(tov_vehicle),
            q_wxyz: Some([q.w, q.i, q.j, q.k]),
            rate_arcsec_s: Some([0, 1, 2].map(|k| omega[k] + options.rate_error_arcsec_s[k])),
            bias_arcsec_s: Some([0, 1, 2].map(|k| bias[k] + options.bias_error_arcsec_s[k])),
            roll_yaw_pitch_deg: Some(angles),
            attitude_sigma_arcsec: None,
            bias_sigma_arcsec_s: None,
        };
        let arrival = epoch_us + tov_vehicle + latency_us;
        for (i, frame) in encoder.group(&record)?.into_iter().enumerate() {
            frames.push(BusFrame {
                arrival_us: arrival + i as u64,
                frame,
            });
        }
        let second = offset_us / 1_000_000;
        if last_calibration_second != Some(second) {
            last_calibration_second = Some(second);
            let valid = options.calibration_at_s.is_some_and(|t| t_run >= t);
            let json_delta = sim.scenario().imu.misalignment_arcsec;
            let (align, scale) = if valid {
                (
                    [0, 1, 2].map(|k| json_delta[k] + options.alignment_error_arcsec[k]),
                    sim.scenario().imu.scale_error + options.scale_error_error,
                )
            } else {
                ([0.0; 3], 0.0)
            };
            let counter = next(&mut counters[1]);
            let a = encoder.alignment(
                &AlignmentRecord {
                    valid,
                    align_arcsec: align,
                },
                counter,
            )?;
            let s = encoder.scale(
                &ScaleRecord {
                    valid,
                    scale_error: scale,
                    count: u8::from(valid),
                    time_s: options
                        .calibration_at_s
                        .map_or(0.0, |t| (sim.vehicle_time(t)).floor() % 65536.0),
                },
                counter,
            )?;
            frames.push(BusFrame {
                arrival_us: arrival + 20,
                frame: a,
            });
            frames.push(BusFrame {
                arrival_us: arrival + 21,
                frame: s,
            });
        }
        offset_us += period_us;
    }
    Ok(frames)
}
