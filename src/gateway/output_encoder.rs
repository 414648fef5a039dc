//! Encoding of the core's outputs into CAN frames through the DBC.
//!
//! One output epoch becomes one frame group: the attitude quaternion
//! components, rate, bias, orbital angles and the 1σ of the attitude and bias
//! errors, then `ADS_Attitude_Time`, which completes the group. A
//! current-time output becomes the `ADS_Now_*` group (quaternion, rate, then
//! `ADS_Now_Time`), with a counter of its own. All frames of a group carry the same E2E counter and
//! each its own CRC, like the sensor messages. A calibration group is
//! alignment, its 1σ, the scale 1σ with the observability measure, the
//! mounting error and its 1σ of each configured head after the first, with
//! the full gyro model its per-axis scale and non-orthogonality and their
//! 1σ, then the scale frame, which completes it.
//!
//! Every signal's range in `dbc/ads.dbc` is derived (in its comment) from the
//! configuration's checked limits so that what the estimator produces fits.
//! A value beyond it is clamped to the range end and a value that is not
//! finite goes out as 0 (an output frame is never dropped for that); either
//! is counted, and the count goes out in the status (`ADS_OutputSaturated`,
//! fault flag bit 7): a receiver can tell a clamped value from a real one.
//! Times of validity go on the wire as the vehicle time base's 32-bit
//! microsecond counter.

use crate::can::dbc::Signal;
use crate::can::e2e;
use crate::can::frame::CanFrame;
use crate::estimator::calibration::gyro_model::{decompose_matrix, from_row_major, GyroModel};
use crate::estimator::output::output_predictor::CurrentAttitude;
use crate::estimator::types::{
    AttitudeOutput, Calibration, CalibrationProgress, CalibrationUncertainty, GyroMatrixSigma,
    HeadMountingError, Mode,
};
use crate::gateway::mapping::gyro_matrix_outputs::GyroMatrixMessages;
use crate::gateway::mapping::outputs::{
    CalibrationUncertaintyMessages, HeadMountingMessages, OutputMessage, ResolvedOutputMapping,
};
use crate::gateway::mapping::SiSignal;

/// Counters the status frame reports, one per `ADS_Status` counter signal.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StatusReport {
    pub mode: Mode,
    pub rejected_crc: u64,
    pub rejected_sequence: u64,
    pub calibration_valid: bool,
    pub rejected_decode: u64,
    pub imu_gaps: u64,
    pub st_rejected: u64,
    pub bus_error_frames: u64,
    pub tx_retries: u64,
    pub log_dropped: u64,
    /// [`FaultFlags`] bits.
    pub fault_flags: FaultFlags,
    /// Star-tracker outliers in percent of the measurements received
    /// (0..=100) over the pipeline's outlier window.
    pub st_outlier_percent: u8,
    pub imu_restarts: u64,
    pub clock_steps: u64,
    pub imu_implausible: u64,
    pub imu_status_bad: u64,
    pub core_restarts: u64,
    /// Output values clamped to their DBC range (or not finite) so far.
    pub output_saturated: u64,
}

/// The `ADS_FaultFlags` bits (see their DBC comment).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultFlags(pub u16);

impl FaultFlags {
    pub const IMU_LOST: u16 = 1 << 0;
    pub const STAR_TRACKER_LOST: u16 = 1 << 1;
    pub const IMU_STATUS_BAD: u16 = 1 << 2;
    pub const CLOCK_STEP: u16 = 1 << 3;
    pub const IMU_RESTART: u16 = 1 << 4;
    pub const IMU_IMPLAUSIBLE: u16 = 1 << 5;
    pub const NO_OUTPUT: u16 = 1 << 6;
    pub const OUTPUT_SATURATED: u16 = 1 << 7;

    /// The flags whose condition holds.
    pub fn of(conditions: &[(u16, bool)]) -> Self {
        Self(
            conditions
                .iter()
                .filter(|(_, on)| *on)
                .fold(0, |bits, (flag, _)| bits | flag),
        )
    }

    pub fn contains(self, flag: u16) -> bool {
        self.0 & flag == flag
    }
}

/// Why an output could not be encoded (a DBC/mapping mismatch, not data).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("encoding {message}: {detail}")]
pub struct OutputEncodeError {
    pub message: String,
    pub detail: String,
}

/// Encodes outputs into frame groups; keeps the rolling counters.
#[derive(Debug, Clone)]
pub struct OutputEncoder {
    map: ResolvedOutputMapping,
    group_counter: u8,
    current_counter: u8,
    calibration_counter: u8,
    status_counter: u8,
    /// Heads after the first whose mounting frames go in the calibration
    /// group: those the configuration has.
    mounted_heads: usize,
    /// The configuration estimates the full gyro model: its frames go in
    /// the calibration group (when the DBC has them).
    full_gyro_model: bool,
    clamped: u64,
    /// LSB²/12 of `ADS_Bias*`, added to the bias variance sent beside it.
    bias_quantisation: [f64; 3],
}

/// The four quaternion frames, then rate x/y and rate z, of one group.
fn attitude_and_rate_frames(
    clamped: &mut u64,
    (attitude, rate_xy, rate_z): (&[OutputMessage; 4], &OutputMessage, &OutputMessage),
    counter: u8,
    q_inertial_to_body: &nalgebra::UnitQuaternion<f64>,
    w: &nalgebra::Vector3<f64>,
    out: &mut Vec<CanFrame>,
) -> Result<(), OutputEncodeError> {
    for (message, value) in attitude.iter().zip(wire_quaternion(q_inertial_to_body)) {
        out.push(frame(clamped, message, counter, &[Value::Si(value)])?);
    }
    out.push(frame(
        clamped,
        rate_xy,
        counter,
        &[Value::Si(w.x), Value::Si(w.y)],
    )?);
    out.push(frame(clamped, rate_z, counter, &[Value::Si(w.z)])?);
    Ok(())
}

/// Scalar first on the bus, in the hemisphere with w >= 0 so a receiver
/// sees no sign flips between epochs.
fn wire_quaternion(q: &nalgebra::UnitQuaternion<f64>) -> [f64; 4] {
    let q = q.quaternion();
    let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
    [q.w * sign, q.i * sign, q.j * sign, q.k * sign]
}

/// The quantisation variance (LSB²/12, SI) of each of `values`' signals,
/// up to three (0 where there is none): a receiver of the value sees it on
/// top of the estimate's error, so the σ sent with the value includes it
/// (for the bias the LSB is a fifth of the converged σ, enough to show in
/// its NEES).
fn quantisation_variances(values: &OutputMessage) -> [f64; 3] {
    std::array::from_fn(|k| {
        values.signals.get(k).map_or(0.0, |signal| {
            let lsb = signal.signal.factor * signal.to_si;
            lsb * lsb / 12.0
        })
    })
}

/// The 32-bit microsecond counter for a time on the vehicle time base.
pub fn wire_micros(tov_seconds: f64) -> i64 {
    let micros = (tov_seconds * 1e6).round() as i64;
    micros.rem_euclid(1 << 32)
}

impl OutputEncoder {
    pub fn new(map: ResolvedOutputMapping) -> Self {
        Self {
            bias_quantisation: quantisation_variances(&map.gyro_bias),
            map,
            group_counter: 0,
            current_counter: 0,
            calibration_counter: 0,
            mounted_heads: 0,
            full_gyro_model: false,
            status_counter: 0,
            clamped: 0,
        }
    }

    /// The configuration reads `star_heads` star-tracker heads: the
    /// calibration group carries the mounting frames of each one after the
    /// first (when the DBC has them); none for one head.
    pub fn with_star_heads(mut self, star_heads: usize) -> Self {
        self.mounted_heads = star_heads.saturating_sub(1);
        self
    }

    /// The configuration estimates `model`: with the full one the
    /// calibration group carries its per-axis scale and non-orthogonality
    /// frames (when the DBC has them); none with the paper's.
    pub fn with_gyro_model(mut self, model: GyroModel) -> Self {
        self.full_gyro_model = model == GyroModel::Full;
        self
    }

    /// How many values were clamped to their DBC range (or were not
    /// finite) so far: `ADS_OutputSaturated`.
    pub fn clamped_values(&self) -> u64 {
        self.clamped
    }

    /// Appends the frame group of one output epoch to `out`.
    pub fn encode_attitude(
        &mut self,
        output: &AttitudeOutput,
        out: &mut Vec<CanFrame>,
    ) -> Result<(), OutputEncodeError> {
        let counter = self.group_counter;
        self.group_counter = (self.group_counter + 1) % 16;
        let map = &self.map;
        let clamped = &mut self.clamped;
        let messages = (&map.attitude, &map.rate_xy, &map.rate_z);
        let (q, w) = (&output.q_inertial_to_body, &output.omega_body);
        attitude_and_rate_frames(clamped, messages, counter, q, w, out)?;
        let b = &output.bias_g;
        out.push(frame(
            clamped,
            &map.gyro_bias,
            counter,
            &[Value::Si(b.x), Value::Si(b.y), Value::Si(b.z)],
        )?);
        let [roll, yaw, pitch] = output.roll_yaw_pitch_orbital;
        out.push(frame(
            clamped,
            &map.roll_yaw,
            counter,
            &[Value::Si(roll), Value::Si(yaw)],
        )?);
        out.push(frame(clamped, &map.pitch, counter, &[Value::Si(pitch)])?);
        let s = &output.attitude_sigma_body;
        out.push(frame(
            clamped,
            &map.attitude_sigma_xy,
            counter,
            &[Value::Si(s.x), Value::Si(s.y)],
        )?);
        out.push(frame(
            clamped,
            &map.attitude_sigma_z,
            counter,
            &[Value::Si(s.z)],
        )?);
        let b_sigma = &output.bias_sigma_body;
        let s: [f64; 3] =
            std::array::from_fn(|k| (b_sigma[k] * b_sigma[k] + self.bias_quantisation[k]).sqrt());
        out.push(frame(
            clamped,
            &map.bias_sigma,
            counter,
            &[Value::Si(s[0]), Value::Si(s[1]), Value::Si(s[2])],
        )?);
        out.push(frame(
            clamped,
            &map.attitude_time,
            counter,
            &[
                Value::Raw(output.mode as i64),
                Value::Raw(wire_micros(output.tov)),
                Value::Raw(i64::from(output.health.0)),
            ],
        )?);
        Ok(())
    }

    /// Appends the current-time group of one output (nothing when the DBC
    /// has no such group). Its E2E counter is its own sequence.
    pub fn encode_current(
        &mut self,
        current: &CurrentAttitude,
        out: &mut Vec<CanFrame>,
    ) -> Result<(), OutputEncodeError> {
        let Some(map) = &self.map.current_time else {
            return Ok(());
        };
        let counter = self.current_counter;
        self.current_counter = (self.current_counter + 1) % 16;
        let clamped = &mut self.clamped;
        let messages = (&map.attitude, &map.rate_xy, &map.rate_z);
        let (q, w) = (&current.q_inertial_to_body, &current.omega_body);
        attitude_and_rate_frames(clamped, messages, counter, q, w, out)?;
        out.push(frame(
            clamped,
            &map.time,
            counter,
            &[
                Value::Raw(current.mode as i64),
                Value::Raw(wire_micros(current.tov)),
                Value::Si(current.pending_correction),
            ],
        )?);
        Ok(())
    }

    /// Appends the calibration group (`None`: no accepted calibration):
    /// alignment, its 1σ and the observability frame (when the DBC has
    /// them), each configured head's mounting frames after the first (when
    /// the DBC has them, [`Self::with_star_heads`]), the full gyro model's
    /// frames ([`Self::with_gyro_model`]), then the scale frame.
    /// Without a calibration, `progress` (the calibration filter's live
    /// state) fills the observability frame.
    pub fn encode_calibration(
        &mut self,
        calibration: Option<&Calibration>,
        progress: Option<&CalibrationProgress>,
        out: &mut Vec<CanFrame>,
    ) -> Result<(), OutputEncodeError> {
        let counter = self.calibration_counter;
        self.calibration_counter = (self.calibration_counter + 1) % 16;
        let map = &self.map;
        let clamped = &mut self.clamped;
        let (valid, delta, m, count, at) = match calibration {
            Some(c) => (1, c.misalignment, c.scale_error, c.count, c.accepted_at),
            None => (0, [0.0; 3], 0.0, 0, 0.0),
        };
        out.push(frame(
            clamped,
            &map.alignment,
            counter,
            &[
                Value::Raw(valid),
                Value::Si(delta[0]),
                Value::Si(delta[1]),
                Value::Si(delta[2]),
            ],
        )?);
        if let Some(messages) = &map.calibration_uncertainty {
            let uncertainty = calibration.and_then(|c| c.uncertainty);
            let progress = progress.filter(|_| calibration.is_none());
            uncertainty_frames(
                clamped,
                messages,
                counter,
                (uncertainty.as_ref(), progress),
                out,
            )?;
        }
        let heads = map
            .head_mounting
            .iter()
            .enumerate()
            .take(self.mounted_heads);
        for (k, messages) in heads {
            if let Some(messages) = messages {
                let head = calibration.and_then(|c| c.head_mounting[k]);
                head_mounting_frames(clamped, messages, counter, head.as_ref(), out)?;
            }
        }
        if let Some(messages) = map.gyro_matrix.as_ref().filter(|_| self.full_gyro_model) {
            gyro_matrix_frames(clamped, messages, counter, calibration, out)?;
        }
        out.push(frame(
            clamped,
            &map.scale,
            counter,
            &[
                Value::Raw(valid),
                Value::Si(m),
                Value::Raw(i64::from(count % 256)),
                Value::Raw((at.max(0.0) as i64).rem_euclid(1 << 16)),
            ],
        )?);
        Ok(())
    }

    /// Appends the eight pages of the status message.
    pub fn encode_status(
        &mut self,
        report: &StatusReport,
        out: &mut Vec<CanFrame>,
    ) -> Result<(), OutputEncodeError> {
        let sat = |v: u64| Value::Raw(v.min(u64::from(u16::MAX)) as i64);
        let counters = [
            sat(report.rejected_crc),
            sat(report.rejected_sequence),
            Value::Raw(i64::from(report.calibration_valid)),
            sat(report.rejected_decode),
            sat(report.imu_gaps),
            sat(report.st_rejected),
            sat(report.bus_error_frames),
            sat(report.tx_retries),
            sat(report.log_dropped),
            Value::Raw(i64::from(report.fault_flags.0)),
            Value::Raw(i64::from(report.st_outlier_percent.min(100))),
            sat(report.imu_restarts),
            sat(report.clock_steps),
            sat(report.imu_implausible),
            sat(report.imu_status_bad),
            sat(report.core_restarts),
            sat(report.output_saturated),
        ];
        let map = &self.map;
        let clamped = &mut self.clamped;
        // Which counters (indices into `counters`) each page carries, as
        // the multiplexed signals of `ADS_Status`.
        let pages: [&[usize]; 8] = [
            &[0, 1, 2],
            &[3, 4],
            &[5, 6],
            &[7, 8],
            &[9, 10, 11],
            &[12, 13],
            &[14, 15],
            &[16],
        ];
        for (page, members) in pages.iter().enumerate() {
            let counter = self.status_counter;
            self.status_counter = (self.status_counter + 1) % 16;
            let mut values = [Value::Skip; 2 + 17];
            values[0] = Value::Raw(report.mode as i64);
            values[1] = Value::Raw(page as i64);
            for &i in members.iter() {
                values[2 + i] = counters[i];
            }
            out.push(frame(clamped, &map.status, counter, &values)?);
        }
        Ok(())
    }
}

/// One head's mounting-error frame (valid: the calibration carries it)
/// and its 1σ frame; zeros without one.
fn head_mounting_frames(
    clamped: &mut u64,
    messages: &HeadMountingMessages,
    counter: u8,
    head: Option<&HeadMountingError>,
    out: &mut Vec<CanFrame>,
) -> Result<(), OutputEncodeError> {
    let (known, h) = match head {
        Some(h) => (1, *h),
        None => (0, HeadMountingError::default()),
    };
    let [ex, ey, ez] = h.error;
    out.push(frame(
        clamped,
        &messages.error,
        counter,
        &[
            Value::Raw(known),
            Value::Si(ex),
            Value::Si(ey),
            Value::Si(ez),
        ],
    )?);
    let [sx, sy, sz] = h.sigma;
    out.push(frame(
        clamped,
        &messages.sigma,
        counter,
        &[Value::Si(sx), Value::Si(sy), Value::Si(sz)],
    )?);
    Ok(())
}

/// The full gyro model's four frames: per-axis scale relative to m̂ (so that
/// s_i = m̂ + the value), non-orthogonality, and their 1σ, each with a valid
/// bit (the calibration carries the matrix, resp. its σ); zeros without.
fn gyro_matrix_frames(
    clamped: &mut u64,
    messages: &GyroMatrixMessages,
    counter: u8,
    calibration: Option<&Calibration>,
    out: &mut Vec<CanFrame>,
) -> Result<(), OutputEncodeError> {
    let split = calibration.and_then(|c| {
        let parts = decompose_matrix(&from_row_major(&c.gyro_matrix?));
        Some((
            parts.scale_per_axis.add_scalar(-c.scale_error),
            parts.nonorthogonality,
        ))
    });
    let sigma = calibration.and_then(|c| c.uncertainty?.gyro_matrix_sigma);
    let (known, (scale, abc)) = match split {
        Some((scale, abc)) => (1, (scale.into(), abc.into())),
        None => (0, ([0.0; 3], [0.0; 3])),
    };
    let (sigma_known, s) = match sigma {
        Some(s) => (1, s),
        None => (0, GyroMatrixSigma::default()),
    };
    for (message, valid, [x, y, z]) in [
        (&messages.axis_scale, known, scale),
        (&messages.nonorthogonality, known, abc),
        (&messages.axis_scale_sigma, sigma_known, s.scale_per_axis),
        (
            &messages.nonorthogonality_sigma,
            sigma_known,
            s.nonorthogonality,
        ),
    ] {
        out.push(frame(
            clamped,
            message,
            counter,
            &[Value::Raw(valid), Value::Si(x), Value::Si(y), Value::Si(z)],
        )?);
    }
    Ok(())
}

/// The calibration's 1σ frame and its observability frame. An accepted
/// calibration passed the observability condition, so the flag is its
/// uncertainty's presence (a state file may lack it); zeros without one.
/// With no calibration in use the observability frame shows the filter's
/// live progress instead (live flag 1: its observability condition now and
/// σ_worst now; σ of the scale 0, no scale is sent), so that the bus shows
/// the calibration coming before the first acceptance.
fn uncertainty_frames(
    clamped: &mut u64,
    messages: &CalibrationUncertaintyMessages,
    counter: u8,
    (uncertainty, progress): (
        Option<&CalibrationUncertainty>,
        Option<&CalibrationProgress>,
    ),
    out: &mut Vec<CanFrame>,
) -> Result<(), OutputEncodeError> {
    let (known, u) = match uncertainty {
        Some(u) => (1, *u),
        None => (0, CalibrationUncertainty::default()),
    };
    // Without a live flag in the DBC the frame describes the calibration in
    // use only (mapping::outputs).
    let has_live_flag = messages.observability.signals.len() > 3;
    let progress = progress.filter(|_| has_live_flag);
    let (observable, worst_sigma, live) = match progress {
        Some(p) => (i64::from(p.observable), p.worst_sigma, 1),
        None => (known, u.worst_sigma, 0),
    };
    let [sx, sy, sz] = u.misalignment_sigma;
    out.push(frame(
        clamped,
        &messages.sigma,
        counter,
        &[
            Value::Raw(known),
            Value::Si(sx),
            Value::Si(sy),
            Value::Si(sz),
        ],
    )?);
    out.push(frame(
        clamped,
        &messages.observability,
        counter,
        &[
            Value::Raw(observable),
            Value::Si(u.scale_error_sigma),
            Value::Si(worst_sigma),
            Value::Raw(live),
        ][..messages.observability.signals.len().min(4)],
    )?);
    Ok(())
}

fn frame(
    clamped: &mut u64,
    message: &OutputMessage,
    counter: u8,
    values: &[Value],
) -> Result<CanFrame, OutputEncodeError> {
    let err = |detail: String| OutputEncodeError {
        message: message.message.name.clone(),
        detail,
    };
    let mut data = [0u8; 64];
    let payload = data
        .get_mut(..message.message.size)
        .ok_or_else(|| err(format!("message size {} > 64", message.message.size)))?;
    for (signal, value) in message.signals.iter().zip(values) {
        match *value {
            Value::Skip => {}
            Value::Raw(raw) => signal
                .signal
                .encode_raw(raw, payload)
                .map_err(|e| err(e.to_string()))?,
            Value::Si(si) => {
                let physical = clamp(clamped, signal, si / signal.to_si);
                signal
                    .signal
                    .encode(physical, payload)
                    .map_err(|e| err(e.to_string()))?
            }
        }
    }
    let id = message.message.id;
    if let (Some(crc), Some(counter_signal)) = (&message.message.crc, &message.message.counter) {
        e2e::try_seal(payload, id, crc, counter_signal, counter).map_err(|e| err(e.to_string()))?;
    } else if let Some(counter_signal) = &message.message.counter {
        counter_signal
            .encode_raw(i64::from(counter), payload)
            .map_err(|e| err(e.to_string()))?;
    }
    let frame = if message.message.size <= 8 {
        CanFrame::classic(id, payload)
    } else {
        CanFrame::fd(id, payload, 0)
    };
    frame.map_err(|e| err(e.to_string()))
}

fn clamp(clamped: &mut u64, signal: &SiSignal, physical: f64) -> f64 {
    let s: &Signal = &signal.signal;
    if !physical.is_finite() {
        *clamped += 1;
        return 0.0;
    }
    if !s.has_range() {
        return physical;
    }
    let (lo, hi) = (s.min.min(s.max), s.max.max(s.min));
    if physical < lo || physical > hi {
        *clamped += 1;
    }
    physical.clamp(lo, hi)
}

#[derive(Debug, Clone, Copy)]
enum Value {
    /// Leave the signal's bits zero (a multiplexed signal of another page).
    Skip,
    /// A raw integer (flags, modes, counters, wire times).
    Raw(i64),
    /// An SI value, converted with the signal's unit factor.
    Si(f64),
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::dbc::Database;
    use crate::estimator::types::HealthFlags;
    use crate::gateway::mapping::OutputMapping;
    use crate::gateway::sensors::units::{ARCSEC, DEG};
    use approx::assert_abs_diff_eq;
    use nalgebra::{UnitQuaternion, Vector3};

    fn encoder(db: &Database) -> OutputEncoder {
        OutputEncoder::new(OutputMapping::default().resolve(db, "ads.dbc").unwrap())
    }

    fn message_names<'a>(db: &'a Database, frames: &[CanFrame]) -> Vec<&'a str> {
        frames
            .iter()
            .map(|f| db.message_by_id(f.id()).unwrap().name.as_str())
            .collect()
    }

    fn value(db: &Database, frame: &CanFrame, signal: &str) -> f64 {
        let decoded = db.decode(frame).unwrap();
        decoded
            .signals
            .iter()
            .find(|(s, _)| s.name == signal)
            .map(|(_, v)| *v)
            .unwrap()
    }

    #[test]
    fn an_output_group_decodes_back_to_its_values() {
        let db = Database::builtin_ads();
        let mut enc = encoder(&db);
        let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 2.9);
        let output = AttitudeOutput {
            tov: 4500.125,
            q_inertial_to_body: q,
            omega_body: Vector3::new(1.0, -2.0, 4.0) * DEG,
            bias_g: Vector3::new(0.5, -0.25, 1.0) * ARCSEC,
            attitude_sigma_body: Vector3::new(0.07, 0.5, 7000.0) * ARCSEC,
            bias_sigma_body: Vector3::new(6e-3, 0.3, 1.0) * ARCSEC,
            roll_yaw_pitch_orbital: [10.0 * DEG, -20.0 * DEG, 179.0 * DEG],
            mode: Mode::AstroCorrected,
            health: HealthFlags(HealthFlags::ST_STALE),
        };
        let mut frames = Vec::new();
        enc.encode_attitude(&output, &mut frames).unwrap();
        assert_eq!(frames.len(), 13);
        let by_name = |name: &str| {
            frames
                .iter()
                .find(|f| db.message_by_id(f.id()).unwrap().name == name)
                .unwrap()
        };
        let sign = q.w.signum();
        assert_abs_diff_eq!(
            value(&db, by_name("ADS_Attitude_W"), "ADS_QuatW"),
            sign * q.w,
            epsilon = 1e-9
        );
        assert_abs_diff_eq!(
            value(&db, by_name("ADS_Attitude_Z"), "ADS_QuatZ"),
            sign * q.k,
            epsilon = 1e-9
        );
        assert_abs_diff_eq!(
            value(&db, by_name("ADS_Rate_XY"), "ADS_RateY"),
            -7200.0,
            epsilon = 5e-3
        );
        assert_abs_diff_eq!(
            value(&db, by_name("ADS_GyroBias"), "ADS_BiasZ"),
            1.0,
            epsilon = 5e-3
        );
        assert_abs_diff_eq!(
            value(&db, by_name("ADS_OrbitAngles_Pitch"), "ADS_Pitch"),
            179.0,
            epsilon = 1e-5
        );
        let sigma = by_name("ADS_AttitudeSigma_XY");
        assert_abs_diff_eq!(value(&db, sigma, "ADS_AttSigmaX"), 0.07, epsilon = 1e-4);
        assert_abs_diff_eq!(value(&db, sigma, "ADS_AttSigmaY"), 0.5, epsilon = 1e-4);
        // 7000 arcsec is beyond the signal's range: clamped to it, counted.
        let sigma_z = value(&db, by_name("ADS_AttitudeSigma_Z"), "ADS_AttSigmaZ");
        assert_abs_diff_eq!(sigma_z, 6710.8863, epsilon = 1e-4);
        assert_eq!(enc.clamped_values(), 1);
        let bias_sigma = by_name("ADS_BiasSigma");
        // The bias's own quantisation (0.004″/s LSB) is added: √(6e-3² +
        // 0.004²/12) = 6.11e-3″/s, on the σ signal's 2e-4 grid 6.2e-3.
        assert_abs_diff_eq!(
            value(&db, bias_sigma, "ADS_BiasSigmaX"),
            (6e-3f64.powi(2) + 0.004f64.powi(2) / 12.0).sqrt(),
            epsilon = 1e-4
        );
        assert_abs_diff_eq!(
            value(&db, bias_sigma, "ADS_BiasSigmaZ"),
            1.0,
            epsilon = 2e-4
        );
        let time = frames.last().unwrap();
        assert_eq!(
            db.message_by_id(time.id()).unwrap().name,
            "ADS_Attitude_Time"
        );
        let tov = value(&db, time, "ADS_TimeOfValidity");
        assert_abs_diff_eq!(
            tov,
            (4500.125e6_f64).rem_euclid(4294967296.0),
            epsilon = 0.5
        );
        assert_abs_diff_eq!(value(&db, time, "ADS_Mode"), 1.0);
        // One counter for the whole group, and every CRC valid.
        for f in &frames {
            let m = db.message_by_id(f.id()).unwrap();
            assert_abs_diff_eq!(value(&db, f, "E2E_Counter"), 0.0);
            e2e::check(f, m.signal("E2E_CRC").unwrap()).unwrap();
        }
    }

    #[test]
    fn out_of_range_rates_are_clamped_and_counted() {
        let db = Database::builtin_ads();
        let mut enc = encoder(&db);
        let output = AttitudeOutput {
            tov: 1.0,
            q_inertial_to_body: UnitQuaternion::identity(),
            omega_body: Vector3::new(100.0 * DEG, 0.0, 0.0),
            bias_g: Vector3::zeros(),
            attitude_sigma_body: Vector3::zeros(),
            bias_sigma_body: Vector3::zeros(),
            roll_yaw_pitch_orbital: [0.0; 3],
            mode: Mode::InertialOnly,
            health: HealthFlags::default(),
        };
        let mut frames = Vec::new();
        enc.encode_attitude(&output, &mut frames).unwrap();
        assert_eq!(enc.clamped_values(), 1);
        assert_abs_diff_eq!(
            value(&db, &frames[4], "ADS_RateX"),
            335544.31,
            epsilon = 5e-3
        );
    }

    /// With the full gyro model the group carries M̂'s per-axis scale
    /// (relative to m̂) and non-orthogonality with their 1σ before the scale
    /// frame; with the paper model (the default) none of them.
    #[test]
    fn the_full_model_sends_its_split_of_the_gyro_matrix() {
        use crate::estimator::calibration::gyro_model::to_row_major;
        use crate::estimator::imu::compensation::Compensation;
        let db = Database::builtin_ads();
        let d = Vector3::new(3e-4, -2e-4, 4.5e-4);
        let mut t = nalgebra::Matrix3::identity() + nalgebra::Matrix3::from_diagonal(&d);
        t[(1, 0)] = 12.0 * ARCSEC;
        t[(2, 0)] = -25.0 * ARCSEC;
        t[(2, 1)] = 18.0 * ARCSEC;
        let delta = Vector3::new(20.0, -15.0, 30.0) * ARCSEC;
        let m = t * 1.005 * Compensation::misalignment_matrix(&delta);
        let scale = d.map(|s| 1.005 * (1.0 + s) - 1.0);
        let sigma = GyroMatrixSigma {
            scale_per_axis: [4.6e-7, 5.0e-7, 4.1e-7],
            nonorthogonality: [0.141 * ARCSEC, 0.132 * ARCSEC, 0.130 * ARCSEC],
        };
        let calibration = Calibration {
            misalignment: delta.into(),
            scale_error: scale.mean(),
            accepted_at: 690.3,
            count: 2,
            uncertainty: Some(CalibrationUncertainty {
                gyro_matrix_sigma: Some(sigma),
                ..CalibrationUncertainty::default()
            }),
            gyro_matrix: Some(to_row_major(&m)),
            head_mounting: [None, None],
        };
        let mut enc = encoder(&db).with_gyro_model(GyroModel::Full);
        let mut frames = Vec::new();
        enc.encode_calibration(Some(&calibration), None, &mut frames)
            .unwrap();
        let names = message_names(&db, &frames);
        assert_eq!(
            names[3..],
            [
                "ADS_Calibration_AxisScale",
                "ADS_Calibration_NonOrthogonality",
                "ADS_Calibration_AxisScaleSigma",
                "ADS_Calibration_NonOrthSigma",
                "ADS_Calibration_Scale"
            ]
        );
        for (k, axis) in ["X", "Y", "Z"].into_iter().enumerate() {
            // Within half an LSB (5e-8) of s_i − m̂.
            let got = value(&db, &frames[3], &format!("ADS_AxisScale{axis}"));
            assert_abs_diff_eq!(got, scale[k] - scale.mean(), epsilon = 2.5e-8 + 1e-15);
            let got = value(&db, &frames[5], &format!("ADS_AxisScaleSigma{axis}"));
            assert_abs_diff_eq!(got, sigma.scale_per_axis[k], epsilon = 5e-9 + 1e-15);
        }
        // T_yx/T_xx = a/(1 + d_x), T_zx/T_xx = b/(1 + d_x), T_zy/T_yy = c/(1 + d_y).
        let abc = [12.0 / (1.0 + d.x), -25.0 / (1.0 + d.x), 18.0 / (1.0 + d.y)];
        for (k, axis) in ["A", "B", "C"].into_iter().enumerate() {
            let got = value(&db, &frames[4], &format!("ADS_NonOrth{axis}"));
            assert_abs_diff_eq!(got, abc[k], epsilon = 5e-3 + 1e-9);
            let got = value(&db, &frames[6], &format!("ADS_NonOrthSigma{axis}"));
            assert_abs_diff_eq!(
                got,
                sigma.nonorthogonality[k] / ARCSEC,
                epsilon = 5e-4 + 1e-9
            );
        }
        for (frame, valid) in [
            (3, "ADS_AxisScaleValid"),
            (4, "ADS_NonOrthValid"),
            (5, "ADS_AxisScaleSigmaValid"),
            (6, "ADS_NonOrthSigmaValid"),
        ] {
            assert_abs_diff_eq!(value(&db, &frames[frame], valid), 1.0);
        }
        assert_eq!(enc.clamped_values(), 0);
        // No calibration: the frames go out, flagged unknown.
        frames.clear();
        enc.encode_calibration(None, None, &mut frames).unwrap();
        assert_eq!(frames.len(), 8);
        assert_abs_diff_eq!(value(&db, &frames[3], "ADS_AxisScaleValid"), 0.0);
        assert_abs_diff_eq!(value(&db, &frames[6], "ADS_NonOrthSigmaValid"), 0.0);
        // The paper model: none of them, whatever the calibration holds.
        frames.clear();
        encoder(&db)
            .encode_calibration(Some(&calibration), None, &mut frames)
            .unwrap();
        assert_eq!(frames.len(), 4);
    }

    #[test]
    fn a_calibration_group_carries_its_uncertainty_and_observability() {
        let db = Database::builtin_ads();
        let mut enc = encoder(&db);
        let calibration = Calibration {
            misalignment: [20.0 * ARCSEC, -15.0 * ARCSEC, 30.0 * ARCSEC],
            scale_error: 0.005,
            accepted_at: 612.4,
            count: 2,
            uncertainty: Some(CalibrationUncertainty {
                misalignment_sigma: [0.04 * ARCSEC, 0.035 * ARCSEC, 0.05 * ARCSEC],
                scale_error_sigma: 1e-7,
                worst_sigma: 0.06 * ARCSEC,
                gyro_matrix_sigma: None,
            }),
            gyro_matrix: None,
            head_mounting: [None, None],
        };
        let mut frames = Vec::new();
        enc.encode_calibration(Some(&calibration), None, &mut frames)
            .unwrap();
        let names = message_names(&db, &frames);
        assert_eq!(
            names,
            [
                "ADS_Calibration_Alignment",
                "ADS_Calibration_Sigma",
                "ADS_Calibration_Observability",
                "ADS_Calibration_Scale"
            ]
        );
        assert_abs_diff_eq!(value(&db, &frames[0], "ADS_AlignY"), -15.0, epsilon = 5e-3);
        assert_abs_diff_eq!(value(&db, &frames[1], "ADS_CalibSigmaValid"), 1.0);
        assert_abs_diff_eq!(
            value(&db, &frames[1], "ADS_AlignSigmaX"),
            0.04,
            epsilon = 5e-4
        );
        assert_abs_diff_eq!(
            value(&db, &frames[1], "ADS_AlignSigmaZ"),
            0.05,
            epsilon = 5e-4
        );
        assert_abs_diff_eq!(value(&db, &frames[2], "ADS_CalibObservable"), 1.0);
        assert_abs_diff_eq!(
            value(&db, &frames[2], "ADS_ScaleSigma"),
            1e-7,
            epsilon = 5e-11
        );
        assert_abs_diff_eq!(
            value(&db, &frames[2], "ADS_CalibWorstSigma"),
            0.06,
            epsilon = 5e-5
        );
        // One counter for the group, every CRC valid.
        for f in &frames {
            let m = db.message_by_id(f.id()).unwrap();
            assert_abs_diff_eq!(value(&db, f, "E2E_Counter"), 0.0);
            e2e::check(f, m.signal("E2E_CRC").unwrap()).unwrap();
        }
        // Without a calibration (or its uncertainty): flags 0, σ 0.
        frames.clear();
        let without = Calibration {
            uncertainty: None,
            ..calibration
        };
        for c in [None, Some(&without)] {
            frames.clear();
            enc.encode_calibration(c, None, &mut frames).unwrap();
            assert_abs_diff_eq!(value(&db, &frames[1], "ADS_CalibSigmaValid"), 0.0);
            assert_abs_diff_eq!(value(&db, &frames[1], "ADS_AlignSigmaY"), 0.0);
            assert_abs_diff_eq!(value(&db, &frames[2], "ADS_CalibObservable"), 0.0);
            assert_abs_diff_eq!(value(&db, &frames[2], "ADS_CalibWorstSigma"), 0.0);
            assert_abs_diff_eq!(value(&db, &frames[2], "ADS_CalibLive"), 0.0);
        }
        // Before the first acceptance: the filter's live progress, flagged
        // live; a calibration in use takes precedence over it.
        for (observable, worst_arcsec) in [(false, 1190.9), (true, 0.4321)] {
            let progress = CalibrationProgress {
                worst_sigma: worst_arcsec * ARCSEC,
                observable,
            };
            frames.clear();
            enc.encode_calibration(None, Some(&progress), &mut frames)
                .unwrap();
            assert_abs_diff_eq!(value(&db, &frames[0], "ADS_CalibValid"), 0.0);
            assert_abs_diff_eq!(value(&db, &frames[1], "ADS_CalibSigmaValid"), 0.0);
            assert_abs_diff_eq!(value(&db, &frames[2], "ADS_CalibLive"), 1.0);
            assert_abs_diff_eq!(
                value(&db, &frames[2], "ADS_CalibObservable"),
                f64::from(u8::from(observable))
            );
            assert_abs_diff_eq!(
                value(&db, &frames[2], "ADS_CalibWorstSigma"),
                worst_arcsec,
                epsilon = 5e-5
            );
            assert_abs_diff_eq!(value(&db, &frames[2], "ADS_ScaleSigma"), 0.0);
            frames.clear();
            enc.encode_calibration(Some(&calibration), Some(&progress), &mut frames)
                .unwrap();
            assert_abs_diff_eq!(value(&db, &frames[2], "ADS_CalibLive"), 0.0);
            assert_abs_diff_eq!(
                value(&db, &frames[2], "ADS_CalibWorstSigma"),
                0.06,
                epsilon = 5e-5
            );
        }
        assert_eq!(enc.clamped_values(), 0);
    }

    #[test]
    fn status_pages_carry_their_counters() {
        let db = Database::builtin_ads();
        let mut enc = encoder(&db);
        let report = StatusReport {
            rejected_crc: 7,
            imu_gaps: 70_000,
            tx_retries: 3,
            fault_flags: FaultFlags(FaultFlags::IMU_LOST | FaultFlags::STAR_TRACKER_LOST),
            st_outlier_percent: 12,
            clock_steps: 2,
            core_restarts: 1,
            output_saturated: 4,
            ..StatusReport::default()
        };
        let mut frames = Vec::new();
        enc.encode_status(&report, &mut frames).unwrap();
        assert_eq!(frames.len(), 8);
        assert_abs_diff_eq!(value(&db, &frames[0], "ADS_RejectedCrc"), 7.0);
        assert_abs_diff_eq!(value(&db, &frames[1], "ADS_ImuGaps"), 65535.0);
        assert_abs_diff_eq!(value(&db, &frames[3], "ADS_TxRetries"), 3.0);
        assert_abs_diff_eq!(value(&db, &frames[4], "ADS_FaultFlags"), 3.0);
        assert_abs_diff_eq!(value(&db, &frames[4], "ADS_StOutlierRate"), 12.0);
        assert_abs_diff_eq!(value(&db, &frames[5], "ADS_ClockSteps"), 2.0);
        assert_abs_diff_eq!(value(&db, &frames[6], "ADS_CoreRestarts"), 1.0);
        assert_abs_diff_eq!(value(&db, &frames[7], "ADS_OutputSaturated"), 4.0);
    }
}
