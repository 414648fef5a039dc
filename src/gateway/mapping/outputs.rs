//! The names of the quantities the gateway writes (defaults: `dbc/ads.dbc`).

use serde::{Deserialize, Serialize};

use crate::can::dbc::{Database, Message, Signal};
use crate::estimator::calibration::head_alignment::ALIGNED_HEADS;
use crate::gateway::sensors::units;

use super::{MappingError, ResolvedMessage, Resolver, SiSignal};

names_struct!(AttitudeWNames, "ADS_Attitude_W" { component = "ADS_QuatW" });
names_struct!(AttitudeXNames, "ADS_Attitude_X" { component = "ADS_QuatX" });
names_struct!(AttitudeYNames, "ADS_Attitude_Y" { component = "ADS_QuatY" });
names_struct!(AttitudeZNames, "ADS_Attitude_Z" { component = "ADS_QuatZ" });
names_struct!(
    /// The completing frame of an output group.
    AttitudeTimeNames, "ADS_Attitude_Time" {
        mode = "ADS_Mode", time_of_validity = "ADS_TimeOfValidity", health_flags = "ADS_HealthFlags"
    }
);
names_struct!(RateXyNames, "ADS_Rate_XY" { rate_x = "ADS_RateX", rate_y = "ADS_RateY" });
names_struct!(RateZNames, "ADS_Rate_Z" { rate_z = "ADS_RateZ" });
names_struct!(GyroBiasNames, "ADS_GyroBias" { bias_x = "ADS_BiasX", bias_y = "ADS_BiasY", bias_z = "ADS_BiasZ" });
names_struct!(RollYawNames, "ADS_OrbitAngles_RollYaw" { roll = "ADS_Roll", yaw = "ADS_Yaw" });
names_struct!(PitchNames, "ADS_OrbitAngles_Pitch" { pitch = "ADS_Pitch" });
names_struct!(
    /// 1σ of the attitude error, body x and y.
    AttitudeSigmaXyNames, "ADS_AttitudeSigma_XY" { sigma_x = "ADS_AttSigmaX", sigma_y = "ADS_AttSigmaY" }
);
names_struct!(
    /// 1σ of the attitude error, body z.
    AttitudeSigmaZNames, "ADS_AttitudeSigma_Z" { sigma_z = "ADS_AttSigmaZ" }
);
names_struct!(
    /// 1σ of the bias error.
    BiasSigmaNames, "ADS_BiasSigma" {
        sigma_x = "ADS_BiasSigmaX", sigma_y = "ADS_BiasSigmaY", sigma_z = "ADS_BiasSigmaZ"
    }
);
names_struct!(
    AlignmentNames, "ADS_Calibration_Alignment" {
        valid = "ADS_CalibValid", align_x = "ADS_AlignX", align_y = "ADS_AlignY", align_z = "ADS_AlignZ"
    }
);
names_struct!(
    ScaleNames, "ADS_Calibration_Scale" {
        valid = "ADS_ScaleValid", scale_factor_error = "ADS_ScaleFactorError",
        calibration_count = "ADS_CalibrationCount", calibration_time = "ADS_CalibrationTime"
    }
);
names_struct!(
    /// 1σ of the calibration in use, per misalignment axis.
    CalibrationSigmaNames, "ADS_Calibration_Sigma" {
        valid = "ADS_CalibSigmaValid", sigma_x = "ADS_AlignSigmaX", sigma_y = "ADS_AlignSigmaY",
        sigma_z = "ADS_AlignSigmaZ"
    }
);
names_struct!(
    /// 1σ of the scale and the observability measure of the calibration in
    /// use, or (`live` 1) the calibration filter's progress before one is.
    CalibrationObservabilityNames, "ADS_Calibration_Observability" {
        observable = "ADS_CalibObservable", scale_sigma = "ADS_ScaleSigma",
        worst_sigma = "ADS_CalibWorstSigma", live = "ADS_CalibLive"
    }
);
names_struct!(
    /// Head 2's mounting error in the calibration in use.
    Head2MountingNames, "ADS_Calibration_Head2Mounting" {
        valid = "ADS_Head2MountValid", error_x = "ADS_Head2MountX", error_y = "ADS_Head2MountY",
        error_z = "ADS_Head2MountZ"
    }
);
names_struct!(
    /// 1σ of head 2's mounting error.
    Head2MountingSigmaNames, "ADS_Calibration_Head2MountSigma" {
        sigma_x = "ADS_Head2MountSigmaX", sigma_y = "ADS_Head2MountSigmaY",
        sigma_z = "ADS_Head2MountSigmaZ"
    }
);
names_struct!(
    /// Head 3's mounting error in the calibration in use.
    Head3MountingNames, "ADS_Calibration_Head3Mounting" {
        valid = "ADS_Head3MountValid", error_x = "ADS_Head3MountX", error_y = "ADS_Head3MountY",
        error_z = "ADS_Head3MountZ"
    }
);
names_struct!(
    /// 1σ of head 3's mounting error.
    Head3MountingSigmaNames, "ADS_Calibration_Head3MountSigma" {
        sigma_x = "ADS_Head3MountSigmaX", sigma_y = "ADS_Head3MountSigmaY",
        sigma_z = "ADS_Head3MountSigmaZ"
    }
);
names_struct!(
    /// The 1 Hz status message; `page` is its multiplexor.
    StatusNames, "ADS_Status" {
        mode = "ADS_StatusMode", page = "ADS_StatusPage",
        rejected_crc = "ADS_RejectedCrc", rejected_sequence = "ADS_RejectedSequence",
        calibration_valid = "ADS_CalibrationValid", rejected_decode = "ADS_RejectedDecode",
        imu_gaps = "ADS_ImuGaps", st_rejected = "ADS_StRejected",
        bus_error_frames = "ADS_BusErrorFrames", tx_retries = "ADS_TxRetries",
        log_dropped = "ADS_LogDropped", fault_flags = "ADS_FaultFlags",
        st_outlier_rate = "ADS_StOutlierRate", imu_restarts = "ADS_ImuRestarts",
        clock_steps = "ADS_ClockSteps", imu_implausible = "ADS_ImuImplausible",
        imu_status_bad = "ADS_ImuStatusBad", core_restarts = "ADS_CoreRestarts",
        output_saturated = "ADS_OutputSaturated"
    }
);

/// The names of every quantity the gateway writes.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputMapping {
    pub attitude_w: AttitudeWNames,
    pub attitude_x: AttitudeXNames,
    pub attitude_y: AttitudeYNames,
    pub attitude_z: AttitudeZNames,
    pub attitude_time: AttitudeTimeNames,
    pub rate_xy: RateXyNames,
    pub rate_z: RateZNames,
    pub gyro_bias: GyroBiasNames,
    pub roll_yaw: RollYawNames,
    pub pitch: PitchNames,
    pub attitude_sigma_xy: AttitudeSigmaXyNames,
    pub attitude_sigma_z: AttitudeSigmaZNames,
    pub bias_sigma: BiasSigmaNames,
    pub alignment: AlignmentNames,
    pub scale: ScaleNames,
    /// The calibration's 1σ (sent only when the DBC has the message).
    pub calibration_sigma: CalibrationSigmaNames,
    /// The calibration's scale 1σ and observability (sent with
    /// `calibration_sigma`).
    pub calibration_observability: CalibrationObservabilityNames,
    /// Head 2's mounting error and its 1σ (sent when the DBC has the
    /// messages and the configuration has head 2).
    pub head2_mounting: Head2MountingNames,
    pub head2_mounting_sigma: Head2MountingSigmaNames,
    /// Head 3's, likewise.
    pub head3_mounting: Head3MountingNames,
    pub head3_mounting_sigma: Head3MountingSigmaNames,
    /// The full gyro model's per-axis scale, non-orthogonality and their
    /// 1σ (sent when the DBC has them and the configuration estimates the
    /// full model).
    pub gyro_matrix: super::gyro_matrix_outputs::GyroMatrixNames,
    pub status: StatusNames,
    /// The current-time output group (sent only when the DBC has it).
    pub current_time: super::current_outputs::CurrentTimeNames,
}

/// One output message with its signals (SI factors where physical).
#[derive(Debug, Clone)]
pub struct OutputMessage {
    pub message: ResolvedMessage,
    pub signals: Vec<SiSignal>,
}

/// The output mapping checked against a database. Signal order in each
/// message is the order of the fields in the names struct.
#[derive(Debug, Clone)]
pub struct ResolvedOutputMapping {
    /// W, X, Y, Z.
    pub attitude: [OutputMessage; 4],
    /// mode, time_of_validity, health_flags.
    pub attitude_time: OutputMessage,
    pub rate_xy: OutputMessage,
    pub rate_z: OutputMessage,
    pub gyro_bias: OutputMessage,
    pub roll_yaw: OutputMessage,
    pub pitch: OutputMessage,
    pub attitude_sigma_xy: OutputMessage,
    pub attitude_sigma_z: OutputMessage,
    pub bias_sigma: OutputMessage,
    /// valid, x, y, z.
    pub alignment: OutputMessage,
    /// valid, scale_factor_error, calibration_count, calibration_time.
    pub scale: OutputMessage,
    /// The calibration's uncertainty frames; None when the DBC does not
    /// define `ADS_Calibration_Sigma` (a bus definition older than them).
    pub calibration_uncertainty: Option<CalibrationUncertaintyMessages>,
    /// Heads 2 and 3's mounting frames; None for a head whose mounting
    /// message the DBC does not define.
    pub head_mounting: [Option<HeadMountingMessages>; ALIGNED_HEADS],
    /// The full gyro model's frames; None when the DBC does not define
    /// `ADS_Calibration_AxisScale`.
    pub gyro_matrix: Option<super::gyro_matrix_outputs::GyroMatrixMessages>,
    /// mode, page, then the counters in [`StatusNames`] order.
    pub status: OutputMessage,
    /// The current-time group; None when the DBC does not define it.
    pub current_time: Option<super::current_outputs::ResolvedCurrentTime>,
}

/// The two frames that carry a calibration's uncertainty.
#[derive(Debug, Clone)]
pub struct CalibrationUncertaintyMessages {
    /// valid, sigma_x, sigma_y, sigma_z.
    pub sigma: OutputMessage,
    /// observable, scale_sigma, worst_sigma, live.
    pub observability: OutputMessage,
}

/// The two frames that carry one head's mounting error.
#[derive(Debug, Clone)]
pub struct HeadMountingMessages {
    /// valid, error_x, error_y, error_z.
    pub error: OutputMessage,
    /// sigma_x, sigma_y, sigma_z.
    pub sigma: OutputMessage,
}

pub(super) type Convert = fn(&str) -> Option<f64>;

/// One output message resolved: its E2E signals and `fields` (mapping key
/// suffix, signal name, expected unit kind) in that order.
pub(super) fn output_message(
    r: &Resolver,
    key: &str,
    name: &str,
    e2e: &super::E2eNames,
    fields: &[(&str, &str, (&'static str, Convert))],
) -> Result<OutputMessage, MappingError> {
    let (m, message): (&Message, ResolvedMessage) = r.resolved_message(key, name, e2e)?;
    let signals = fields
        .iter()
        .map(|(field, signal, (expected, convert))| {
            r.si_signal(m, &format!("{key}.{field}"), signal, expected, *convert)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(OutputMessage { message, signals })
}

/// One quaternion-component message of an attitude group: (message, E2E
/// names, component signal).
pub(super) type ComponentNames<'a> = (&'a str, &'a super::E2eNames, &'a str);

/// The W, X, Y, Z messages of an attitude group, under the mapping keys
/// `{prefix}.attitude_w` … (`outputs`, `outputs.current_time`).
pub(super) fn attitude_messages(
    r: &Resolver,
    prefix: &str,
    [w, x, y, z]: [ComponentNames; 4],
) -> Result<[OutputMessage; 4], MappingError> {
    let component = |part: &str, (message, e2e, signal): ComponentNames| {
        output_message(
            r,
            &format!("{prefix}.{part}"),
            message,
            e2e,
            &[("component", signal, PLAIN)],
        )
    };
    Ok([
        component("attitude_w", w)?,
        component("attitude_x", x)?,
        component("attitude_y", y)?,
        component("attitude_z", z)?,
    ])
}

/// The rate messages of a group, `{prefix}.rate_xy` and `{prefix}.rate_z`.
pub(super) fn rate_messages(
    r: &Resolver,
    prefix: &str,
    xy: (&str, &super::E2eNames, &str, &str),
    z: (&str, &super::E2eNames, &str),
) -> Result<(OutputMessage, OutputMessage), MappingError> {
    let rate_xy = output_message(
        r,
        &format!("{prefix}.rate_xy"),
        xy.0,
        xy.1,
        &[("rate_x", xy.2, RATE), ("rate_y", xy.3, RATE)],
    )?;
    let rate_z = output_message(
        r,
        &format!("{prefix}.rate_z"),
        z.0,
        z.1,
        &[("rate_z", z.2, RATE)],
    )?;
    Ok((rate_xy, rate_z))
}

fn dimensionless(_: &str) -> Option<f64> {
    Some(1.0)
}

pub(super) const ANGLE: (&str, Convert) =
    ("an angle unit (rad, deg, arcsec ...)", units::angle_to_rad);
pub(super) const RATE: (&str, Convert) = (
    "a rate unit (rad/s, deg/s, arcsec/s ...)",
    units::rate_to_rad_s,
);
pub(super) const TIME: (&str, Convert) = ("a time unit (s, ms, us)", units::time_to_s);
pub(super) const PLAIN: (&str, Convert) = ("no unit", dimensionless);

impl OutputMapping {
    /// Checks every name against `db` (named `dbc_name` in errors).
    pub fn resolve(
        &self,
        db: &Database,
        dbc_name: &str,
    ) -> Result<ResolvedOutputMapping, MappingError> {
        let r = Resolver { db, dbc_name };
        let msg = |key: &str,
                   name: &str,
                   e2e: &super::E2eNames,
                   fields: &[(&str, &str, (&'static str, Convert))]| {
            output_message(&r, key, name, e2e, fields)
        };
        let s = &self.status;
        let attitude = attitude_messages(
            &r,
            "outputs",
            [
                (
                    &self.attitude_w.message,
                    &self.attitude_w.e2e,
                    &self.attitude_w.component,
                ),
                (
                    &self.attitude_x.message,
                    &self.attitude_x.e2e,
                    &self.attitude_x.component,
                ),
                (
                    &self.attitude_y.message,
                    &self.attitude_y.e2e,
                    &self.attitude_y.component,
                ),
                (
                    &self.attitude_z.message,
                    &self.attitude_z.e2e,
                    &self.attitude_z.component,
                ),
            ],
        )?;
        let attitude_time = msg(
            "outputs.attitude_time",
            &self.attitude_time.message,
            &self.attitude_time.e2e,
            &[
                ("mode", &self.attitude_time.mode, PLAIN),
                (
                    "time_of_validity",
                    &self.attitude_time.time_of_validity,
                    TIME,
                ),
                ("health_flags", &self.attitude_time.health_flags, PLAIN),
            ],
        )?;
        let (rate_xy, rate_z) = rate_messages(
            &r,
            "outputs",
            (
                &self.rate_xy.message,
                &self.rate_xy.e2e,
                &self.rate_xy.rate_x,
                &self.rate_xy.rate_y,
            ),
            (&self.rate_z.message, &self.rate_z.e2e, &self.rate_z.rate_z),
        )?;
        Ok(ResolvedOutputMapping {
            attitude,
            attitude_time,
            rate_xy,
            rate_z,
            gyro_bias: msg(
                "outputs.gyro_bias",
                &self.gyro_bias.message,
                &self.gyro_bias.e2e,
                &[
                    ("bias_x", &self.gyro_bias.bias_x, RATE),
                    ("bias_y", &self.gyro_bias.bias_y, RATE),
                    ("bias_z", &self.gyro_bias.bias_z, RATE),
                ],
            )?,
            roll_yaw: msg(
                "outputs.roll_yaw",
                &self.roll_yaw.message,
                &self.roll_yaw.e2e,
                &[
                    ("roll", &self.roll_yaw.roll, ANGLE),
                    ("yaw", &self.roll_yaw.yaw, ANGLE),
                ],
            )?,
            pitch: msg(
                "outputs.pitch",
                &self.pitch.message,
                &self.pitch.e2e,
                &[("pitch", &self.pitch.pitch, ANGLE)],
            )?,
            attitude_sigma_xy: msg(
                "outputs.attitude_sigma_xy",
                &self.attitude_sigma_xy.message,
                &self.attitude_sigma_xy.e2e,
                &[
                    ("sigma_x", &self.attitude_sigma_xy.sigma_x, ANGLE),
                    ("sigma_y", &self.attitude_sigma_xy.sigma_y, ANGLE),
                ],
            )?,
            attitude_sigma_z: msg(
                "outputs.attitude_sigma_z",
                &self.attitude_sigma_z.message,
                &self.attitude_sigma_z.e2e,
                &[("sigma_z", &self.attitude_sigma_z.sigma_z, ANGLE)],
            )?,
            bias_sigma: msg(
                "outputs.bias_sigma",
                &self.bias_sigma.message,
                &self.bias_sigma.e2e,
                &[
                    ("sigma_x", &self.bias_sigma.sigma_x, RATE),
                    ("sigma_y", &self.bias_sigma.sigma_y, RATE),
                    ("sigma_z", &self.bias_sigma.sigma_z, RATE),
                ],
            )?,
            alignment: msg(
                "outputs.alignment",
                &self.alignment.message,
                &self.alignment.e2e,
                &[
                    ("valid", &self.alignment.valid, PLAIN),
                    ("align_x", &self.alignment.align_x, ANGLE),
                    ("align_y", &self.alignment.align_y, ANGLE),
                    ("align_z", &self.alignment.align_z, ANGLE),
                ],
            )?,
            scale: msg(
                "outputs.scale",
                &self.scale.message,
                &self.scale.e2e,
                &[
                    ("valid", &self.scale.valid, PLAIN),
                    ("scale_factor_error", &self.scale.scale_factor_error, PLAIN),
                    ("calibration_count", &self.scale.calibration_count, PLAIN),
                    ("calibration_time", &self.scale.calibration_time, TIME),
                ],
            )?,
            calibration_uncertainty: self.resolve_calibration_uncertainty(&r)?,
            head_mounting: [
                resolve_head_mounting(
                    &r,
                    ("outputs.head2_mounting", &self.head2_mounting.message),
                    &self.head2_mounting.e2e,
                    [
                        &self.head2_mounting.valid,
                        &self.head2_mounting.error_x,
                        &self.head2_mounting.error_y,
                        &self.head2_mounting.error_z,
                    ],
                    (
                        "outputs.head2_mounting_sigma",
                        &self.head2_mounting_sigma.message,
                    ),
                    &self.head2_mounting_sigma.e2e,
                    [
                        &self.head2_mounting_sigma.sigma_x,
                        &self.head2_mounting_sigma.sigma_y,
                        &self.head2_mounting_sigma.sigma_z,
                    ],
                )?,
                resolve_head_mounting(
                    &r,
                    ("outputs.head3_mounting", &self.head3_mounting.message),
                    &self.head3_mounting.e2e,
                    [
                        &self.head3_mounting.valid,
                        &self.head3_mounting.error_x,
                        &self.head3_mounting.error_y,
                        &self.head3_mounting.error_z,
                    ],
                    (
                        "outputs.head3_mounting_sigma",
                        &self.head3_mounting_sigma.message,
                    ),
                    &self.head3_mounting_sigma.e2e,
                    [
                        &self.head3_mounting_sigma.sigma_x,
                        &self.head3_mounting_sigma.sigma_y,
                        &self.head3_mounting_sigma.sigma_z,
                    ],
                )?,
            ],
            gyro_matrix: self.gyro_matrix.resolve(&r)?,
            status: msg(
                "outputs.status",
                &s.message,
                &s.e2e,
                &[
                    ("mode", &s.mode, PLAIN),
                    ("page", &s.page, PLAIN),
                    ("rejected_crc", &s.rejected_crc, PLAIN),
                    ("rejected_sequence", &s.rejected_sequence, PLAIN),
                    ("calibration_valid", &s.calibration_valid, PLAIN),
                    ("rejected_decode", &s.rejected_decode, PLAIN),
                    ("imu_gaps", &s.imu_gaps, PLAIN),
                    ("st_rejected", &s.st_rejected, PLAIN),
                    ("bus_error_frames", &s.bus_error_frames, PLAIN),
                    ("tx_retries", &s.tx_retries, PLAIN),
                    ("log_dropped", &s.log_dropped, PLAIN),
                    ("fault_flags", &s.fault_flags, PLAIN),
                    ("st_outlier_rate", &s.st_outlier_rate, PLAIN),
                    ("imu_restarts", &s.imu_restarts, PLAIN),
                    ("clock_steps", &s.clock_steps, PLAIN),
                    ("imu_implausible", &s.imu_implausible, PLAIN),
                    ("imu_status_bad", &s.imu_status_bad, PLAIN),
                    ("core_restarts", &s.core_restarts, PLAIN),
                    ("output_saturated", &s.output_saturated, PLAIN),
                ],
            )?,
            current_time: self.current_time.resolve(&r)?,
        })
    }
}

impl OutputMapping {
    /// None when the DBC lacks the sigma message; otherwise both messages
    /// must resolve.
    fn resolve_calibration_uncertainty(
        &self,
        r: &Resolver,
    ) -> Result<Option<CalibrationUncertaintyMessages>, MappingError> {
        let (sigma, observability) = (&self.calibration_sigma, &self.calibration_observability);
        if r.db.message_by_name(&sigma.message).is_none() {
            return Ok(None);
        }
        // A DBC from before the live flag keeps its observability frame
        // without it (the live progress is then not sent).
        let has_live_flag =
            r.db.message_by_name(&observability.message)
                .is_some_and(|m| m.signals.iter().any(|s| s.name == observability.live));
        Ok(Some(CalibrationUncertaintyMessages {
            sigma: output_message(
                r,
                "outputs.calibration_sigma",
                &sigma.message,
                &sigma.e2e,
                &[
                    ("valid", &sigma.valid, PLAIN),
                    ("sigma_x", &sigma.sigma_x, ANGLE),
                    ("sigma_y", &sigma.sigma_y, ANGLE),
                    ("sigma_z", &sigma.sigma_z, ANGLE),
                ],
            )?,
            observability: output_message(
                r,
                "outputs.calibration_observability",
                &observability.message,
                &observability.e2e,
                &[
                    ("observable", observability.observable.as_str(), PLAIN),
                    ("scale_sigma", observability.scale_sigma.as_str(), PLAIN),
                    // σ_worst is dimensionless like Δ in rad: an angle unit.
                    ("worst_sigma", observability.worst_sigma.as_str(), ANGLE),
                    ("live", observability.live.as_str(), PLAIN),
                ][..if has_live_flag { 4 } else { 3 }],
            )?,
        }))
    }
}

/// One head's mounting frames: None when the DBC lacks its error message;
/// otherwise both messages must resolve. `error`: valid, then ε per axis;
/// `sigma`: σ per axis (angles).
fn resolve_head_mounting(
    r: &Resolver,
    (error_key, error_message): (&str, &str),
    error_e2e: &super::E2eNames,
    [valid, error_x, error_y, error_z]: [&String; 4],
    (sigma_key, sigma_message): (&str, &str),
    sigma_e2e: &super::E2eNames,
    [sigma_x, sigma_y, sigma_z]: [&String; 3],
) -> Result<Option<HeadMountingMessages>, MappingError> {
    if r.db.message_by_name(error_message).is_none() {
        return Ok(None);
    }
    Ok(Some(HeadMountingMessages {
        error: output_message(
            r,
            error_key,
            error_message,
            error_e2e,
            &[
                ("valid", valid, PLAIN),
                ("error_x", error_x, ANGLE),
                ("error_y", error_y, ANGLE),
                ("error_z", error_z, ANGLE),
            ],
        )?,
        sigma: output_message(
            r,
            sigma_key,
            sigma_message,
            sigma_e2e,
            &[
                ("sigma_x", sigma_x, ANGLE),
                ("sigma_y", sigma_y, ANGLE),
                ("sigma_z", sigma_z, ANGLE),
            ],
        )?,
    }))
}

impl OutputMessage {
    pub fn signal(&self, i: usize) -> Option<&Signal> {
        self.signals.get(i).map(|s| &s.signal)
    }
}
