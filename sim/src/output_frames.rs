//! The gateway's output frames (ADS_*), decoded through the DBC for `score`,
//! and encoded (for tests and `ads-sim truth-as-output`).
//!
//! An output group is ADS_Attitude_W/X/Y/Z, ADS_Rate_XY, ADS_Rate_Z,
//! ADS_GyroBias, ADS_OrbitAngles_RollYaw, ADS_OrbitAngles_Pitch,
//! ADS_AttitudeSigma_XY, ADS_AttitudeSigma_Z, ADS_BiasSigma, all with one
//! E2E_Counter value, completed by ADS_Attitude_Time (mode, time of validity,
//! health) sent last. The assembler keeps one partial group per counter
//! value; a member that arrives for a counter whose partial group already
//! holds that member means the earlier group never completed (counted as
//! stale). Frames failing the E2E CRC are counted and dropped.
//! ADS_Calibration_Alignment and ADS_Calibration_Scale (one calibration
//! group with a counter of its own, Scale last) are reported frame by frame:
//! the score needs the last valid value of each, not their pairing. So are
//! the full gyro model's frames of that group (ADS_Calibration_AxisScale,
//! _NonOrthogonality, _AxisScaleSigma, _NonOrthSigma, sent before Scale
//! with `calibration.gyro_model = "full"`), when the DBC defines them.

use ads_gateway::can::dbc::{Database, DecodeError, Signal};
use ads_gateway::can::e2e;
use ads_gateway::can::frame::{CanFrame, CanId};

use crate::error::SimError;
use crate::frames::SealedMessage;

/// Members of an output group besides ADS_Attitude_Time, in sending order.
const MEMBERS: [(&str, &[&str]); 12] = [
    ("ADS_Attitude_W", &["ADS_QuatW"]),
    ("ADS_Attitude_X", &["ADS_QuatX"]),
    ("ADS_Attitude_Y", &["ADS_QuatY"]),
    ("ADS_Attitude_Z", &["ADS_QuatZ"]),
    ("ADS_Rate_XY", &["ADS_RateX", "ADS_RateY"]),
    ("ADS_Rate_Z", &["ADS_RateZ"]),
    ("ADS_GyroBias", &["ADS_BiasX", "ADS_BiasY", "ADS_BiasZ"]),
    ("ADS_OrbitAngles_RollYaw", &["ADS_Roll", "ADS_Yaw"]),
    ("ADS_OrbitAngles_Pitch", &["ADS_Pitch"]),
    ("ADS_AttitudeSigma_XY", &["ADS_AttSigmaX", "ADS_AttSigmaY"]),
    ("ADS_AttitudeSigma_Z", &["ADS_AttSigmaZ"]),
    (
        "ADS_BiasSigma",
        &["ADS_BiasSigmaX", "ADS_BiasSigmaY", "ADS_BiasSigmaZ"],
    ),
];

/// One complete output group, physical values as on the bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputRecord {
    pub counter: u8,
    pub mode: u8,
    pub health: u16,
    /// ADS_TimeOfValidity, vehicle µs modulo 2³².
    pub tov_us: u32,
    /// Scalar first, inertial → body; None if a component frame was missing.
    pub q_wxyz: Option<[f64; 4]>,
    pub rate_arcsec_s: Option<[f64; 3]>,
    pub bias_arcsec_s: Option<[f64; 3]>,
    pub roll_yaw_pitch_deg: Option<[f64; 3]>,
    /// 1σ of the attitude error per body axis (arcsec).
    pub attitude_sigma_arcsec: Option<[f64; 3]>,
    /// 1σ of the bias error per axis (arcsec/s).
    pub bias_sigma_arcsec_s: Option<[f64; 3]>,
}

/// ADS_Calibration_Alignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignmentRecord {
    pub valid: bool,
    pub align_arcsec: [f64; 3],
}

/// ADS_Calibration_Scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleRecord {
    pub valid: bool,
    pub scale_error: f64,
    pub count: u8,
    pub time_s: f64,
}

/// Which of the full gyro model's frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GyroMatrixPart {
    /// s_i − m̂ per axis (dimensionless).
    AxisScale = 0,
    /// [a, b, c] (arcsec).
    NonOrthogonality = 1,
    /// σ of s_i (dimensionless).
    AxisScaleSigma = 2,
    /// σ of [a, b, c] (arcsec).
    NonOrthogonalitySigma = 3,
}

/// One of the full gyro model's frames: its valid bit and three values, in
/// DBC units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroMatrixRecord {
    pub part: GyroMatrixPart,
    pub valid: bool,
    pub values: [f64; 3],
}

/// The full gyro model's messages, in [`GyroMatrixPart`] order, and the
/// signal names of each (valid, then three values).
const GYRO_MATRIX_MESSAGES: [(GyroMatrixPart, &str, [&str; 4]); 4] = [
    (
        GyroMatrixPart::AxisScale,
        "ADS_Calibration_AxisScale",
        [
            "ADS_AxisScaleValid",
            "ADS_AxisScaleX",
            "ADS_AxisScaleY",
            "ADS_AxisScaleZ",
        ],
    ),
    (
        GyroMatrixPart::NonOrthogonality,
        "ADS_Calibration_NonOrthogonality",
        [
            "ADS_NonOrthValid",
            "ADS_NonOrthA",
            "ADS_NonOrthB",
            "ADS_NonOrthC",
        ],
    ),
    (
        GyroMatrixPart::AxisScaleSigma,
        "ADS_Calibration_AxisScaleSigma",
        [
            "ADS_AxisScaleSigmaValid",
            "ADS_AxisScaleSigmaX",
            "ADS_AxisScaleSigmaY",
            "ADS_AxisScaleSigmaZ",
        ],
    ),
    (
        GyroMatrixPart::NonOrthogonalitySigma,
        "ADS_Calibration_NonOrthSigma",
        [
            "ADS_NonOrthSigmaValid",
            "ADS_NonOrthSigmaA",
            "ADS_NonOrthSigmaB",
            "ADS_NonOrthSigmaC",
        ],
    ),
];

/// One full-model message resolved: id, CRC, then valid and three values.
type GyroMatrixMessage = (GyroMatrixPart, CanId, Signal, [Signal; 4]);

/// What one frame completed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OutputEvent {
    Output(OutputRecord),
    Alignment(AlignmentRecord),
    Scale(ScaleRecord),
    GyroMatrix(GyroMatrixRecord),
}

/// Frames that did not make it into a record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AssemblyStats {
    pub crc_errors: u64,
    pub decode_errors: u64,
    /// Members overwritten before their group completed.
    pub stale_members: u64,
    /// ADS_Attitude_Time frames whose group lacked a quaternion component.
    pub incomplete_groups: u64,
    /// Frames of messages that are not outputs (sensor frames, status).
    pub other_frames: u64,
}

/// Most members a group has (the delayed one).
const MAX_MEMBERS: usize = MEMBERS.len();

/// Values of one member frame (up to three signals).
type MemberValues = [f64; 3];

/// A completed group: its counter, the three header values of its
/// completing frame (raw) and each member's values (None: missing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Group {
    pub counter: usize,
    pub header: [i64; 3],
    pub members: [Option<MemberValues>; MAX_MEMBERS],
}

/// What a frame did to a [`GroupAssembler`]. Returned by value and consumed
/// at once, so the large variant costs a copy, not a heap allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub(crate) enum GroupFrame {
    /// Not a frame of the group.
    Other,
    /// A member stored, or a frame dropped (counted).
    Taken,
    Completed(Group),
}

/// The pairing of an output group's member frames by their E2E counter
/// until the completing frame comes (see the module docs): the delayed
/// group here, the current-time group in [`crate::score_current`].
#[derive(Debug, Clone)]
pub(crate) struct GroupAssembler {
    members: Vec<(CanId, Signal, Vec<Signal>)>,
    /// Completing message: id, CRC, counter, the three header signals.
    time: (CanId, Signal, Signal, [Signal; 3]),
    partial: [[Option<MemberValues>; MAX_MEMBERS]; 16],
}

impl GroupAssembler {
    /// `members` (message, its value signals), completed by `time` with
    /// the three `header` signals.
    pub(crate) fn new(
        db: &Database,
        members: &[(&str, &[&str])],
        time: &str,
        header: [&str; 3],
    ) -> Result<Self, SimError> {
        let mut member_messages = Vec::with_capacity(members.len().min(MAX_MEMBERS));
        for (name, signals) in members.iter().take(MAX_MEMBERS) {
            let values = signals
                .iter()
                .take(3)
                .map(|s| signal(db, name, s))
                .collect::<Result<Vec<_>, _>>()?;
            member_messages.push((message_id(db, name)?, crc_of(db, name)?, values));
        }
        Ok(Self {
            members: member_messages,
            time: (
                message_id(db, time)?,
                crc_of(db, time)?,
                signal(db, time, crate::frames::COUNTER_SIGNAL)?,
                [
                    signal(db, time, header[0])?,
                    signal(db, time, header[1])?,
                    signal(db, time, header[2])?,
                ],
            ),
            partial: [[None; MAX_MEMBERS]; 16],
        })
    }

    /// Feeds one frame; CRC, decode and stale-member counts go to `stats`.
    pub(crate) fn push(&mut self, frame: &CanFrame, stats: &mut AssemblyStats) -> GroupFrame {
        let id = frame.id();
        let data = frame.data();
        if let Some(index) = self.members.iter().position(|(mid, _, _)| *mid == id) {
            if crc_ok(stats, frame, &self.members[index].1) {
                self.push_member(index, data, stats);
            }
            return GroupFrame::Taken;
        }
        if id != self.time.0 {
            return GroupFrame::Other;
        }
        if !crc_ok(stats, frame, &self.time.1) {
            return GroupFrame::Taken;
        }
        match self.complete(data) {
            Ok(group) => GroupFrame::Completed(group),
            Err(_) => {
                stats.decode_errors += 1;
                GroupFrame::Taken
            }
        }
    }

    fn counter_of(&self, data: &[u8]) -> Result<usize, DecodeError> {
        Ok((self.time.2.decode_raw(data)? & 0x0F) as usize)
    }

    fn push_member(&mut self, index: usize, data: &[u8], stats: &mut AssemblyStats) {
        let decoded = (|| -> Result<(usize, MemberValues), DecodeError> {
            let counter = self.counter_of(data)?;
            let mut values = [0.0; 3];
            for (slot, s) in self.members[index].2.iter().enumerate() {
                values[slot] = s.decode(data)?;
            }
            Ok((counter, values))
        })();
        let Ok((counter, values)) = decoded else {
            stats.decode_errors += 1;
            return;
        };
        let member = &mut self.partial[counter][index];
        if member.is_some() {
            stats.stale_members += 1;
        }
        *member = Some(values);
    }

    fn complete(&mut self, data: &[u8]) -> Result<Group, DecodeError> {
        let counter = self.counter_of(data)?;
        let [a, b, c] = &self.time.3;
        let header = [
            a.decode_raw(data)?,
            b.decode_raw(data)?,
            c.decode_raw(data)?,
        ];
        Ok(Group {
            counter,
            header,
            members: std::mem::take(&mut self.partial[counter]),
        })
    }
}

/// Reads output frames from a log and reassembles groups.
#[derive(Debug, Clone)]
pub struct OutputAssembler {
    group: GroupAssembler,
    alignment: (CanId, Signal, Signal, [Signal; 3]),
    scale: (CanId, Signal, [Signal; 4]),
    /// Empty when the DBC lacks the full gyro model's frames.
    gyro_matrix: Vec<GyroMatrixMessage>,
    pub stats: AssemblyStats,
}

/// The full gyro model's messages of `db`; none without
/// ADS_Calibration_AxisScale, all four otherwise.
fn gyro_matrix_messages(db: &Database) -> Result<Vec<GyroMatrixMessage>, SimError> {
    if db.message_by_name(GYRO_MATRIX_MESSAGES[0].1).is_none() {
        return Ok(Vec::new());
    }
    GYRO_MATRIX_MESSAGES
        .iter()
        .map(|(part, name, [v, x, y, z])| {
            Ok((
                *part,
                message_id(db, name)?,
                crc_of(db, name)?,
                [
                    signal(db, name, v)?,
                    signal(db, name, x)?,
                    signal(db, name, y)?,
                    signal(db, name, z)?,
                ],
            ))
        })
        .collect()
}

fn signal(db: &Database, message: &str, name: &str) -> Result<Signal, SimError> {
    db.message_by_name(message)
        .and_then(|m| m.signal(name))
        .cloned()
        .ok_or_else(|| SimError::Dbc(format!("message {message} has no signal {name}")))
}

fn message_id(db: &Database, message: &str) -> Result<CanId, SimError> {
    db.message_by_name(message)
        .map(|m| m.id)
        .ok_or_else(|| SimError::Dbc(format!("message {message} is missing")))
}

fn crc_of(db: &Database, message: &str) -> Result<Signal, SimError> {
    signal(db, message, crate::frames::CRC_SIGNAL)
}

/// Both of a pair of members, concatenated: [a₀, a₁, b₀] (an xy + z pair).
fn pair(a: Option<MemberValues>, b: Option<MemberValues>) -> Option<[f64; 3]> {
    Some([a?[0], a?[1], b?[0]])
}

/// The four quaternion components (members 0–3, W first), if all came.
pub(crate) fn quaternion(m: &[Option<MemberValues>; MAX_MEMBERS]) -> Option<[f64; 4]> {
    Some([m[0]?[0], m[1]?[0], m[2]?[0], m[3]?[0]])
}

/// The rate (members 4 and 5, xy and z), if both came.
pub(crate) fn rate(m: &[Option<MemberValues>; MAX_MEMBERS]) -> Option<[f64; 3]> {
    pair(m[4], m[5])
}

impl OutputAssembler {
    pub fn new(db: &Database) -> Result<Self, SimError> {
        let a = "ADS_Calibration_Alignment";
        let s = "ADS_Calibration_Scale";
        Ok(Self {
            group: GroupAssembler::new(
                db,
                &MEMBERS,
                "ADS_Attitude_Time",
                ["ADS_Mode", "ADS_TimeOfValidity", "ADS_HealthFlags"],
            )?,
            alignment: (
                message_id(db, a)?,
                crc_of(db, a)?,
                signal(db, a, "ADS_CalibValid")?,
                [
                    signal(db, a, "ADS_AlignX")?,
                    signal(db, a, "ADS_AlignY")?,
                    signal(db, a, "ADS_AlignZ")?,
                ],
            ),
            scale: (
                message_id(db, s)?,
                crc_of(db, s)?,
                [
                    signal(db, s, "ADS_ScaleValid")?,
                    signal(db, s, "ADS_ScaleFactorError")?,
                    signal(db, s, "ADS_CalibrationCount")?,
                    signal(db, s, "ADS_CalibrationTime")?,
                ],
            ),
            gyro_matrix: gyro_matrix_messages(db)?,
            stats: AssemblyStats::default(),
        })
    }

    /// Feed one frame; returns a completed output group or calibration record.
    pub fn push(&mut self, frame: &CanFrame) -> Option<OutputEvent> {
        match self.group.push(frame, &mut self.stats) {
            GroupFrame::Taken => return None,
            GroupFrame::Completed(group) => return Some(self.output(&group)),
            GroupFrame::Other => {}
        }
        let id = frame.id();
        let data = frame.data();
        if id == self.alignment.0 {
            if !crc_ok(&mut self.stats, frame, &self.alignment.1) {
                return None;
            }
            let (_, _, valid, align) = &self.alignment;
            let decoded = (|| -> Result<AlignmentRecord, DecodeError> {
                Ok(AlignmentRecord {
                    valid: valid.decode_raw(data)? == 1,
                    align_arcsec: [
                        align[0].decode(data)?,
                        align[1].decode(data)?,
                        align[2].decode(data)?,
                    ],
                })
            })();
            return self.decoded(decoded.map(OutputEvent::Alignment));
        }
        if id == self.scale.0 {
            if !crc_ok(&mut self.stats, frame, &self.scale.1) {
                return None;
            }
            let s = &self.scale.2;
            let decoded = (|| -> Result<ScaleRecord, DecodeError> {
                Ok(ScaleRecord {
                    valid: s[0].decode_raw(data)? == 1,
                    scale_error: s[1].decode(data)?,
                    count: s[2].decode_raw(data)? as u8,
                    time_s: s[3].decode(data)?,
                })
            })();
            return self.decoded(decoded.map(OutputEvent::Scale));
        }
        if let Some(index) = self.gyro_matrix.iter().position(|g| g.1 == id) {
            let (part, _, crc, [valid, x, y, z]) = &self.gyro_matrix[index];
            if !crc_ok(&mut self.stats, frame, crc) {
                return None;
            }
            let part = *part;
            let decoded = (|| -> Result<GyroMatrixRecord, DecodeError> {
                Ok(GyroMatrixRecord {
                    part,
                    valid: valid.decode_raw(data)? == 1,
                    values: [x.decode(data)?, y.decode(data)?, z.decode(data)?],
                })
            })();
            return self.decoded(decoded.map(OutputEvent::GyroMatrix));
        }
        self.stats.other_frames += 1;
        None
    }

    fn decoded(&mut self, result: Result<OutputEvent, DecodeError>) -> Option<OutputEvent> {
        match result {
            Ok(event) => Some(event),
            Err(_) => {
                self.stats.decode_errors += 1;
                None
            }
        }
    }

    /// The output record of a completed group; a group without its four
    /// quaternion frames is counted as incomplete (and has no attitude).
    fn output(&mut self, group: &Group) -> OutputEvent {
        let m = &group.members;
        let q = quaternion(m);
        if q.is_none() {
            self.stats.incomplete_groups += 1;
        }
        let [mode, tov, health] = group.header;
        OutputEvent::Output(OutputRecord {
            counter: group.counter as u8,
            mode: mode as u8,
            health: health as u16,
            tov_us: tov as u32,
            q_wxyz: q,
            rate_arcsec_s: rate(m),
            bias_arcsec_s: m[6],
            roll_yaw_pitch_deg: pair(m[7], m[8]),
            attitude_sigma_arcsec: pair(m[9], m[10]),
            bias_sigma_arcsec_s: m[11],
        })
    }
}

/// Encodes output groups exactly as a gateway would (for tests and
/// `truth-as-output`).
#[derive(Debug, Clone)]
pub struct OutputEncoder {
    members: Vec<(SealedMessage, Vec<Signal>)>,
    time: (SealedMessage, [Signal; 3]),
    alignment: (SealedMessage, Signal, [Signal; 3]),
    scale: (SealedMessage, [Signal; 4]),
}

impl OutputEncoder {
    pub fn new(db: &Database) -> Result<Self, SimError> {
        let mut members = Vec::with_capacity(MEMBERS.len());
        for (name, signals) in MEMBERS {
            let sealed = SealedMessage::new(db, name)?;
            let values = signals
                .iter()
                .map(|s| sealed.signal(s))
                .collect::<Result<Vec<_>, _>>()?;
            members.push((sealed, values));
        }
        let time = SealedMessage::new(db, "ADS_Attitude_Time")?;
        let time_signals = [
            time.signal("ADS_Mode")?,
            time.signal("ADS_TimeOfValidity")?,
            time.signal("ADS_HealthFlags")?,
        ];
        let alignment = SealedMessage::new(db, "ADS_Calibration_Alignment")?;
        let align_valid = alignment.signal("ADS_CalibValid")?;
        let align = [
            alignment.signal("ADS_AlignX")?,
            alignment.signal("ADS_AlignY")?,
            alignment.signal("ADS_AlignZ")?,
        ];
        let scale = SealedMessage::new(db, "ADS_Calibration_Scale")?;
        let scale_signals = [
            scale.signal("ADS_ScaleValid")?,
            scale.signal("ADS_ScaleFactorError")?,
            scale.signal("ADS_CalibrationCount")?,
            scale.signal("ADS_CalibrationTime")?,
        ];
        Ok(Self {
            members,
            time: (time, time_signals),
            alignment: (alignment, align_valid, align),
            scale: (scale, scale_signals),
        })
    }

    /// The thirteen frames of one output group, ADS_Attitude_Time last. Missing
    /// optional parts are sent as zeros.
    pub fn group(&self, record: &OutputRecord) -> Result<Vec<CanFrame>, SimError> {
        let q = record.q_wxyz.unwrap_or([1.0, 0.0, 0.0, 0.0]);
        let r = record.rate_arcsec_s.unwrap_or([0.0; 3]);
        let b = record.bias_arcsec_s.unwrap_or([0.0; 3]);
        let a = record.roll_yaw_pitch_deg.unwrap_or([0.0; 3]);
        let sa = record.attitude_sigma_arcsec.unwrap_or([0.0; 3]);
        let sb = record.bias_sigma_arcsec_s.unwrap_or([0.0; 3]);
        let values: [&[f64]; 12] = [
            &q[0..1],
            &q[1..2],
            &q[2..3],
            &q[3..4],
            &r[0..2],
            &r[2..3],
            &b,
            &a[0..2],
            &a[2..3],
            &sa[0..2],
            &sa[2..3],
            &sb,
        ];
        let mut frames = Vec::with_capacity(MEMBERS.len() + 1);
        for ((sealed, signals), v) in self.members.iter().zip(values) {
            frames.push(sealed.frame(record.counter, |p| {
                signals
                    .iter()
                    .zip(v)
                    .try_for_each(|(s, value)| s.encode(*value, p))
            })?);
        }
        let (sealed, [mode, tov, health]) = &self.time;
        frames.push(sealed.frame(record.counter, |p| {
            mode.encode_raw(i64::from(record.mode), p)?;
            tov.encode_raw(i64::from(record.tov_us), p)?;
            health.encode_raw(i64::from(record.health), p)
        })?);
        Ok(frames)
    }

    pub fn alignment(&self, record: &AlignmentRecord, counter: u8) -> Result<CanFrame, SimError> {
        let (sealed, valid, align) = &self.alignment;
        sealed.frame(counter, |p| {
            valid.encode_raw(i64::from(record.valid), p)?;
            align
                .iter()
                .zip(record.align_arcsec)
                .try_for_each(|(s, v)| s.encode(v, p))
        })
    }

    pub fn scale(&self, record: &ScaleRecord, counter: u8) -> Result<CanFrame, SimError> {
        let (sealed, [valid, m, count, time]) = &self.scale;
        sealed.frame(counter, |p| {
            valid.encode_raw(i64::from(record.valid), p)?;
            m.encode(record.scale_error, p)?;
            count.encode_raw(i64::from(record.count), p)?;
            time.encode(record.time_s, p)
        })
    }
}

/// The frame's E2E check against its CRC signal; a failure is counted.
fn crc_ok(stats: &mut AssemblyStats, frame: &CanFrame, crc: &Signal) -> bool {
    let ok = e2e::check(frame, crc).is_ok();
    if !ok {
        stats.crc_errors += 1;
    }
    ok
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn record(counter: u8) -> OutputRecord {
        OutputRecord {
            counter,
            mode: 1,
            health: 0x11,
            tov_us: 4_294_000_000,
            q_wxyz: Some([0.5, -0.5, 0.5, 0.5]),
            rate_arcsec_s: Some([10.5, -3.25, 1800.0]),
            // Multiples of the 0.01″/s LSB, so the round trip is exact.
            bias_arcsec_s: Some([0.5, -0.248, 1.0]),
            roll_yaw_pitch_deg: Some([2.0, -2.0, 170.0]),
            attitude_sigma_arcsec: Some([0.0625, 0.125, 5.5]),
            bias_sigma_arcsec_s: Some([0.25, 0.5, 20.0]),
        }
    }

    #[test]
    fn encoded_group_reassembles_into_the_same_record() {
        let db = Database::builtin_ads();
        let enc = OutputEncoder::new(&db).unwrap();
        let mut asm = OutputAssembler::new(&db).unwrap();
        let frames = enc.group(&record(7)).unwrap();
        assert_eq!(frames.len(), 13);
        let events: Vec<OutputEvent> = frames.iter().filter_map(|f| asm.push(f)).collect();
        assert_eq!(events, vec![OutputEvent::Output(record(7))]);
        assert_eq!(asm.stats, AssemblyStats::default());
    }

    #[test]
    fn interleaved_groups_pair_by_counter() {
        let db = Database::builtin_ads();
        let enc = OutputEncoder::new(&db).unwrap();
        let mut asm = OutputAssembler::new(&db).unwrap();
        let a = enc.group(&record(1)).unwrap();
        let mut b_record = record(2);
        b_record.mode = 2;
        let b = enc.group(&b_record).unwrap();
        let mut events = Vec::new();
        for (fa, fb) in a.iter().zip(&b) {
            events.extend(asm.push(fb));
            events.extend(asm.push(fa));
        }
        assert_eq!(
            events,
            vec![
                OutputEvent::Output(b_record),
                OutputEvent::Output(record(1))
            ]
        );
    }

    #[test]
    fn corrupted_and_missing_frames_are_counted() {
        let db = Database::builtin_ads();
        let enc = OutputEncoder::new(&db).unwrap();
        let mut asm = OutputAssembler::new(&db).unwrap();
        let frames = enc.group(&record(3)).unwrap();
        let mut bad = frames[1].data().to_vec();
        bad[5] ^= 0x40;
        let bad = CanFrame::classic(frames[1].id(), &bad).unwrap();
        assert_eq!(asm.push(&bad), None);
        let event = frames[2..].iter().filter_map(|f| asm.push(f)).next_back();
        assert!(matches!(
            event,
            Some(OutputEvent::Output(OutputRecord { q_wxyz: None, .. }))
        ));
        assert_eq!(asm.stats.crc_errors, 1);
        assert_eq!(asm.stats.incomplete_groups, 1);
    }

    #[test]
    fn calibration_frames_decode() {
        let db = Database::builtin_ads();
        let enc = OutputEncoder::new(&db).unwrap();
        let mut asm = OutputAssembler::new(&db).unwrap();
        let a = AlignmentRecord {
            valid: true,
            align_arcsec: [20.01, -15.5, 30.0],
        };
        let s = ScaleRecord {
            valid: true,
            scale_error: 0.00501234,
            count: 2,
            time_s: 1612.0,
        };
        let fa = enc.alignment(&a, 0).unwrap();
        let fs = enc.scale(&s, 0).unwrap();
        match asm.push(&fa) {
            Some(OutputEvent::Alignment(got)) => {
                assert!(got.valid);
                for k in 0..3 {
                    assert!((got.align_arcsec[k] - a.align_arcsec[k]).abs() < 0.005 + 1e-9);
                }
            }
            other => panic!("{other:?}"),
        }
        match asm.push(&fs) {
            Some(OutputEvent::Scale(got)) => {
                assert!((got.scale_error - s.scale_error).abs() < 5e-9 + 1e-15);
                assert_eq!((got.count, got.time_s), (2, 1612.0));
            }
            other => panic!("{other:?}"),
        }
    }
}
