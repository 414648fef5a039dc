//! Sensor assembly: CAN frames in, [`ImuSample`]s and [`StarMeasurement`]s out.
//!
//! Sans-IO like the estimator: frames are fed one at a time in bus order and
//! the assembler answers with at most one completed sample. It
//! - checks each sensor frame's E2E protection (CRC-8 and rolling counter),
//! - pairs the frames of one IMU sample (XY and Z, in either order, within
//!   12 IMU frames) and of one star-tracker measurement (W, X, Y, Z then
//!   Time) by their shared counter,
//! - unwraps the 16-bit IMU sample index into a sequence number and counts
//!   the samples missing from it (gaps are reported, never hidden),
//! - gives every IMU sample its time of validity from the latest `IMU_Time`
//!   reference: `tov = tov_ref + (seq − seq_ref)·T_q`,
//! - holds IMU samples to the plausibility limits of `[supervision]`.
//!
//! Every rejected frame is a [`SensorError`] value with a [`RejectReason`],
//! counted in [`AssemblyCounters`]; nothing else is lost. Per fault class:
//!
//! | fault | rejected | bridged / resynced | counted |
//! |---|---|---|---|
//! | bad CRC, short frame, undecodable signal | the frame | its sample is missing; the core bridges ≤ `imu.max_bridged_gap_samples` | `crc`, `decode` |
//! | lost frame (XY or Z, star component) | the partner frame (`unpaired`; an IMU half when its counter comes round again) | as above | `unpaired`, `imu_samples_missing` |
//! | IMU frames reordered | XY/Z pairs within 12 frames are paired; a whole sample later than one after it is refused (`duplicate`): no reorder buffer yet | the core bridges the gap left | `duplicate` |
//! | lost Z frame of the sample an `IMU_Time` refers to | nothing | the reference is placed by the signed 16-bit step from the latest sample, ahead or behind | — |
//! | repeated or late sample (index < `imu_restart_back_samples` behind) | the sample (`duplicate`) | the sequence does not move | `duplicate` |
//! | IMU restart (index ≥ `imu_restart_back_samples` behind) | samples until the next `IMU_Time` (`no_time_reference`) | the sequence goes on by one, the time reference and the spike reference are dropped and taken afresh | event `imu_restart` |
//! | vehicle clock step (`IMU_Time` > `clock_step_tolerance_s` off the time the sample count predicts) | nothing | the new reference is used at once, samples pass with the new times (the core re-initialises); after a step back the 32-bit unwrapping follows the new time | events `clock_step_forward`, `clock_step_back` |
//! | IMU rate above `imu_max_rate_deg_s`, or change of rate above `imu_max_accel_deg_s2` since the last plausible sample (a spike with a valid CRC) | the sample (`implausible`) | a lost sample for the core, which bridges it; after 4 refusals in a row the next sample is taken (a real step of rate, or a bad reference, cannot lock the IMU out) | `implausible` |
//! | IMU status failed or saturated | nothing here | passed on flagged; the core treats it as missing and bridges it; it is no reference for the spike check | the core's `imu_rejected_status` |
//! | star quaternion norm off 1 | the measurement | — | `invalid_quaternion` |
//!
//! | star-tracker clock step of its own (`ST_Time` > `star_clock_step_tolerance_s` off the tracker's cadence, the periods counted on the IMU's time base), or a star-tracker restart whose time goes back with its counter | nothing | resynced: the step is taken off every later `ST_Time` (to ±2× the tracker's jitter), the rolling counter starts afresh; a vehicle step (IMU and tracker together) cancels out | event `star_clock_step` (only when the tracker stays off the IMU's time base) |
//!
//! Star-tracker times are otherwise passed on as they come (the core judges
//! stale or out-of-order measurements); see [`super::star_clock`].

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::can::e2e;
use crate::can::frame::CanFrame;
use crate::estimator::types::{ImuSample, ImuStatus, StarMeasurement};

use super::reject::{RejectDetail, RejectReason, SensorError, SensorInput};
use super::sequence_tracker::{SequenceTracker, SequenceVerdict};
use super::star_clock::StarClock;
use super::vehicle_clock::VehicleClock;
use crate::gateway::counts::Counts;
use crate::gateway::mapping::{ResolvedMessage, ResolvedSensorMapping};
use crate::gateway::supervision::AssemblyLimits;

crate::count_keys! {
    /// Sensor events that are not rejections but say the stream broke.
    pub enum AssemblyEvent {
        /// The IMU sample index stepped back by `imu_restart_back_samples`
        /// or more: the IMU restarted; the time reference is dropped and
        /// taken afresh from the next `IMU_Time`.
        ImuRestart => "imu_restart",
        /// An `IMU_Time` later than the sample count predicts.
        ClockStepForward => "clock_step_forward",
        /// An `IMU_Time` earlier than the sample count predicts.
        ClockStepBack => "clock_step_back",
        /// The star tracker's clock stepped on its own: its times are off
        /// its cadence and stay off the IMU's time base (resynced, see
        /// [`super::star_clock`]).
        StarClockStep => "star_clock_step",
    }
}

/// What the assembler has counted so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AssemblyCounters {
    pub frames_seen: u64,
    /// Frames whose id is not a sensor message (other traffic, our outputs).
    pub frames_ignored: u64,
    pub rejected: Counts<RejectReason>,
    pub events: Counts<AssemblyEvent>,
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

    /// Clock steps seen: the vehicle's (at `IMU_Time`), forward and back,
    /// and the star tracker's own.
    pub fn clock_steps(&self) -> u64 {
        self.events.get(AssemblyEvent::ClockStepForward)
            + self.events.get(AssemblyEvent::ClockStepBack)
            + self.events.get(AssemblyEvent::StarClockStep)
    }
}

/// A completed sensor sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorEvent {
    Imu(ImuSample),
    Star(StarMeasurement),
}

/// The star tracker's period until [`SensorAssembler::with_star_period`] (s).
const DEFAULT_STAR_PERIOD_S: f64 = 1.0;

/// Allowed deviation of a star-tracker quaternion's norm from 1 (the DBC
/// resolution is 2^-30, so honest quaternions are far closer than this).
const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

#[derive(Debug, Clone, Copy)]
struct PendingXy {
    counter: u8,
    /// Which IMU increment frame it was (see `next_imu_frame`).
    frame_no: u64,
    dtheta_xy: [f64; 2],
}

/// A Z frame that came before its XY frame.
#[derive(Debug, Clone, Copy)]
struct PendingZ {
    counter: u8,
    frame_no: u64,
    z: f64,
    status: ImuStatus,
    index: u16,
}

/// A waiting half of an IMU sample pairs with a frame at most this many IMU
/// increment frames later: reordering within a few samples is paired, a
/// leftover from 16 counter values (32 frames) ago is not.
const MAX_PAIRING_AGE_FRAMES: u64 = 12;

/// A sample sequence number with its time of validity.
#[derive(Debug, Clone, Copy)]
struct TimeReference {
    seq: u64,
    tov: f64,
}

/// The last IMU sample that passed the plausibility checks.
#[derive(Debug, Clone, Copy)]
struct PlausibleSample {
    seq: u64,
    dtheta_g: Vector3<f64>,
}

/// Consecutive samples refused for their change of rate after which the
/// next one is taken as the new reference: a rate that really changed that
/// fast (or a bad reference) must not lock the IMU out for good.
const MAX_ACCEL_REJECTIONS_IN_A_ROW: u32 = 4;

/// Turns sensor frames into samples; see the module docs.
#[derive(Debug, Clone)]
pub struct SensorAssembler {
    map: ResolvedSensorMapping,
    imu_period: f64,
    star_period_s: f64,
    limits: AssemblyLimits,
    clock: VehicleClock,
    /// The star tracker's time base against the IMU's.
    star_clock: StarClock,
    /// Halves of IMU samples waiting for their partner, by counter value.
    pending_xy: [Option<PendingXy>; 16],
    pending_z: [Option<PendingZ>; 16],
    imu_frames: u64,
    xy_sequence: SequenceTracker,
    star_sequence: SequenceTracker,
    imu_time_sequence: SequenceTracker,
    /// Last sample: (unwrapped sequence number, raw 16-bit index).
    last_sample: Option<(u64, u16)>,
    time_reference: Option<TimeReference>,
    /// The last sample given a time of validity.
    last_timed: Option<TimeReference>,
    last_plausible: Option<PlausibleSample>,
    accel_rejections_in_a_row: u32,
    pending_star: [Option<(u8, f64)>; 4],
    counters: AssemblyCounters,
}

impl SensorAssembler {
    /// `imu_period`: the nominal IMU sample period T_q (s); the IMU checks
    /// have the default limits of `[supervision]`.
    pub fn new(map: ResolvedSensorMapping, imu_period: f64) -> Self {
        Self::with_limits(map, imu_period, AssemblyLimits::default())
    }

    pub fn with_limits(
        map: ResolvedSensorMapping,
        imu_period: f64,
        limits: AssemblyLimits,
    ) -> Self {
        Self {
            map,
            imu_period,
            star_period_s: DEFAULT_STAR_PERIOD_S,
            limits,
            clock: VehicleClock::new(),
            star_clock: StarClock::new(DEFAULT_STAR_PERIOD_S, limits.star_clock_step_tolerance_s),
            pending_xy: [None; 16],
            pending_z: [None; 16],
            imu_frames: 0,
            xy_sequence: SequenceTracker::new(16),
            star_sequence: SequenceTracker::new(16),
            imu_time_sequence: SequenceTracker::new(16),
            last_sample: None,
            time_reference: None,
            last_timed: None,
            last_plausible: None,
            accel_rejections_in_a_row: 0,
            pending_star: [None; 4],
            counters: AssemblyCounters::default(),
        }
    }

    /// The same assembler with other IMU limits; call before the first frame.
    pub fn with_assembly_limits(mut self, limits: AssemblyLimits) -> Self {
        self.limits = limits;
        self.star_clock = StarClock::new(self.star_period_s, limits.star_clock_step_tolerance_s);
        self
    }

    /// The star tracker's nominal period Δt (s), the cadence its clock steps
    /// are judged against (default 1 s); call before the first frame.
    pub fn with_star_period(mut self, period_s: f64) -> Self {
        self.star_period_s = period_s;
        self.star_clock = StarClock::new(period_s, self.limits.star_clock_step_tolerance_s);
        self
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
        let slot = usize::from(counter % 16);
        let now = self.next_imu_frame();
        if let Some(z) = self.pending_z[slot].take() {
            if now - z.frame_no <= MAX_PAIRING_AGE_FRAMES {
                // The Z frame came first (frames reordered on the bus).
                return self.complete_imu([x, y], z.z, z.status, z.index);
            }
            self.counters.rejected.bump(RejectReason::Unpaired);
        }
        let previous = self.pending_xy[slot].replace(PendingXy {
            counter,
            frame_no: now,
            dtheta_xy: [x, y],
        });
        match previous {
            // The Z frame of the sample 16 counters ago never came.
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

    /// Numbers the IMU increment frames, to tell a partner of this sample
    /// from one 16 counter values (32 frames) ago.
    fn next_imu_frame(&mut self) -> u64 {
        self.imu_frames += 1;
        self.imu_frames
    }

    fn handle_imu_z(&mut self, frame: &CanFrame) -> Result<Option<SensorEvent>, Rejection> {
        let m = &self.map.imu_z;
        let counter = Self::check_protection(m, frame)?;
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
        let slot = usize::from(counter % 16);
        let now = self.next_imu_frame();
        match self.pending_xy[slot].take() {
            Some(xy) if now - xy.frame_no <= MAX_PAIRING_AGE_FRAMES => {
                self.complete_imu(xy.dtheta_xy, z, status, index)
            }
            stale => {
                // Wait for the XY frame (it may come next, reordered).
                let evicted = self.pending_z[slot].replace(PendingZ {
                    counter,
                    frame_no: now,
                    z,
                    status,
                    index,
                });
                match (evicted, stale) {
                    // A Z frame whose XY frame never came.
                    (Some(e), _) => Err(Rejection::new(
                        RejectReason::Unpaired,
                        RejectDetail::PartnerMissing {
                            counter: e.counter,
                            partner: SensorInput::ImuXy,
                        },
                    )),
                    // An XY frame whose Z frame never came.
                    (None, Some(x)) => Err(Rejection::new(
                        RejectReason::Unpaired,
                        RejectDetail::PartnerNotFollowed {
                            counter: x.counter,
                            partner: SensorInput::ImuZ,
                        },
                    )),
                    (None, None) => Ok(None),
                }
            }
        }
    }

    /// A sample whose XY and Z frames are both in.
    fn complete_imu(
        &mut self,
        dtheta_xy: [f64; 2],
        z: f64,
        status: ImuStatus,
        index: u16,
    ) -> Result<Option<SensorEvent>, Rejection> {
        let seq = self.place_sample(index)?;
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
        let dtheta_g = Vector3::new(dtheta_xy[0], dtheta_xy[1], z);
        // A failed or saturated sample goes on flagged (the core counts it
        // and bridges it as missing); it is not a reference for the checks.
        if matches!(status, ImuStatus::Ok | ImuStatus::Degraded) {
            self.check_plausible(seq, &dtheta_g)?;
        }
        self.last_timed = Some(TimeReference { seq, tov });
        Ok(Some(SensorEvent::Imu(ImuSample {
            seq,
            tov,
            dtheta_g,
            status,
        })))
    }

    /// The sequence number of a new sample index: ahead of the last one
    /// (samples in between are missing), a little behind it (late or
    /// repeated: rejected, the sequence does not move), or far behind it
    /// (the IMU restarted: counted, the sequence goes on by one and the time
    /// reference is taken afresh from the next `IMU_Time`).
    fn place_sample(&mut self, index: u16) -> Result<u64, Rejection> {
        let Some((last_seq, last_index)) = self.last_sample else {
            return Ok(u64::from(index));
        };
        // The 16-bit step read as signed (never 65535 lost samples).
        let step = index.wrapping_sub(last_index) as i16;
        if step > 0 {
            self.counters.imu_samples_missing += u64::from(step.unsigned_abs() - 1);
            return Ok(last_seq + u64::from(step.unsigned_abs()));
        }
        if step.unsigned_abs() < self.limits.restart_back_samples {
            return Err(Rejection::new(
                RejectReason::Duplicate,
                RejectDetail::IndexNotAhead {
                    index,
                    last: last_index,
                },
            ));
        }
        self.counters.events.bump(AssemblyEvent::ImuRestart);
        self.time_reference = None;
        self.last_plausible = None;
        self.accel_rejections_in_a_row = 0;
        Ok(last_seq + 1)
    }

    /// The IMU plausibility limits: no rate above the limit about any axis,
    /// and no change of rate since the last plausible sample faster than the
    /// angular-acceleration limit. A refused sample is a lost one for the
    /// core, which bridges it.
    fn check_plausible(&mut self, seq: u64, dtheta_g: &Vector3<f64>) -> Result<(), Rejection> {
        let t_q = self.imu_period;
        let rate = dtheta_g.amax() / t_q;
        // A NaN rate is refused too.
        if rate.is_nan() || rate > self.limits.max_rate_rad_s {
            return Err(Rejection::new(
                RejectReason::Implausible,
                RejectDetail::RateAboveLimit {
                    rate_rad_s: rate,
                    limit_rad_s: self.limits.max_rate_rad_s,
                },
            ));
        }
        if let Some(last) = self.last_plausible {
            let dt = seq.saturating_sub(last.seq).max(1) as f64 * t_q;
            let accel = (dtheta_g - last.dtheta_g).amax() / t_q / dt;
            if accel > self.limits.max_accel_rad_s2
                && self.accel_rejections_in_a_row < MAX_ACCEL_REJECTIONS_IN_A_ROW
            {
                self.accel_rejections_in_a_row += 1;
                return Err(Rejection::new(
                    RejectReason::Implausible,
                    RejectDetail::AccelAboveLimit {
                        accel_rad_s2: accel,
                        limit_rad_s2: self.limits.max_accel_rad_s2,
                    },
                ));
            }
        }
        self.accel_rejections_in_a_row = 0;
        self.last_plausible = Some(PlausibleSample {
            seq,
            dtheta_g: *dtheta_g,
        });
        Ok(())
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
        // The referenced sample is normally the latest one seen, but its Z
        // frame may have been lost: place it by the signed 16-bit step from
        // the latest sample, ahead or behind.
        let seq = match self.last_sample {
            Some((last_seq, last_index)) => {
                let step = i64::from(index.wrapping_sub(last_index) as i16);
                (last_seq as i64 + step).max(0) as u64
            }
            None => u64::from(index),
        };
        self.check_clock_step(seq, tov);
        self.time_reference = Some(TimeReference { seq, tov });
        Ok(None)
    }

    /// Compares a new `IMU_Time` with the time the sample count predicts
    /// from the last timed sample; a difference beyond the tolerance is a
    /// vehicle clock step, counted. Either way the new reference is taken:
    /// samples go on with the new times (the core re-initialises on a step).
    fn check_clock_step(&mut self, seq: u64, tov: f64) {
        let Some(last) = self.last_timed else {
            return;
        };
        let predicted = last.tov + (seq as f64 - last.seq as f64) * self.imu_period;
        let step = tov - predicted;
        if step > self.limits.clock_step_tolerance_s {
            self.counters.events.bump(AssemblyEvent::ClockStepForward);
            self.star_clock.on_imu_step(step);
        } else if step < -self.limits.clock_step_tolerance_s {
            self.counters.events.bump(AssemblyEvent::ClockStepBack);
            self.star_clock.on_imu_step(step);
            // Unwrap later times around the new, earlier time.
            self.clock.follow_latest();
        }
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

    /// A star-tracker time onto the IMU's time base, through the
    /// star-tracker clock supervision (its own clock steps are resynced and
    /// counted; the rolling counter, which a restart resets, starts afresh).
    fn place_star_time(&mut self, raw_tov: f64) -> f64 {
        let imu_now = self.last_timed.map(|t| t.tov);
        let placed = self.star_clock.place(raw_tov, imu_now);
        if placed.step_s.is_some() {
            self.star_sequence.reset();
        }
        if placed.confirmed_step {
            self.counters.events.bump(AssemblyEvent::StarClockStep);
        }
        placed.tov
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
        let raw_tov = self.unwrap_time(tov_units, self.map.star_time_of_validity.to_si);
        let tov = self.place_star_time(raw_tov);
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
        // The Z frame waits for an XY frame with its counter.
        assert!(matches!(results[1], Ok(None)));
        let results = feed(&mut a, &bus.imu(1, 11, [5.0; 3]));
        assert!(matches!(results[1], Ok(Some(SensorEvent::Imu(_)))));
        assert_eq!(a.counters().rejected(RejectReason::Crc), 1);
        // Its partner never comes: when the counter comes round again, the
        // waiting Z frame is counted unpaired.
        for i in 2..17u16 {
            feed(&mut a, &bus.imu(i as u8, 10 + i, [5.0; 3]));
        }
        assert_eq!(a.counters().rejected(RejectReason::Unpaired), 1);
        assert_eq!(a.counters().imu_samples, 16);
    }

    #[test]
    fn a_z_frame_before_its_xy_frame_is_paired() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 10, 1_000_000)).unwrap();
        feed(&mut a, &bus.imu(0, 10, [1.0, 2.0, 3.0]));
        let [xy, z] = bus.imu(1, 11, [1.0, 2.0, 3.0]);
        let results = feed(&mut a, &[z, xy]);
        let s = sample(&results);
        assert_eq!(s.seq, 11);
        assert_abs_diff_eq!(s.dtheta_g.z, 3.0 * ARCSEC, epsilon = 1e-15);
        assert_eq!(a.counters().rejected_total(), 0);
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

    fn sample(results: &[Result<Option<SensorEvent>, SensorError>]) -> ImuSample {
        match results.last() {
            Some(Ok(Some(SensorEvent::Imu(sample)))) => *sample,
            other => panic!("expected a sample, got {other:?}"),
        }
    }

    fn reason(results: &[Result<Option<SensorEvent>, SensorError>]) -> Option<RejectReason> {
        match results.last() {
            Some(Err(e)) => Some(e.reason),
            _ => None,
        }
    }

    #[test]
    fn an_imu_time_whose_sample_lost_its_z_frame_keeps_the_time_reference() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 9, 1_000_000)).unwrap();
        feed(&mut a, &bus.imu(9, 9, [0.0; 3]));
        // Sample 10 loses its Z frame; its IMU_Time arrives anyway.
        let [xy, _] = bus.imu(10, 10, [0.0; 3]);
        a.handle_frame(&xy).unwrap();
        a.handle_frame(&bus.imu_time(1, 10, 1_007_813)).unwrap();
        let results = feed(&mut a, &bus.imu(11, 11, [0.0; 3]));
        let s = sample(&results);
        assert_eq!(s.seq, 11);
        // 1 s + 2 T_q (was: 512 s back, 65535 samples behind the reference).
        assert_abs_diff_eq!(s.tov, 1.007_813 + T_Q, epsilon = 1e-9);
        assert_eq!(a.counters().clock_steps(), 0);
    }

    #[test]
    fn a_sample_index_far_behind_is_a_restart_resynced_from_the_next_imu_time() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 40_000, 1_000_000)).unwrap();
        feed(&mut a, &bus.imu(0, 40_000, [0.0; 3]));
        feed(&mut a, &bus.imu(1, 40_001, [0.0; 3]));
        // The IMU restarts 30000 samples back: not a duplicate.
        let restarted = feed(&mut a, &bus.imu(2, 10_001, [0.0; 3]));
        assert_eq!(reason(&restarted), Some(RejectReason::NoTimeReference));
        assert_eq!(a.counters().events.get(AssemblyEvent::ImuRestart), 1);
        a.handle_frame(&bus.imu_time(1, 10_001, 1_015_625)).unwrap();
        let s = sample(&feed(&mut a, &bus.imu(3, 10_002, [0.0; 3])));
        assert_eq!(s.seq, 40_003);
        assert_abs_diff_eq!(s.tov, 1.015_625 + T_Q, epsilon = 1e-9);
        assert_eq!(a.counters().rejected(RejectReason::Duplicate), 0);
        assert_eq!(a.counters().clock_steps(), 0);
    }

    #[test]
    fn a_clock_step_back_is_counted_and_samples_go_on_with_the_new_times() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 100, 100_000_000)).unwrap();
        feed(&mut a, &bus.imu(0, 100, [0.0; 3]));
        // The vehicle clock steps back 60 s between two IMU_Time frames.
        a.handle_frame(&bus.imu_time(1, 101, 40_007_813)).unwrap();
        assert_eq!(a.counters().events.get(AssemblyEvent::ClockStepBack), 1);
        let s = sample(&feed(&mut a, &bus.imu(1, 101, [0.0; 3])));
        assert_abs_diff_eq!(s.tov, 40.007_813, epsilon = 1e-9);
        let s = sample(&feed(&mut a, &bus.imu(2, 102, [0.0; 3])));
        assert_abs_diff_eq!(s.tov, 40.007_813 + T_Q, epsilon = 1e-9);
        // And forward again.
        a.handle_frame(&bus.imu_time(2, 102, 100_015_625)).unwrap();
        assert_eq!(a.counters().events.get(AssemblyEvent::ClockStepForward), 1);
        assert_eq!(a.counters().clock_steps(), 2);
    }

    #[test]
    fn a_spike_with_a_valid_crc_is_refused_and_the_next_sample_passes() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 0, 1_000_000)).unwrap();
        let rate = [3.0, -2.0, 1.0]; // arcsec per sample: ~0.1 deg/s
        for i in 0..4u16 {
            sample(&feed(&mut a, &bus.imu(i as u8, i, rate)));
        }
        let spike = [3.0 + 100.0, -2.0, 1.0];
        let refused = feed(&mut a, &bus.imu(4, 4, spike));
        assert_eq!(reason(&refused), Some(RejectReason::Implausible));
        let s = sample(&feed(&mut a, &bus.imu(5, 5, rate)));
        // The refused sample is a gap of one for the core to bridge.
        assert_eq!(s.seq, 5);
        assert_eq!(a.counters().rejected(RejectReason::Implausible), 1);
    }

    #[test]
    fn a_rate_above_the_limit_is_refused() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 0, 1_000_000)).unwrap();
        // 400″ per 1/128 s = 14.2 deg/s > 10 deg/s.
        let refused = feed(&mut a, &bus.imu(0, 0, [0.0, 400.0, 0.0]));
        let Some(Err(e)) = refused.last() else {
            panic!("expected a rejection, got {refused:?}");
        };
        assert!(
            matches!(e.detail, RejectDetail::RateAboveLimit { .. }),
            "{e}"
        );
    }

    #[test]
    fn a_real_step_of_rate_is_taken_after_four_refusals() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 0, 1_000_000)).unwrap();
        sample(&feed(&mut a, &bus.imu(0, 0, [0.0; 3])));
        let stepped = [50.0, 0.0, 0.0];
        for i in 1..=4u16 {
            let r = feed(&mut a, &bus.imu(i as u8, i, stepped));
            assert_eq!(reason(&r), Some(RejectReason::Implausible), "sample {i}");
        }
        sample(&feed(&mut a, &bus.imu(5, 5, stepped)));
        sample(&feed(&mut a, &bus.imu(6, 6, stepped)));
    }

    #[test]
    fn failed_and_saturated_samples_go_on_flagged_for_the_core_to_bridge() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 0, 1_000_000)).unwrap();
        sample(&feed(&mut a, &bus.imu(0, 0, [0.0; 3])));
        let [xy, _] = bus.imu(1, 1, [900.0, 0.0, 0.0]);
        let z = bus.frame(
            "IMU_Increment_Z",
            1,
            &[("IMU_SampleIndex", 1.0), ("IMU_Status", 2.0)],
        );
        let s = sample(&feed(&mut a, &[xy, z]));
        assert_eq!(s.status, ImuStatus::Saturated);
        // Not a reference for the spike check: the next sample passes.
        sample(&feed(&mut a, &bus.imu(2, 2, [0.0; 3])));
    }
}
