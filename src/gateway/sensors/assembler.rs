//! Sensor assembly: CAN frames in, [`ImuSample`]s and [`StarMeasurement`]s out.
//!
//! Sans-IO like the estimator: frames are fed one at a time in bus order
//! with [`SensorAssembler::handle_frame`]; what they complete is polled with
//! [`SensorAssembler::poll_sample`] (none, one or several samples per frame,
//! in the quinn-proto manner). It
//! - checks each sensor frame's E2E protection (CRC-8 and rolling counter),
//! - pairs the frames of one IMU sample (XY and Z, in either order) and of
//!   one star-tracker measurement (W, X, Y, Z then Time) by their shared
//!   counter — per head (up to three, each its own messages and counter
//!   sequence; the measurement says which head),
//! - unwraps the 16-bit IMU sample index into a sequence number and puts
//!   samples that arrive out of order back in sequence in a small bounded
//!   reorder buffer ([`super::imu_reorder`], `[supervision]`
//!   `imu_reorder_depth_samples`, default 8); a sample still missing once
//!   that many later ones are in is given up: released as half a sample if
//!   one of its frames came, else counted missing (gaps are reported, never
//!   hidden),
//! - gives every IMU sample its time of validity from the latest `IMU_Time`
//!   reference: `tov = tov_ref + (seq − seq_ref)·T_q`, on the core's own
//!   time base, which vehicle clock steps do not move ([`super::core_time`];
//!   [`SensorAssembler::vehicle_time`] maps back for the outputs),
//! - holds IMU samples to the plausibility limits of `[supervision]`.
//!
//! Every rejected frame is a [`SensorError`] value with a [`RejectReason`],
//! counted in [`AssemblyCounters`]; nothing else is lost. Per fault class:
//!
//! | fault | rejected | bridged / resynced | counted |
//! |---|---|---|---|
//! | bad CRC, short frame, undecodable signal | the frame | as a lost frame (below) | `crc`, `decode` |
//! | lost XY or Z frame of an IMU sample | nothing: the frame that came goes on as half a sample ([`MissingAxes`]) once the reorder depth has passed; a lone XY frame (no index) is placed by its counter | the core fills the missing axes from its latest fit: no gap, no restart | `imu_half_samples` |
//! | both frames of a sample lost | — | a gap; the core bridges up to `imu.max_bridged_gap_samples` (16, 125 ms) in a row, a longer run restarts its chain | `imu_samples_missing` |
//! | IMU frames reordered | XY/Z pairs are paired in either order; whole samples up to the reorder depth late are put back in order; a sample later than that is refused (`duplicate`) and its place was given up as above | release waits at most (depth + 1)·T_q of bus time; times of validity are not affected | `duplicate` |
//! | star-tracker component lost | the measurement (`unpaired`) | — | `unpaired`, `star_measurements_missing` |
//! | lost Z frame of the sample an `IMU_Time` refers to | nothing | the reference is placed by the signed 16-bit step from the latest sample, ahead or behind | — |
//! | repeated sample (its index released or held already) | the sample (`duplicate`) | the sequence does not move | `duplicate` |
//! | IMU restart (index ≥ `imu_restart_back_samples` behind) | samples until the next `IMU_Time` (`no_time_reference`) | what is held is released first; the sequence goes on by one, the time reference and the spike reference are dropped and taken afresh | event `imu_restart` |
//! | vehicle clock step (`IMU_Time` > `clock_step_tolerance_s` off the time the sample count predicts), the IMU index contiguous (or over a gap it counted) | star-tracker measurements whose time may be on either clock (`ambiguous_epoch`, see [`super::star_clock`]) | absorbed: the core's time base goes on without the step (no restart), star-tracker times are mapped by the same step once they show it, outputs are stamped on the new vehicle clock from the step's instant on; after a step back the 32-bit unwrapping follows the new time | events `clock_step_forward`, `clock_step_back` |
//! | the same after an IMU restart (the count says nothing about the time that passed) | as above | not absorbed: the new time is taken as it comes, the core restarts its chain on the jump | the same events |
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
use crate::can::frame::{CanFrame, CanId};
use crate::estimator::types::{ImuSample, ImuStatus, MissingAxes, StarMeasurement};

use super::core_time::CoreTimeBase;
use super::imu_reorder::{ImuReorderBuffer, Released, ZHalf};
use super::ready_queue::ReadyQueue;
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
    /// IMU samples released with one of their two frames missing (the
    /// estimator fills the missing axes).
    pub imu_half_samples: u64,
    /// Released samples overwritten because nobody polled them.
    pub unpolled_dropped: u64,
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

/// A waiting XY frame pairs with a Z frame (or is taken as a lone half) at
/// most this many IMU increment frames later: the reorder window (two
/// frames a sample, and an `IMU_Time` now and then), but less than the 32
/// frames after which its counter comes round again, so a leftover from 16
/// samples ago is never taken for this sample's partner.
fn pairing_age_frames(reorder_depth: u16) -> u64 {
    (2 * (u64::from(reorder_depth) + 1) + 4).max(12)
}

/// A sample sequence number with its time of validity (on the core's time
/// base, [`CoreTimeBase`]).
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
    /// The core's time base, which vehicle clock steps do not move.
    core_time: CoreTimeBase,
    /// Each star-tracker head's time base against the IMU's.
    star_clock: Vec<StarClock>,
    /// XY frames waiting for their Z frame (which carries the sample
    /// index), by counter value.
    pending_xy: [Option<PendingXy>; 16],
    /// Samples placed by their index, put back in sequence order.
    reorder: ImuReorderBuffer,
    /// (counter − sequence number) mod 16 of the last whole sample: places a
    /// lone XY frame, which has no index.
    counter_offset: Option<u8>,
    /// Status of the last released sample (a lone XY frame has none).
    last_status: ImuStatus,
    imu_frames: u64,
    xy_sequence: SequenceTracker,
    /// Per star-tracker head (the mapping's heads, in order).
    star_sequence: Vec<SequenceTracker>,
    imu_time_sequence: SequenceTracker,
    /// Last sample: (unwrapped sequence number, raw 16-bit index).
    last_sample: Option<(u64, u16)>,
    time_reference: Option<TimeReference>,
    /// The last sample given a time of validity.
    last_timed: Option<TimeReference>,
    last_plausible: Option<PlausibleSample>,
    accel_rejections_in_a_row: u32,
    pending_star: Vec<[Option<(u8, f64)>; 4]>,
    ready: ReadyQueue,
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
        let heads = map.star_heads.len();
        Self {
            map,
            imu_period,
            star_period_s: DEFAULT_STAR_PERIOD_S,
            limits,
            clock: VehicleClock::new(),
            core_time: CoreTimeBase::new(),
            star_clock: star_clocks(heads, DEFAULT_STAR_PERIOD_S, &limits),
            pending_xy: [None; 16],
            reorder: ImuReorderBuffer::new(limits.reorder_depth),
            counter_offset: None,
            last_status: ImuStatus::Ok,
            imu_frames: 0,
            xy_sequence: SequenceTracker::new(16),
            star_sequence: vec![SequenceTracker::new(16); heads],
            imu_time_sequence: SequenceTracker::new(16),
            last_sample: None,
            time_reference: None,
            last_timed: None,
            last_plausible: None,
            accel_rejections_in_a_row: 0,
            pending_star: vec![[None; 4]; heads],
            ready: ReadyQueue::default(),
            counters: AssemblyCounters::default(),
        }
    }

    /// The same assembler with other IMU limits; call before the first frame.
    pub fn with_assembly_limits(mut self, limits: AssemblyLimits) -> Self {
        self.limits = limits;
        self.reorder = ImuReorderBuffer::new(limits.reorder_depth);
        self.star_clock = star_clocks(self.map.star_heads.len(), self.star_period_s, &limits);
        self
    }

    /// The star tracker's nominal period Δt (s), the cadence its clock steps
    /// are judged against (default 1 s); call before the first frame.
    pub fn with_star_period(mut self, period_s: f64) -> Self {
        self.star_period_s = period_s;
        self.star_clock = star_clocks(self.map.star_heads.len(), period_s, &self.limits);
        self
    }

    pub fn counters(&self) -> &AssemblyCounters {
        &self.counters
    }

    /// Whether `frame` is one of the configured sensor messages (anything
    /// else is ignored: other traffic, the gateway's own outputs in a log).
    pub fn is_sensor_frame(&self, frame: &CanFrame) -> bool {
        self.role_of(frame).is_some()
    }

    /// The vehicle time of a time of validity on the core's time base (what
    /// the samples carry), on the vehicle clock as it read at that instant:
    /// how outputs are stamped for the bus ([`super::core_time`]).
    pub fn vehicle_time(&self, core_tov: f64) -> f64 {
        self.core_time.to_vehicle(core_tov)
    }

    /// Feeds one frame; `Err` when the frame itself was rejected (already
    /// counted). What it completed — none, one or several samples and
    /// measurements, and rejections decided only when a held sample is
    /// released — waits for [`Self::poll_sample`].
    ///
    /// After each call, call [`Self::poll_sample`] until it returns `None`:
    /// samples come out in sequence order (IMU) and arrival order (star
    /// tracker), each before anything the next frame releases.
    pub fn handle_frame(&mut self, frame: &CanFrame) -> Result<(), SensorError> {
        self.counters.frames_seen += 1;
        let Some(role) = self.role_of(frame) else {
            self.counters.frames_ignored += 1;
            return Ok(());
        };
        let result = match role {
            SensorInput::ImuXy => self.handle_imu_xy(frame),
            SensorInput::ImuZ => self.handle_imu_z(frame),
            SensorInput::ImuTime => self.handle_imu_time(frame),
            SensorInput::StarComponent(head, i) => self.handle_star_component(frame, head, i),
            SensorInput::StarTime(head) => self.handle_star_time(frame, head),
        };
        result.map_err(|r| self.reject(r, role, frame.id()))
    }

    /// A rejection counted, with what was rejected.
    fn reject(&mut self, r: Rejection, input: SensorInput, id: CanId) -> SensorError {
        self.counters.rejected.bump(r.reason);
        SensorError {
            reason: r.reason,
            input,
            id,
            detail: r.detail,
        }
    }

    /// The next sample, measurement or release-time rejection (no time
    /// reference, implausible) the frames so far completed; `None` when
    /// there is nothing more. See [`Self::handle_frame`] for the order.
    pub fn poll_sample(&mut self) -> Option<Result<SensorEvent, SensorError>> {
        self.ready.pop()
    }

    /// Queues what a released IMU sample became (a sample, or a rejection
    /// decided at its release, reported against the Z frame that completes
    /// samples), counting it.
    fn emit_imu(&mut self, result: Result<SensorEvent, Rejection>) {
        let item = match result {
            Ok(event) => Ok(event),
            Err(r) => Err(self.reject(r, SensorInput::ImuZ, self.map.imu_z.id)),
        };
        self.queue(item);
    }

    /// Queues an event or a rejection for [`Self::poll_sample`], counting
    /// the events (and what a full queue had to drop).
    fn queue(&mut self, item: Result<SensorEvent, SensorError>) {
        match &item {
            Ok(SensorEvent::Imu(_)) => self.counters.imu_samples += 1,
            Ok(SensorEvent::Star(_)) => self.counters.star_measurements += 1,
            Err(_) => {}
        }
        if self.ready.push(item) {
            self.counters.unpolled_dropped += 1;
        }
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
        self.map
            .star_heads
            .iter()
            .enumerate()
            .find_map(|(head, h)| {
                if h.time.id == id {
                    return Some(SensorInput::StarTime(head));
                }
                h.quat
                    .iter()
                    .position(|(m, _)| m.id == id)
                    .map(|i| SensorInput::StarComponent(head, i))
            })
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

    fn handle_imu_xy(&mut self, frame: &CanFrame) -> Result<(), Rejection> {
        let m = &self.map.imu_xy;
        let counter = Self::check_protection(m, frame)?;
        if m.counter.is_some() && self.xy_sequence.observe(counter) == SequenceVerdict::Duplicate {
            return Err(Rejection::duplicate(counter));
        }
        let x = Self::decode(&self.map.delta_angle_x.signal, "delta_angle_x", frame)?
            * self.map.delta_angle_x.to_si;
        let y = Self::decode(&self.map.delta_angle_y.signal, "delta_angle_y", frame)?
            * self.map.delta_angle_y.to_si;
        let now = self.next_imu_frame();
        // Its Z frame came first and waits in the reorder buffer.
        if self.reorder.merge_xy(counter, [x, y]) {
            self.release_due();
            return Ok(());
        }
        let previous = self.pending_xy[usize::from(counter % 16)].replace(PendingXy {
            counter,
            frame_no: now,
            dtheta_xy: [x, y],
        });
        match previous {
            // The Z frame of the sample 16 counters ago never came, and the
            // sample was given up without it.
            Some(p) => Err(Rejection::new(
                RejectReason::Unpaired,
                RejectDetail::PartnerNotFollowed {
                    counter: p.counter,
                    partner: SensorInput::ImuZ,
                },
            )),
            None => Ok(()),
        }
    }

    /// Numbers the IMU increment frames, to tell a partner of this sample
    /// from one 16 counter values (32 frames) ago.
    fn next_imu_frame(&mut self) -> u64 {
        self.imu_frames += 1;
        self.imu_frames
    }

    fn handle_imu_z(&mut self, frame: &CanFrame) -> Result<(), Rejection> {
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
        let now = self.next_imu_frame();
        let xy = self.take_partner_xy(counter, now);
        let seq = self.place_sample(index)?;
        if self.reorder.is_beyond_window(seq) {
            self.release_all();
        }
        let z = ZHalf { z, status };
        match self.reorder.insert(seq, counter, z, xy) {
            Ok(skipped) => self.counters.imu_samples_missing += skipped,
            Err(_) => {
                // Released already (a repeat, or later than the reorder
                // depth) or held already: the sequence does not move.
                let last = self.last_sample.map_or(index, |(_, i)| i);
                return Err(Rejection::new(
                    RejectReason::Duplicate,
                    RejectDetail::IndexNotAhead { index, last },
                ));
            }
        }
        self.release_due();
        Ok(())
    }

    /// The XY frame waiting with this counter, if it is recent enough to be
    /// this Z frame's partner (an older one is counted unpaired).
    fn take_partner_xy(&mut self, counter: u8, now: u64) -> Option<[f64; 2]> {
        let waiting = self.pending_xy[usize::from(counter % 16)].take()?;
        if now - waiting.frame_no <= pairing_age_frames(self.limits.reorder_depth) {
            Some(waiting.dtheta_xy)
        } else {
            self.counters.rejected.bump(RejectReason::Unpaired);
            None
        }
    }

    /// Releases the held samples that are due, in sequence order.
    fn release_due(&mut self) {
        while let Some(released) = self.reorder.pop() {
            self.release(released);
        }
    }

    /// Releases everything held (before the stream restarts or jumps).
    fn release_all(&mut self) {
        while let Some(released) = self.reorder.pop_all() {
            self.release(released);
        }
    }

    /// One sample out of the reorder buffer: whole, half (only one of its
    /// frames came) or missing.
    fn release(&mut self, released: Released) {
        let (seq, xy, z, status, missing) = match released {
            Released::Held(held) => {
                let missing = match held.xy {
                    Some(_) => {
                        self.counter_offset =
                            Some(held.counter.wrapping_sub((held.seq % 16) as u8) % 16);
                        MissingAxes::None
                    }
                    None => MissingAxes::Xy,
                };
                let xy = held.xy.unwrap_or([f64::NAN; 2]);
                (held.seq, xy, held.z.z, held.z.status, missing)
            }
            Released::Missing { seq } => match self.take_lone_xy(seq) {
                Some(xy) => (seq, xy, f64::NAN, self.last_status, MissingAxes::Z),
                None => {
                    self.counters.imu_samples_missing += 1;
                    return;
                }
            },
        };
        if missing != MissingAxes::None {
            self.counters.imu_half_samples += 1;
        }
        self.last_status = status;
        let result = self.complete_imu(seq, Vector3::new(xy[0], xy[1], z), status, missing);
        self.emit_imu(result);
    }

    /// The XY frame of sample `seq`, whose Z frame never came: found by the
    /// counter the sample must have had (the offset of the last whole
    /// sample), if it arrived recently enough.
    fn take_lone_xy(&mut self, seq: u64) -> Option<[f64; 2]> {
        let offset = self.counter_offset?;
        let counter = ((seq % 16) as u8 + offset) % 16;
        let slot = usize::from(counter);
        let waiting = self.pending_xy[slot]?;
        if self.imu_frames - waiting.frame_no > pairing_age_frames(self.limits.reorder_depth) {
            return None;
        }
        self.pending_xy[slot] = None;
        Some(waiting.dtheta_xy)
    }

    /// A sample out of the reorder buffer, timed and checked; its missing
    /// axes are NaN already ([`Self::release`]).
    fn complete_imu(
        &mut self,
        seq: u64,
        dtheta_g: Vector3<f64>,
        status: ImuStatus,
        missing: MissingAxes,
    ) -> Result<SensorEvent, Rejection> {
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
        // A failed or saturated sample goes on flagged (the core counts it
        // and bridges it as missing); it is not a reference for the checks.
        if matches!(status, ImuStatus::Ok | ImuStatus::Degraded) {
            // Missing axes are held to the last plausible sample's values.
            let mut checked = dtheta_g;
            for i in (0..3).filter(|&i| !missing.is_measured(i)) {
                checked[i] = self.last_plausible.map_or(0.0, |p| p.dtheta_g[i]);
            }
            self.check_plausible(seq, &checked)?;
        }
        self.last_timed = Some(TimeReference { seq, tov });
        Ok(SensorEvent::Imu(ImuSample {
            seq,
            tov,
            dtheta_g,
            status,
            missing,
        }))
    }

    /// The sequence number of a new sample index: ahead of the newest one
    /// placed (the reorder buffer counts the samples in between missing if
    /// they never come), a little behind it (reordered, or late or
    /// repeated: the reorder buffer tells), or far behind it (the IMU
    /// restarted: counted, what is held is released, the sequence goes on
    /// by one and the time reference is taken afresh from the next
    /// `IMU_Time`).
    fn place_sample(&mut self, index: u16) -> Result<u64, Rejection> {
        let Some((last_seq, last_index)) = self.last_sample else {
            self.last_sample = Some((u64::from(index), index));
            return Ok(u64::from(index));
        };
        // The 16-bit step read as signed (never 65535 lost samples).
        let step = index.wrapping_sub(last_index) as i16;
        if step > 0 {
            let seq = last_seq + u64::from(step.unsigned_abs());
            self.last_sample = Some((seq, index));
            return Ok(seq);
        }
        if step.unsigned_abs() < self.limits.restart_back_samples {
            return last_seq
                .checked_sub(u64::from(step.unsigned_abs()))
                .ok_or(Rejection::new(
                    RejectReason::Duplicate,
                    RejectDetail::IndexNotAhead {
                        index,
                        last: last_index,
                    },
                ));
        }
        self.counters.events.bump(AssemblyEvent::ImuRestart);
        self.release_all();
        self.reorder.reset();
        self.counter_offset = None;
        self.time_reference = None;
        self.last_plausible = None;
        self.accel_rejections_in_a_row = 0;
        self.last_sample = Some((last_seq + 1, index));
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

    fn handle_imu_time(&mut self, frame: &CanFrame) -> Result<(), Rejection> {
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
        let vehicle_tov = self.unwrap_time(tov_units, self.map.imu_time_of_validity.to_si);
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
        self.check_clock_step(seq, vehicle_tov);
        let tov = self.core_time.to_core(vehicle_tov);
        self.time_reference = Some(TimeReference { seq, tov });
        Ok(())
    }

    /// Compares a new `IMU_Time` with the time the sample count predicts
    /// from the last timed sample; a difference beyond the tolerance is a
    /// vehicle clock step, counted.
    ///
    /// While the sample count is trusted across it (no IMU restart since the
    /// last reference: the index went on contiguously, or over a gap it
    /// counted) the step is absorbed into the core's time base: the core
    /// goes on undisturbed and outputs are stamped on the new clock. After an
    /// IMU restart the count says nothing about the time that passed (the IMU
    /// may have been silent for any time), so the new time is taken as it
    /// comes: the core sees the jump and restarts its chain, as it must for a
    /// gap it cannot bridge; a jump back is still counted as a step (time
    /// does not run back), one forward too (a step or a silence, which
    /// cannot be told apart).
    fn check_clock_step(&mut self, seq: u64, vehicle_tov: f64) {
        let Some(last) = self.last_timed else {
            return;
        };
        let predicted = last.tov + (seq as f64 - last.seq as f64) * self.imu_period;
        let step = self.core_time.to_core(vehicle_tov) - predicted;
        if step.abs() <= self.limits.clock_step_tolerance_s {
            return;
        }
        if step > 0.0 {
            self.counters.events.bump(AssemblyEvent::ClockStepForward);
        } else {
            self.counters.events.bump(AssemblyEvent::ClockStepBack);
            // Unwrap later times around the new, earlier time.
            self.clock.follow_latest();
        }
        self.star_clock.iter_mut().for_each(|c| c.on_imu_step(step));
        let count_trusted = self.time_reference.is_some();
        if count_trusted {
            self.core_time.absorb_step(step, predicted);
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
    ///
    /// The star clocks work on the vehicle clock as it reads now; the time
    /// goes to the core on its own time base. A measurement whose epoch is
    /// ambiguous across a vehicle clock step is refused (`ambiguous_epoch`).
    fn place_star_time(&mut self, head: usize, raw_tov: f64) -> Result<f64, Rejection> {
        let offset = self.core_time.offset_s();
        let imu_now = self.last_timed.map(|t| t.tov + offset);
        let placed = self.star_clock[head].place(raw_tov, imu_now);
        if placed.step_s.is_some() {
            self.star_sequence[head].reset();
        }
        if placed.confirmed_step {
            self.counters.events.bump(AssemblyEvent::StarClockStep);
        }
        if let Some(step_s) = placed.ambiguous_step_s {
            return Err(Rejection::new(
                RejectReason::AmbiguousEpoch,
                RejectDetail::EpochAcrossClockStep { step_s },
            ));
        }
        Ok(placed.tov - offset)
    }

    fn handle_star_component(
        &mut self,
        frame: &CanFrame,
        head: usize,
        index: usize,
    ) -> Result<(), Rejection> {
        let (m, signal) = &self.map.star_heads[head].quat[index];
        let counter = Self::check_protection(m, frame)?;
        let value = Self::decode(signal, "component", frame)?;
        self.pending_star[head][index] = Some((counter, value));
        Ok(())
    }

    fn handle_star_time(&mut self, frame: &CanFrame, head: usize) -> Result<(), Rejection> {
        let m = &self.map.star_heads[head].time;
        let counter = Self::check_protection(m, frame)?;
        let components = std::mem::take(&mut self.pending_star[head]);
        if m.counter.is_some() {
            match self.star_sequence[head].observe(counter) {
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
                            partner: SensorInput::StarComponent(head, i),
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
        let h = &self.map.star_heads[head];
        let valid = Self::decode_raw(&h.valid, "valid", frame)? != 0;
        let num_stars = Self::decode_raw(&h.num_stars, "num_stars", frame)?.clamp(0, 255) as u8;
        let tov_signal = &h.time_of_validity.signal;
        let raw_tov = Self::decode_raw(tov_signal, "time_of_validity", frame)?;
        let tov_units = tov_signal.factor * raw_tov as f64 + tov_signal.offset;
        let to_si = h.time_of_validity.to_si;
        let raw_tov = self.unwrap_time(tov_units, to_si);
        let tov = self.place_star_time(head, raw_tov)?;
        let measurement = StarMeasurement {
            head,
            tov,
            q_inertial_to_sensor: UnitQuaternion::from_quaternion(q),
            valid,
            num_stars,
        };
        self.queue(Ok(SensorEvent::Star(measurement)));
        Ok(())
    }
}

/// One star-tracker clock supervision per head, at `period_s`.
fn star_clocks(heads: usize, period_s: f64, limits: &AssemblyLimits) -> Vec<StarClock> {
    vec![StarClock::new(period_s, limits.star_clock_step_tolerance_s); heads]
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
            self.star_head("ST", counter, wxyz, micros)
        }

        /// The five frames of one head's measurement (`prefix` ST, ST2, ST3).
        fn star_head(
            &self,
            prefix: &str,
            counter: u8,
            wxyz: [f64; 4],
            micros: u32,
        ) -> Vec<CanFrame> {
            let mut frames: Vec<CanFrame> = ["W", "X", "Y", "Z"]
                .iter()
                .zip(wxyz)
                .map(|(axis, v)| {
                    self.frame(
                        &format!("{prefix}_Quaternion_{axis}"),
                        counter,
                        &[(&format!("{prefix}_Quat{axis}"), v)],
                    )
                })
                .collect();
            frames.push(self.frame(
                &format!("{prefix}_Time"),
                counter,
                &[
                    (&format!("{prefix}_Valid"), 1.0),
                    (&format!("{prefix}_NumStars"), 12.0),
                    (&format!("{prefix}_TimeOfValidity"), f64::from(micros)),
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
        frames.iter().map(|f| step(a, f)).collect()
    }

    /// One frame: its own rejection, else the last thing it released.
    fn step(a: &mut SensorAssembler, f: &CanFrame) -> Result<Option<SensorEvent>, SensorError> {
        a.handle_frame(f)?;
        let mut last = Ok(None);
        while let Some(released) = a.poll_sample() {
            last = released.map(Some);
        }
        last
    }

    /// Every IMU sample the frames released, in order.
    fn released_samples(a: &mut SensorAssembler, frames: &[CanFrame]) -> Vec<ImuSample> {
        let mut samples = Vec::new();
        for f in frames {
            let _ = a.handle_frame(f);
            while let Some(released) = a.poll_sample() {
                if let Ok(SensorEvent::Imu(s)) = released {
                    samples.push(s);
                }
            }
        }
        samples
    }

    /// The frames of samples `from..to` (counter = index mod 16).
    fn samples(bus: &Bus, from: u16, to: u16) -> Vec<CanFrame> {
        samples_of(bus, from, to, [1.0, 2.0, 3.0])
    }

    fn samples_of(bus: &Bus, from: u16, to: u16, arcsec: [f64; 3]) -> Vec<CanFrame> {
        (from..to)
            .flat_map(|i| bus.imu((i % 16) as u8, i, arcsec))
            .collect()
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
        feed(&mut a, &bus.imu(14, 65534, [0.0; 3]));
        // Samples 65535, 0 and 1 never come; the reorder buffer gives each
        // up once a sample more than 8 places later is in (1 by 10).
        let released = released_samples(&mut a, &samples_of(&bus, 2, 11, [0.0; 3]));
        let sample = released[0];
        assert_eq!(sample.seq, 65534 + 4);
        assert_eq!(a.counters().imu_samples_missing, 3);
        assert_abs_diff_eq!(sample.tov, 1.0 + 4.0 * T_Q, epsilon = 1e-12);
    }

    #[test]
    fn rejects_a_corrupted_frame_and_keeps_going() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 10, 1_000_000)).unwrap();
        let [xy, z] = bus.imu(10, 10, [1.0, 2.0, 3.0]);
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
        // The Z frame waits in the reorder buffer for an XY frame.
        assert!(matches!(results[1], Ok(None)));
        assert_eq!(a.counters().rejected(RejectReason::Crc), 1);
        // Its partner never comes: once 9 later samples are in, sample 10
        // goes on as half a sample (x and y missing), then the others.
        let released = released_samples(&mut a, &samples(&bus, 11, 20));
        let seqs: Vec<u64> = released.iter().map(|s| s.seq).collect();
        assert_eq!(seqs, (10..20).collect::<Vec<u64>>());
        assert_eq!(released[0].missing, MissingAxes::Xy);
        assert_abs_diff_eq!(released[0].dtheta_g.z, 3.0 * ARCSEC, epsilon = 1e-15);
        assert!(released[1..].iter().all(|s| s.missing == MissingAxes::None));
        assert_eq!(a.counters().imu_half_samples, 1);
        assert_eq!(a.counters().imu_samples_missing, 0);
        assert_eq!(a.counters().rejected(RejectReason::Unpaired), 0);
    }

    #[test]
    fn samples_shuffled_within_the_reorder_depth_come_out_in_order() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 0, 1_000_000)).unwrap();
        let mut frames = samples(&bus, 0, 40);
        // Whole samples 8 places late, and the frames of others swapped.
        frames[4..22].rotate_left(2);
        frames.swap(30, 31);
        frames.swap(50, 53);
        let released = released_samples(&mut a, &frames);
        let seqs: Vec<u64> = released.iter().map(|s| s.seq).collect();
        assert_eq!(seqs, (0..40).collect::<Vec<u64>>());
        assert!(released.iter().all(|s| s.missing == MissingAxes::None));
        assert_abs_diff_eq!(released[39].tov, 1.0 + 39.0 * T_Q, epsilon = 1e-12);
        assert_eq!(a.counters().rejected_total(), 0);
        assert_eq!(a.counters().imu_samples_missing, 0);
    }

    #[test]
    fn a_sample_later_than_the_depth_is_refused_and_its_place_counted_missing() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 0, 1_000_000)).unwrap();
        let mut frames = samples(&bus, 0, 30);
        // Sample 2 (frames 4, 5) arrives after sample 12: 10 places late.
        let late: Vec<CanFrame> = frames.drain(4..6).collect();
        frames.splice(24..24, late);
        let released = released_samples(&mut a, &frames);
        assert_eq!(released.len(), 29);
        assert!(released.iter().all(|s| s.seq != 2));
        assert_eq!(a.counters().imu_samples_missing, 1);
        assert_eq!(a.counters().rejected(RejectReason::Duplicate), 1);
    }

    #[test]
    fn a_lone_xy_frame_is_released_as_half_a_sample_and_a_whole_loss_is_a_gap() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 0, 1_000_000)).unwrap();
        let mut frames = samples(&bus, 0, 30);
        // Sample 5 loses its Z frame (11), sample 9 both frames (18, 19).
        frames.drain(18..20);
        frames.remove(11);
        let released = released_samples(&mut a, &frames);
        let seqs: Vec<u64> = released.iter().map(|s| s.seq).collect();
        let expected: Vec<u64> = (0..30).filter(|&i| i != 9).collect();
        assert_eq!(seqs, expected);
        let half = released[5];
        assert_eq!(half.missing, MissingAxes::Z);
        assert_abs_diff_eq!(half.dtheta_g.y, 2.0 * ARCSEC, epsilon = 1e-15);
        assert!(half.dtheta_g.z.is_nan());
        assert_abs_diff_eq!(half.tov, 1.0 + 5.0 * T_Q, epsilon = 1e-12);
        assert_eq!(a.counters().imu_half_samples, 1);
        assert_eq!(a.counters().imu_samples_missing, 1);
    }

    #[test]
    fn a_repeated_frame_is_a_duplicate_with_the_reorder_buffer_too() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 0, 1_000_000)).unwrap();
        let mut frames = samples(&bus, 0, 12);
        // Z of sample 3 twice, once right away and once 3 samples later.
        frames.insert(8, frames[7]);
        frames.insert(15, frames[7]);
        let released = released_samples(&mut a, &frames);
        assert_eq!(released.len(), 12);
        assert_eq!(a.counters().rejected(RejectReason::Duplicate), 2);
        assert_eq!(a.counters().imu_samples_missing, 0);
    }

    #[test]
    fn with_depth_zero_a_missing_sample_is_given_up_by_the_next_one() {
        let bus = Bus::new();
        let map = SensorMapping::default()
            .resolve(&bus.db, "ads.dbc")
            .unwrap();
        let limits = AssemblyLimits {
            reorder_depth: 0,
            ..AssemblyLimits::default()
        };
        let mut a = SensorAssembler::with_limits(map, T_Q, limits);
        a.handle_frame(&bus.imu_time(0, 0, 1_000_000)).unwrap();
        let mut frames = samples(&bus, 0, 6);
        frames.drain(4..6);
        let results = feed(&mut a, &frames);
        // Sample 3 is released by its own Z frame, sample 2 counted missing.
        let Ok(Some(SensorEvent::Imu(s))) = results[5] else {
            panic!("expected a sample, got {results:?}");
        };
        assert_eq!(s.seq, 3);
        assert_eq!(a.counters().imu_samples_missing, 1);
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
    fn each_head_has_its_own_messages_and_sequence() {
        let bus = Bus::new();
        let map = SensorMapping::default()
            .resolve_heads(&bus.db, "ads.dbc", 2)
            .unwrap();
        let mut a = SensorAssembler::new(map, T_Q);
        let half = std::f64::consts::FRAC_1_SQRT_2;
        let first = feed(&mut a, &bus.star(3, [1.0, 0.0, 0.0, 0.0], 1_000_000));
        let second = feed(
            &mut a,
            &bus.star_head("ST2", 0, [half, 0.0, half, 0.0], 1_500_000),
        );
        let (Ok(Some(SensorEvent::Star(m1))), Ok(Some(SensorEvent::Star(m2)))) =
            (first[4], second[4])
        else {
            panic!("expected two measurements, got {first:?} {second:?}");
        };
        assert_eq!((m1.head, m2.head), (0, 1));
        assert_abs_diff_eq!(m2.q_inertial_to_sensor.j, half, epsilon = 1e-8);
        assert_abs_diff_eq!(m2.tov - m1.tov, 0.5, epsilon = 1e-9);
        // Head 2's counter 0 after head 1's 3 is no gap: separate sequences.
        assert_eq!(a.counters().star_measurements_missing, 0);
        // One head configured: head 2's frames are not read.
        let mut one = assembler(&bus);
        let ignored = feed(
            &mut one,
            &bus.star_head("ST2", 1, [1.0, 0.0, 0.0, 0.0], 2_000_000),
        );
        assert!(ignored.iter().all(|r| matches!(r, Ok(None))));
        assert_eq!(one.counters().frames_ignored, 5);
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
        let released = released_samples(&mut a, &samples_of(&bus, 11, 21, [0.0; 3]));
        // Sample 10 goes on as half a sample once 9 later ones are in.
        assert_eq!(released[0].seq, 10);
        assert_eq!(released[0].missing, MissingAxes::Z);
        let s = released[1];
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
    fn a_clock_step_is_counted_and_absorbed_the_core_time_going_on() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 100, 100_000_000)).unwrap();
        feed(&mut a, &bus.imu(0, 100, [0.0; 3]));
        // The vehicle clock steps back 60 s between two IMU_Time frames.
        a.handle_frame(&bus.imu_time(1, 101, 40_007_813)).unwrap();
        assert_eq!(a.counters().events.get(AssemblyEvent::ClockStepBack), 1);
        // The samples go on on the core's time, contiguous (was: 40 s).
        let s = sample(&feed(&mut a, &bus.imu(1, 101, [0.0; 3])));
        assert_abs_diff_eq!(s.tov, 100.0 + T_Q, epsilon = 1e-9);
        let s = sample(&feed(&mut a, &bus.imu(2, 102, [0.0; 3])));
        assert_abs_diff_eq!(s.tov, 100.0 + 2.0 * T_Q, epsilon = 1e-9);
        // Stamped back on the vehicle clock of each instant.
        assert_abs_diff_eq!(a.vehicle_time(s.tov), 40.007_813 + T_Q, epsilon = 1e-9);
        assert_abs_diff_eq!(a.vehicle_time(100.0), 100.0, epsilon = 1e-9);
        // And forward again, back onto the first clock.
        a.handle_frame(&bus.imu_time(2, 102, 100_015_625)).unwrap();
        assert_eq!(a.counters().events.get(AssemblyEvent::ClockStepForward), 1);
        assert_eq!(a.counters().clock_steps(), 2);
        let s = sample(&feed(&mut a, &bus.imu(3, 103, [0.0; 3])));
        assert_abs_diff_eq!(s.tov, 100.0 + 3.0 * T_Q, epsilon = 1e-6);
        assert_abs_diff_eq!(a.vehicle_time(s.tov), s.tov, epsilon = 1e-9);
    }

    #[test]
    fn a_clock_step_after_an_imu_restart_is_not_absorbed() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        a.handle_frame(&bus.imu_time(0, 40_000, 100_000_000))
            .unwrap();
        feed(&mut a, &bus.imu(0, 40_000, [0.0; 3]));
        // The IMU restarts and its first IMU_Time is 60 s back: how long it
        // was away its count cannot say, so the new time is taken as it is.
        feed(&mut a, &bus.imu(1, 10_001, [0.0; 3]));
        a.handle_frame(&bus.imu_time(1, 10_001, 40_007_813))
            .unwrap();
        assert_eq!(a.counters().events.get(AssemblyEvent::ImuRestart), 1);
        assert_eq!(a.counters().events.get(AssemblyEvent::ClockStepBack), 1);
        let s = sample(&feed(&mut a, &bus.imu(2, 10_002, [0.0; 3])));
        assert_abs_diff_eq!(s.tov, 40.007_813 + T_Q, epsilon = 1e-9);
        assert_abs_diff_eq!(a.vehicle_time(s.tov), s.tov, epsilon = 1e-9);
    }

    #[test]
    fn star_times_follow_a_vehicle_step_onto_the_core_time() {
        let bus = Bus::new();
        let mut a = assembler(&bus);
        let q = [1.0, 0.0, 0.0, 0.0];
        let mut star_tovs = Vec::new();
        // 12 s of IMU at 1/128 s, an IMU_Time every 16 samples, a star
        // measurement each second (valid 0.1 s before it arrives); the
        // vehicle clock steps forward 60 s at 6 s.
        for i in 0..(12 * 128u32) {
            let t = 1.0 + f64::from(i) * T_Q;
            let step_us = if t >= 7.0 { 60_000_000 } else { 0 };
            let index = i as u16;
            if i % 16 == 0 {
                let micros = (t * 1e6).round() as u32 + step_us;
                a.handle_frame(&bus.imu_time((i / 16 % 16) as u8, index, micros))
                    .unwrap();
            }
            for f in bus.imu((i % 16) as u8, index, [0.0; 3]) {
                let _ = step(&mut a, &f);
            }
            if i % 128 == 13 {
                let k = i / 128;
                let valid = 1.0 + f64::from(k);
                let shown = if valid >= 7.0 { 60_000_000 } else { 0 };
                let micros = (valid * 1e6).round() as u32 + shown;
                for f in bus.star((k % 16) as u8, q, micros) {
                    if let Ok(Some(SensorEvent::Star(m))) = step(&mut a, &f) {
                        star_tovs.push(m.tov);
                    }
                }
            }
        }
        // Every measurement on the core's time: 1, 2, ... 12 s.
        assert_eq!(star_tovs.len(), 12);
        for (k, tov) in star_tovs.iter().enumerate() {
            assert_abs_diff_eq!(*tov, 1.0 + k as f64, epsilon = 1e-6);
        }
        assert_eq!(a.counters().clock_steps(), 1);
        assert_eq!(a.counters().rejected_total(), 0);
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
