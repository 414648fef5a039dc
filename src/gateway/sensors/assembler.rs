//! Sensor assembly: CAN frames in, [`ImuSample`]s and [`StarMeasurement`]s out.
//!
//! Sans-IO like the estimator: frames are fed one at a time in bus order and
//! the assembler answers with at most one completed sample. It
//! - checks each sensor frame's E2E protection (CRC-8 and rolling counter),
//! - pairs the frames of one IMU sample (XY then Z) and of one star-tracker
//!   measurement (W, X, Y, Z then Time) by their shared counter,
//! - unwraps the 16-bit IMU sample index into a sequence number and counts
//!   the samples missing from it (gaps are reported, never hidden),
//! - gives every IMU sample its time of validity from the latest `IMU_Time`
//!   reference: `tov = tov_ref + (seq − seq_ref)·T_q`.
//!
//! Every rejected frame is a [`SensorError`] value with a [`RejectReason`],
//! counted in [`AssemblyCounters`]; nothing else is lost.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::can::e2e;
use crate::can::frame::CanFrame;
use crate::estimator::types::{ImuSample, ImuStatus, StarMeasurement};

use super::reject::{RejectDetail, RejectReason, SensorError, SensorInput};
use super::sequence_tracker::{SequenceTracker, SequenceVerdict};
use super::vehicle_clock::VehicleClock;
use crate::gateway::counts::Counts;
use crate::gateway::mapping::{ResolvedMessage, ResolvedSensorMapping};

/// What the assembler has counted so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AssemblyCounters {
    pub frames_seen: u64,
    /// Frames whose id is not a sensor message (other traffic, our outputs).
    pub frames_ignored: u64,
    pub rejected: Counts<RejectReason>,
    /// IMU samples missing from the sample index sequence.
    pub imu_samples_missing: u64,
    /// Star-tracker measurements missing from the counter sequence.
    pub star_measurements_missing: u64,
    pub imu_samples: u64,
    pub star_measurements: u64,
}

impl AssemblyCounters {
    pub fn rejected(&self, reason: RejectReason) -> u64 {
        self.rejected.get(reason)
    }

    pub fn rejected_total(&self) -> u64 {
        self.rejected.total()
    }
}

/// A completed sensor sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorEvent {
    Imu(ImuSample),
    Star(StarMeasurement),
}

/// Allowed deviation of a star-tracker quaternion's norm from 1 (the DBC
/// resolution is 2^-30, so honest quaternions are far closer than this).
const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

#[derive(Debug, Clone, Copy)]
struct PendingXy {
    counter: u8,
    dtheta_xy: [f64; 2],
}

#[derive(Debug, Clone, Copy)]
struct TimeReference {
    seq: u64,
    tov: f64,
}

/// Turns sensor frames into samples; see the module docs.
#[derive(Debug, Clone)]
pub struct SensorAssembler {
    map: ResolvedSensorMapping,
    imu_period: f64,
    clock: VehicleClock,
    pending_xy: Option<PendingXy>,
    xy_sequence: SequenceTracker,
    star_sequence: SequenceTracker,
    imu_time_sequence: SequenceTracker,
    /// Last sample: (unwrapped sequence number, raw 16-bit index).
    last_sample: Option<(u64, u16)>,
    time_reference: Option<TimeReference>,
    pending_star: [Option<(u8, f64)>; 4],
    counters: AssemblyCounters,
}

impl SensorAssembler {
    /// `imu_period`: the nominal IMU sample period T_q (s).
    pub fn new(map: ResolvedSensorMapping, imu_period: f64) -> Self {
        Self {
            map,
            imu_period,
            clock: VehicleClock::new(),
            pending_xy: None,
            xy_sequence: SequenceTracker::new(16),
            star_sequence: SequenceTracker::new(16),
            imu_time_sequence: SequenceTracker::new(16),
            last_sample: None,
            time_reference: None,
            pending_star: [None; 4],
            counters: AssemblyCounters::default(),
        }
    }

    pub fn counters(&self) -> &AssemblyCounters {
        &self.counters
    }

    /// Feeds one frame; `Ok(None)` when it completed nothing (or is not a
    /// sensor frame), `Err` when it was rejected (already counted).
    pub fn handle_frame(&mut self, frame: &CanFrame) -> Result<Option<SensorEvent>, SensorError> {
        self.counters.frames_seen += 1;
        let Some(role) = self.role_of(frame) else {
            self.counters.frames_ignored += 1;
            return Ok(None);
        };
        let result = match role {
            SensorInput::ImuXy => self.handle_imu_xy(frame),
            SensorInput::ImuZ => self.handle_imu_z(frame),
            SensorInput::ImuTime => self.handle_imu_time(frame),
            SensorInput::StarComponent(i) => self.handle_star_component(frame, i),
            SensorInput::StarTime => self.handle_star_time(frame),
        }
        .map_err(|r| SensorError {
            reason: r.reason,
            input: role,
            id: frame.id(),
            detail: r.detail,
        });
        match &result {
            Ok(Some(SensorEvent::Imu(_))) => self.counters.imu_samples += 1,
            Ok(Some(SensorEvent::Star(_))) => self.counters.star_measurements += 1,
            Ok(None) => {}
            Err(e) => self.counters.rejected.bump(e.reason),
        }
        result
    }

    fn role_of(&self, frame: &CanFrame) -> Option<SensorInput> {
        let id = frame.id();
        if !frame.is_data() {
            return None;
        }
        if id == self.map.imu_xy.id {
            return Some(SensorInput::ImuXy);
        }
        if id == self.map.imu_z.id {
            return Some(SensorInput::ImuZ);
        }
        if id == self.map.imu_time.id {
            return Some(SensorInput::ImuTime);
        }
        if id == self.map.star_time.id {
            return Some(SensorInput::StarTime);
        }
        self.map
            .star_quat
            .iter()
            .position(|(m, _)| m.id == id)
            .map(SensorInput::StarComponent)
    }

    /// Length, CRC; returns the frame's counter (0 when the message has none).
    fn check_protection(message: &ResolvedMessage, frame: &CanFrame) -> Result<u8, Rejection> {
        if frame.len() < message.size {
            return Err(Rejection::new(
                RejectReason::Decode,
                RejectDetail::Length {
                    actual: frame.len(),
                    expected: message.size,
                },
            ));
        }
        if let Some(crc) = &message.crc {
            e2e::check(frame, crc).map_err(|e| match e {
                e2e::E2eError::CrcMismatch {
                    expected, actual, ..
                } => Rejection::new(
                    RejectReason::Crc,
                    RejectDetail::CrcMismatch {
                        computed: expected,
                        carried: actual,
                    },
                ),
                _ => Rejection::undecodable("E2E_CRC"),
            })?;
        }
        match &message.counter {
            Some(counter) => counter
                .decode_raw(frame.data())
                .map(|raw| (raw & 0xFF) as u8)
                .map_err(|_| Rejection::undecodable("E2E_Counter")),
            None => Ok(0),
        }
    }

    /// The physical value of `signal`; `role` names it in the error.
    fn decode(
        signal: &crate::can::dbc::Signal,
        role: &'static str,
        frame: &CanFrame,
    ) -> Result<f64, Rejection> {
        signal
            .decode(frame.data())
            .map_err(|_| Rejection::undecodable(role))
    }

    /// The raw value of `signal`; `role` names it in the error.
    fn decode_raw(
        signal: &crate::can::dbc::Signal,
        role: &'static str,
        frame: &CanFrame,
    ) -> Result<i64, Rejection> {
        signal
            .decode_raw(frame.data())
            .map_err(|_| Rejection::undecodable(role))
    }

    fn handle_imu_xy(&mut self, frame: &CanFrame) -> Result<Option<SensorEvent>, Rejection> {
        let m = &self.map.imu_xy;
        let counter = Self::check_protection(m, frame)?;
        if m.counter.is_some() && self.xy_sequence.observe(counter) == SequenceVerdict::Duplicate {
            return Err(Rejection::duplicate(counter));
        }
        let x = Self::decode(&self.map.delta_angle_x.signal, "delta_angle_x", frame)?
            * self.map.delta_angle_x.to_si;
        let y = Self::decode(&self.map.delta_angle_y.signal, "delta_angle_y", frame)?
            * self.map.delta_angle_y.to_si;
        let previous = self.pending_xy.replace(PendingXy {
            counter,
            dtheta_xy: [x, y],
        });
        match previous {
            // The Z frame of the previous sample never came.
            Some(p) => Err(Rejection::new(
                RejectReason::Unpaired,
                RejectDetail::PartnerNotFollowed {
                    counter: p.counter,
                    partner: SensorInput::ImuZ,
                },
            )),
            None => Ok(None),
        }
    }

    fn handle_imu_z(&mut self, frame: &CanFrame) -> Result<Option<SensorEvent>, Rejection> {
        let m = &self.map.imu_z;
        let counter = Self::check_protection(m, frame)?;
        let Some(xy) = self.pending_xy.take() else {
            return Err(Rejection::new(
                RejectReason::Unpaired,
                RejectDetail::PartnerMissing {
                    counter,
                    partner: SensorInput::ImuXy,
                },
            ));
        };
        if m.counter.is_some() && xy.counter != counter {
            return Err(Rejection::new(
                RejectReason::Unpaired,
                RejectDetail::CounterMismatch {
                    counter,
                    partner: SensorInput::ImuXy,
                    partner_counter: xy.counter,
                },
            ));
        }
        let z = Self::decode(&self.map.delta_angle_z.signal, "delta_angle_z", frame)?
            * self.map.delta_angle_z.to_si;
        let status = match Self::decode_raw(&self.map.imu_status, "status", frame)? {
            0 => ImuStatus::Ok,
            1 => ImuStatus::Degraded,
            2 => ImuStatus::Saturated,
            _ => ImuStatus::Failed,
        };
        let index =
            (Self::decode_raw(&self.map.sample_index, "sample_index", frame)? & 0xFFFF) as u16;
        let seq = match self.last_sample {
            None => u64::from(index),
            Some((last_seq, last_index)) => {
                // Read the 16-bit step as signed: a sample index at or
                // behind the last one is a repeated or reordered sample
                // (never 65535 lost ones), and it must not move the
                // sequence, or every later time of validity would be off.
                let step = index.wrapping_sub(last_index) as i16;
                if step <= 0 {
                    return Err(Rejection::new(
                        RejectReason::Duplicate,
                        RejectDetail::IndexNotAhead {
                            index,
                            last: last_index,
                        },
                    ));
                }
                let step = step.unsigned_abs();
                self.counters.imu_samples_missing += u64::from(step - 1);
                last_seq + u64::from(step)
            }
        };
        self.last_sample = Some((seq, index));
        let Some(reference) = self.time_reference else {
            return Err(Rejection::new(
                RejectReason::NoTimeReference,
                RejectDetail::BeforeTimeReference {
                    seq,
                    reference: SensorInput::ImuTime,
                },
            ));
        };
        let tov = reference.tov + (seq as f64 - reference.seq as f64) * self.imu_period;
        Ok(Some(SensorEvent::Imu(ImuSample {
            seq,
            tov,
            dtheta_g: Vector3::new(xy.dtheta_xy[0], xy.dtheta_xy[1], z),
            status,
        })))
    }

    fn handle_imu_time(&mut self, frame: &CanFrame) -> Result<Option<SensorEvent>, Rejection> {
        let m = &self.map.imu_time;
        let counter = Self::check_protection(m, frame)?;
        if m.counter.is_some()
            && self.imu_time_sequence.observe(counter) == SequenceVerdict::Duplicate
        {
            return Err(Rejection::duplicate(counter));
        }
        let index =
            (Self::decode_raw(&self.map.time_sample_index, "sample_index", frame)? & 0xFFFF) as u16;
        let tov_signal = &self.map.imu_time_of_validity.signal;
        let raw_tov = Self::decode_raw(tov_signal, "time_of_validity", frame)?;
        let tov_units = tov_signal.factor * raw_tov as f64 + tov_signal.offset;
        let tov = self.unwrap_time(tov_units, self.map.imu_time_of_validity.to_si);
        // The referenced sample is at or before the latest one seen.
        let seq = match self.last_sample {
            Some((last_seq, last_index)) => {
                let back = u64::from(last_index.wrapping_sub(index));
                last_seq.saturating_sub(back)
            }
            None => u64::from(index),
        };
        self.time_reference = Some(TimeReference { seq, tov });
        Ok(None)
    }

    /// Times of validity on the bus are 32-bit counters; unwrap them on the
    /// shared vehicle clock when they are microseconds (our DBC), else take
    /// them as they are.
    fn unwrap_time(&mut self, value_in_units: f64, to_si: f64) -> f64 {
        if (to_si - 1e-6).abs() < 1e-15 && (0.0..=f64::from(u32::MAX)).contains(&value_in_units) {
            self.clock.unwrap_seconds(value_in_units as u32)
        } else {
            value_in_units * to_si
        }
    }

    fn handle_star_component(
        &mut self,
        frame: &CanFrame,
        index: usize,
    ) -> Result<Option<SensorEvent>, Rejection> {
        let (m, signal) = &self.map.star_quat[index];
        let counter = Self::check_protection(m, frame)?;
        let value = Self::decode(signal, "component", frame)?;
        self.pending_star[index] = Some((counter, value));
        Ok(None)
    }

    fn handle_star_time(&mut self, frame: &CanFrame) -> Result<Option<SensorEvent>, Rejection> {
        let m = &self.map.star_time;
        let counter = Self::check_protection(m, frame)?;
        let components = std::mem::take(&mut self.pending_star);
        if m.counter.is_some() {
            match self.star_sequence.observe(counter) {
                SequenceVerdict::Duplicate => return Err(Rejection::duplicate(counter)),
                SequenceVerdict::Jump { lost } => {
                    self.counters.star_measurements_missing += u64::from(lost)
                }
                SequenceVerdict::InSequence => {}
            }
        }
        let mut wxyz = [0.0; 4];
        for (i, component) in components.iter().enumerate() {
            match component {
                Some((c, value)) if *c == counter || m.counter.is_none() => wxyz[i] = *value,
                _ => {
                    return Err(Rejection::new(
                        RejectReason::Unpaired,
                        RejectDetail::PartnerMissing {
                            counter,
                            partner: SensorInput::StarComponent(i),
                        },
                    ))
                }
            }
        }
        let q = Quaternion::new(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
        let norm = q.norm();
        if !norm.is_finite() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(Rejection::new(
                RejectReason::InvalidQuaternion,
                RejectDetail::QuaternionNorm { norm },
            ));
        }
        let valid = Self::decode_raw(&self.map.star_valid, "valid", frame)? != 0;
        let num_stars =
            Self::decode_raw(&self.map.star_num_stars, "num_stars", frame)?.clamp(0, 255) as u8;
        let tov_signal = &self.map.star_time_of_validity.signal;
        let raw_tov = Self::decode_raw(tov_signal, "time_of_validity", frame)?;
        let tov_units = tov_signal.factor * raw_tov as f64 + tov_signal.offset;
        let tov = self.unwrap_time(tov_units, self.map.star_time_of_validity.to_si);
        Ok(Some(SensorEvent::Star(StarMeasurement {
            tov,
            q_inertial_to_sensor: UnitQuaternion::from_quaternion(q),
            valid,
            num_stars,
        })))
    }
}

/// A rejection before it is tied to its input and frame id (done once, in
/// [`SensorAssembler::handle_frame`]).
#[derive(Debug, Clone, Copy)]
struct Rejection {
    reason: RejectReason,
    detail: RejectDetail,
}

impl Rejection {
    fn new(reason: RejectReason, detail: RejectDetail) -> Self {
        Self { reason, detail }
    }

    fn undecodable(signal: &'static str) -> Self {
        Self::new(RejectReason::Decode, RejectDetail::Signal { signal })
    }

    fn duplicate(counter: u8) -> Self {
        Self::new(
            RejectReason::Duplicate,
            RejectDetail::CounterRepeated { counter },
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::dbc::Database;
    use crate::gateway::mapping::SensorMapping;
    use crate::gateway::sensors::units::ARCSEC;
    use approx::assert_abs_diff_eq;

    const T_Q: f64 = 1.0 / 128.0;

    struct Bus {
        db: Database,
    }

    impl Bus {
        fn new() -> Self {
            Self {
                db: Database::builtin_ads(),
            }
        }

        fn frame(&self, message: &str, counter: u8, values: &[(&str, f64)]) -> CanFrame {
            let m = self.db.message_by_name(message).unwrap();
            let mut data = [0u8; 8];
            for (name, value) in values {
                m.signal(name).unwrap().encode(*value, &mut data).unwrap();
            }
            let crc = m.signal("E2E_CRC").unwrap();
            let ctr = m.signal("E2E_Counter").unwrap();
            e2e::try_seal(&mut data, m.id, crc, ctr, counter).unwrap();
            CanFrame::classic(m.id, &data).unwrap()
        }

        fn imu(&self, counter: u8, index: u16, arcsec: [f64; 3]) -> [CanFrame; 2] {
            [
                self.frame(
                    "IMU_Increment_XY",
                    counter,
                    &[("DeltaAngleX", arcsec[0]), ("DeltaAngleY", arcsec[1])],
                ),
                self.frame(
                    "IMU_Increment_Z",
                    counter,
                    &[
                        ("DeltaAngleZ", arcsec[2]),
                        ("IMU_SampleIndex", f64::from(index)),
                        ("IMU_Status", 0.0),
                    ],
                ),
            ]
        }

        fn imu_time(&self, counter: u8, index: u16, micros: u32) -> CanFrame {
            self.frame(
                "IMU_Time",
                counter,
                &[
                    ("IMU_Time_SampleIndex", f64::from(index)),
                    ("IMU_Time_TimeOfValidity", f64::from(micros)),
                ],
            )
        }

        fn star(&self, counter: u8, wxyz: [f64; 4], micros: u32) -> Vec<CanFrame> {
            let mut frames: Vec<CanFrame> = ["W", "X", "Y", "Z"]
                .iter()
                .zip(wxyz)
                .map(|(axis, v)| {
                    self.frame(
                        &format!("ST_Quaternion_{axis}"),
                        counter,
                        &[(&format!("ST_Quat{axis}"), v)],
                    )
                })
                .collect();
            frames.push(self.frame(
                "ST_Time",
                counter,
                &[
                    ("ST_Valid", 1.0),
                    ("ST_NumStars", 12.0),
                    ("ST_TimeOfValidity", f64::from(micros)),
                ],
            ));
            frames
        }
    }

    fn assembler(bus: &Bus) -> SensorAssembler {
        let map = SensorMapping::default()
            .resolve(&bus.db, "ads.dbc")
            .unwrap();
        SensorAssembler::new(map, T_Q)
    }

    fn feed(
        a: &mut SensorAssembler,
        frames: &[CanFrame],
    ) -> Vec<Result<Option<SensorEvent>, SensorError>> {
        frames.iter().map(|f| a.handle_frame(f)).collect()
    }

    #[test]
    fn pairs_imu_frames_and_times_them_from_the_reference() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        let [xy, z] = bus.imu(0, 100, [1.0, -2.0, 3.5]);
        assert!(matches!(
            feed(&mut a, &[xy, z])[1],
            Err(SensorError {
                reason: RejectReason::NoTimeReference,
                ..
            })
        ));
        a.handle_frame(&bus.imu_time(0, 100, 2_000_000)).unwrap();
        let [xy, z] = bus.imu(1, 101, [1.0, -2.0, 3.5]);
        let results = feed(&mut a, &[xy, z]);
        let Ok(Some(SensorEvent::Imu(sample))) = results[1] else {
            panic!("expected a sample, got {results:?}");
        };
        assert_eq!(sample.seq, 101);
        assert_abs_diff_eq!(sample.tov, 2.0 + T_Q, epsilon = 1e-12);
        assert_abs_diff_eq!(sample.dtheta_g.x, 1.0 * ARCSEC, epsilon = 1e-15);
        assert_abs_diff_eq!(sample.dtheta_g.z, 3.5 * ARCSEC, epsilon = 1e-15);
    }

    #[test]
    fn counts_missing_samples_across_the_index_wrap() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 65534, 1_000_000)).unwrap();
        feed(&mut a, &bus.imu(0, 65534, [0.0; 3]));
        let results = feed(&mut a, &bus.imu(1, 2, [0.0; 3]));
        let Ok(Some(SensorEvent::Imu(sample))) = results[1] else {
            panic!("expected a sample, got {results:?}");
        };
        assert_eq!(sample.seq, 65534 + 4);
        assert_eq!(a.counters().imu_samples_missing, 3);
        assert_abs_diff_eq!(sample.tov, 1.0 + 4.0 * T_Q, epsilon = 1e-12);
    }

    #[test]
    fn rejects_a_corrupted_frame_and_keeps_going() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 10, 1_000_000)).unwrap();
        let [xy, z] = bus.imu(0, 10, [5.0; 3]);
        let mut bad = xy.data().to_vec();
        bad[4] ^= 0x10;
        let bad = CanFrame::classic(xy.id(), &bad).unwrap();
        let results = feed(&mut a, &[bad, z]);
        assert!(matches!(
            results[0],
            Err(SensorError {
                reason: RejectReason::Crc,
                ..
            })
        ));
        assert!(matches!(
            results[1],
            Err(SensorError {
                reason: RejectReason::Unpaired,
                ..
            })
        ));
        let results = feed(&mut a, &bus.imu(1, 11, [5.0; 3]));
        assert!(matches!(results[1], Ok(Some(SensorEvent::Imu(_)))));
        assert_eq!(a.counters().rejected(RejectReason::Crc), 1);
        assert_eq!(a.counters().rejected(RejectReason::Unpaired), 1);
    }

    #[test]
    fn a_reordered_sample_is_rejected_without_moving_the_sequence() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 10, 1_000_000)).unwrap();
        feed(&mut a, &bus.imu(0, 10, [0.0; 3]));
        feed(&mut a, &bus.imu(1, 11, [0.0; 3]));
        let late = feed(&mut a, &bus.imu(2, 10, [0.0; 3]));
        assert!(matches!(
            late[1],
            Err(SensorError {
                reason: RejectReason::Duplicate,
                ..
            })
        ));
        let next = feed(&mut a, &bus.imu(3, 12, [0.0; 3]));
        let Ok(Some(SensorEvent::Imu(sample))) = next[1] else {
            panic!("expected a sample, got {next:?}");
        };
        assert_eq!(sample.seq, 12);
        assert_eq!(a.counters().imu_samples_missing, 0);
        assert_abs_diff_eq!(sample.tov, 1.0 + 2.0 * T_Q, epsilon = 1e-12);
    }

    #[test]
    fn short_frames_are_decode_errors() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        let [xy, _] = bus.imu(0, 10, [5.0; 3]);
        let short = CanFrame::classic(xy.id(), &xy.data()[..5]).unwrap();
        assert!(matches!(
            a.handle_frame(&short),
            Err(SensorError {
                reason: RejectReason::Decode,
                ..
            })
        ));
    }

    #[test]
    fn assembles_a_star_measurement_across_the_time_wrap() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        let half = std::f64::consts::FRAC_1_SQRT_2;
        let first = feed(
            &mut a,
            &bus.star(3, [half, half, 0.0, 0.0], u32::MAX - 500_000),
        );
        let Ok(Some(SensorEvent::Star(m1))) = first[4] else {
            panic!("expected a measurement, got {first:?}");
        };
        let second = feed(&mut a, &bus.star(4, [half, 0.0, half, 0.0], 500_000));
        let Ok(Some(SensorEvent::Star(m2))) = second[4] else {
            panic!("expected a measurement, got {second:?}");
        };
        assert_abs_diff_eq!(m2.tov - m1.tov, 1.000_001, epsilon = 1e-9);
        assert!(m2.valid);
        assert_eq!(m2.num_stars, 12);
        assert_abs_diff_eq!(m2.q_inertial_to_sensor.j, half, epsilon = 1e-8);
    }

    #[test]
    fn a_star_group_with_a_missing_component_is_unpaired() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        let mut frames = bus.star(5, [1.0, 0.0, 0.0, 0.0], 1_000_000);
        frames.remove(2);
        let results = feed(&mut a, &frames);
        assert!(matches!(
            results[3],
            Err(SensorError {
                reason: RejectReason::Unpaired,
                ..
            })
        ));
    }

    #[test]
    fn a_non_unit_quaternion_is_rejected() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        let results = feed(&mut a, &bus.star(5, [0.9, 0.0, 0.0, 0.0], 1_000_000));
        assert!(matches!(
            results[4],
            Err(SensorError {
                reason: RejectReason::InvalidQuaternion,
                ..
            })
        ));
    }
}
