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
//! the score needs the last valid value of each, not their pairing.

use ads_gateway::can::dbc::{Database, Signal};
use ads_gateway::can::e2e;
use ads_gateway::can::frame::{CanFrame, CanId};

use crate::error::SimError;
use crate::frames::SealedMessage;

/// Members of an output group besides ADS_Attitude_Time, in sending order.
const MEMBERS: [&str; 12] = [
    "ADS_Attitude_W",
    "ADS_Attitude_X",
    "ADS_Attitude_Y",
    "ADS_Attitude_Z",
    "ADS_Rate_XY",
    "ADS_Rate_Z",
    "ADS_GyroBias",
    "ADS_OrbitAngles_RollYaw",
    "ADS_OrbitAngles_Pitch",
    "ADS_AttitudeSigma_XY",
    "ADS_AttitudeSigma_Z",
    "ADS_BiasSigma",
];
/// The signals each member carries (physical values), same order as MEMBERS.
const MEMBER_SIGNALS: [&[&str]; 12] = [
    &["ADS_QuatW"],
    &["ADS_QuatX"],
    &["ADS_QuatY"],
    &["ADS_QuatZ"],
    &["ADS_RateX", "ADS_RateY"],
    &["ADS_RateZ"],
    &["ADS_BiasX", "ADS_BiasY", "ADS_BiasZ"],
    &["ADS_Roll", "ADS_Yaw"],
    &["ADS_Pitch"],
    &["ADS_AttSigmaX", "ADS_AttSigmaY"],
    &["ADS_AttSigmaZ"],
    &["ADS_BiasSigmaX", "ADS_BiasSigmaY", "ADS_BiasSigmaZ"],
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

/// What one frame completed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OutputEvent {
    Output(OutputRecord),
    Alignment(AlignmentRecord),
    Scale(ScaleRecord),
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

#[derive(Debug, Clone, Copy, Default)]
struct Partial {
    members: [Option<[f64; 3]>; 12],
}

/// Assembles output groups from frames in log order.
#[derive(Debug, Clone)]
pub struct OutputAssembler {
    member_messages: Vec<(CanId, Signal, Vec<Signal>)>,
    time: (CanId, Signal, Signal, [Signal; 3]),
    alignment: (CanId, Signal, Signal, [Signal; 3]),
    scale: (CanId, Signal, [Signal; 4]),
    partial: [Partial; 16],
    pub stats: AssemblyStats,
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

impl OutputAssembler {
    pub fn new(db: &Database) -> Result<Self, SimError> {
        let mut member_messages = Vec::with_capacity(MEMBERS.len());
        for (name, signals) in MEMBERS.iter().zip(MEMBER_SIGNALS) {
            let values = signals
                .iter()
                .map(|s| signal(db, name, s))
                .collect::<Result<Vec<_>, _>>()?;
            member_messages.push((message_id(db, name)?, crc_of(db, name)?, values));
        }
        let t = "ADS_Attitude_Time";
        let a = "ADS_Calibration_Alignment";
        let s = "ADS_Calibration_Scale";
        Ok(Self {
            member_messages,
            time: (
                message_id(db, t)?,
                crc_of(db, t)?,
                signal(db, t, crate::frames::COUNTER_SIGNAL)?,
                [
                    signal(db, t, "ADS_Mode")?,
                    signal(db, t, "ADS_TimeOfValidity")?,
                    signal(db, t, "ADS_HealthFlags")?,
                ],
            ),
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
            partial: [Partial::default(); 16],
            stats: AssemblyStats::default(),
        })
    }

    /// Feed one frame; returns what it completed, if anything.
    pub fn push(&mut self, frame: &CanFrame) -> Option<OutputEvent> {
        let id = frame.id();
        let data = frame.data();
        if let Some(index) = self
            .member_messages
            .iter()
            .position(|(mid, _, _)| *mid == id)
        {
            if !crc_ok(&mut self.stats, frame, &self.member_messages[index].1) {
                return None;
            }
            return self.push_member(index, data);
        }
        if id == self.time.0 {
            if !crc_ok(&mut self.stats, frame, &self.time.1) {
                return None;
            }
            return self.complete_group(data);
        }
        if id == self.alignment.0 {
            if !crc_ok(&mut self.stats, frame, &self.alignment.1) {
                return None;
            }
            let (_, _, valid, align) = &self.alignment;
            let decoded = (|| -> Result<AlignmentRecord, ads_gateway::can::dbc::DecodeError> {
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
            let decoded = (|| -> Result<ScaleRecord, ads_gateway::can::dbc::DecodeError> {
                Ok(ScaleRecord {
                    valid: s[0].decode_raw(data)? == 1,
                    scale_error: s[1].decode(data)?,
                    count: s[2].decode_raw(data)? as u8,
                    time_s: s[3].decode(data)?,
                })
            })();
            return self.decoded(decoded.map(OutputEvent::Scale));
        }
        self.stats.other_frames += 1;
        None
    }

    fn decoded(
        &mut self,
        result: Result<OutputEvent, ads_gateway::can::dbc::DecodeError>,
    ) -> Option<OutputEvent> {
        match result {
            Ok(event) => Some(event),
            Err(_) => {
                self.stats.decode_errors += 1;
                None
            }
        }
    }

    fn counter_of(&mut self, data: &[u8]) -> Option<usize> {
        match self.time.2.decode_raw(data) {
            Ok(c) => Some((c & 0x0F) as usize),
            Err(_) => {
                self.stats.decode_errors += 1;
                None
            }
        }
    }

    fn push_member(&mut self, index: usize, data: &[u8]) -> Option<OutputEvent> {
        let counter = self.counter_of(data)?;
        let mut values = [0.0; 3];
        for (slot, s) in self.member_messages[index].2.iter().enumerate() {
            match s.decode(data) {
                Ok(v) => values[slot] = v,
                Err(_) => {
                    self.stats.decode_errors += 1;
                    return None;
                }
            }
        }
        let member = &mut self.partial[counter].members[index];
        if member.is_some() {
            self.stats.stale_members += 1;
        }
        *member = Some(values);
        None
    }

    fn complete_group(&mut self, data: &[u8]) -> Option<OutputEvent> {
        let counter = self.counter_of(data)?;
        let [mode, tov, health] = &self.time.3;
        let header = (|| -> Result<(i64, i64, i64), ads_gateway::can::dbc::DecodeError> {
            Ok((
                mode.decode_raw(data)?,
                tov.decode_raw(data)?,
                health.decode_raw(data)?,
            ))
        })();
        let Ok((mode, tov, health)) = header else {
            self.stats.decode_errors += 1;
            return None;
        };
        let m = std::mem::take(&mut self.partial[counter]).members;
        let q = match (m[0], m[1], m[2], m[3]) {
            (Some(w), Some(x), Some(y), Some(z)) => Some([w[0], x[0], y[0], z[0]]),
            _ => None,
        };
        if q.is_none() {
            self.stats.incomplete_groups += 1;
        }
        let rate = match (m[4], m[5]) {
            (Some(xy), Some(z)) => Some([xy[0], xy[1], z[0]]),
            _ => None,
        };
        let angles = match (m[7], m[8]) {
            (Some(ry), Some(p)) => Some([ry[0], ry[1], p[0]]),
            _ => None,
        };
        let attitude_sigma = match (m[9], m[10]) {
            (Some(xy), Some(z)) => Some([xy[0], xy[1], z[0]]),
            _ => None,
        };
        Some(OutputEvent::Output(OutputRecord {
            counter: counter as u8,
            mode: mode as u8,
            health: health as u16,
            tov_us: tov as u32,
            q_wxyz: q,
            rate_arcsec_s: rate,
            bias_arcsec_s: m[6],
            roll_yaw_pitch_deg: angles,
            attitude_sigma_arcsec: attitude_sigma,
            bias_sigma_arcsec_s: m[11],
        }))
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
        for (name, signals) in MEMBERS.iter().zip(MEMBER_SIGNALS) {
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
