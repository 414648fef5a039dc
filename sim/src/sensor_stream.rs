//! The run's sensor frames in bus order, produced lazily (an 1800-s run has
//! about half a million frames; `generate` and `emulate` consume the same
//! iterator, so the log and the live bus carry identical frames).
//!
//! Per IMU sample n (valid at vehicle time start + n·T_q): the exact
//! increment from [`crate::imu_model`], plus white noise (stream 2),
//! quantised with carry to the DBC LSB; frames IMU_Increment_XY,
//! IMU_Increment_Z, and every `time_message_every` samples IMU_Time for
//! that sample (whose time of validity is a whole µs). Per star-tracker
//! measurement: [`crate::star_tracker_model`] (streams 3 and 4), five
//! frames; heads 2 and 3 (if the scenario has them) their own five frames
//! (ST2_*, ST3_*) from their own streams. Rolling counters are kept per group
//! type (IMU sample, IMU_Time, each star-tracker head), each starting at 0. Times of validity on the bus are the
//! vehicle µs modulo 2³², so a run can cross the counter wrap.
//!
//! Faults (the scenario's `[faults]`, [`crate::faults`]) act here: sensor
//! faults per sample or measurement after its clean values are drawn, bus
//! faults on the scheduled frames, so the clean random streams are drawn
//! identically with and without faults.

use std::collections::VecDeque;

use ads_gateway::can::dbc::Database;
use rand_chacha::ChaCha20Rng;

use crate::bus_schedule::{BusFrame, BusScheduler};
use crate::error::SimError;
use crate::faults::bus_faults::BusFaults;
use crate::faults::sensor_faults::{apply_outlier, offset_sample_index, SensorFaults};
use crate::faults::Hits;
use crate::frames::{ImuFrameData, SensorEncoder, StarEncoder, StarFrameData};
use crate::imu_model::{increment_noise_arcsec, IncrementQuantizer};
use crate::simulation::{
    rng_stream, Simulation, STREAM_IMU_NOISE, STREAM_STAR_NOISE, STREAM_STAR_TIMING,
};
use crate::star_tracker_model::head_streams;
use crate::units::{rad_to_arcsec, US_PER_S, VEHICLE_COUNTER_MODULUS_US};

/// Counts of what the stream produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StreamStats {
    pub imu_samples: u64,
    pub imu_time_frames: u64,
    pub star_measurements: u64,
    pub star_invalid: u64,
    pub frames: u64,
}

struct PendingGroup {
    release_us: u64,
    frames: Vec<ads_gateway::can::frame::CanFrame>,
}

/// Iterator over the bus frames of a run.
pub struct SensorStream<'a> {
    sim: &'a Simulation,
    encoder: SensorEncoder,
    quantizer: IncrementQuantizer,
    raw_limit: i64,
    imu_noise: ChaCha20Rng,
    star_noise: ChaCha20Rng,
    star_timing: ChaCha20Rng,
    epoch_us: u64,
    next_sample: u64,
    sample_count: u64,
    next_star: u64,
    star_count: u64,
    pending_imu: Option<PendingGroup>,
    pending_star: Option<PendingGroup>,
    counters: [u8; 3],
    bus: BusScheduler,
    queue: VecDeque<BusFrame>,
    scratch: Vec<BusFrame>,
    stats: StreamStats,
    failed: bool,
    sensor_faults: SensorFaults,
    bus_faults: BusFaults,
    clean_done: bool,
    /// Heads 2 and 3 (head 1 is the fields above).
    other_heads: Vec<HeadStream>,
}

/// The stream state of one more star-tracker head: its own messages,
/// random streams, rolling counter and pending group; no faults.
struct HeadStream {
    encoder: StarEncoder,
    noise: ChaCha20Rng,
    timing: ChaCha20Rng,
    next: u64,
    count: u64,
    pending: Option<PendingGroup>,
    counter: u8,
}

impl std::fmt::Debug for SensorStream<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SensorStream")
            .field("next_sample", &self.next_sample)
            .field("next_star", &self.next_star)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

const IMU_COUNTER: usize = 0;
const IMU_TIME_COUNTER: usize = 1;
const STAR_COUNTER: usize = 2;

fn seconds_to_us(s: f64) -> u64 {
    (s * US_PER_S).round().max(0.0) as u64
}

/// Vehicle µs as the bus's 32-bit counter shows it.
pub fn wrap_vehicle_us(us: u64) -> u32 {
    (us % VEHICLE_COUNTER_MODULUS_US) as u32
}

impl<'a> SensorStream<'a> {
    pub fn new(sim: &'a Simulation, db: &Database) -> Result<Self, SimError> {
        let encoder = SensorEncoder::new(db)?;
        let scenario = sim.scenario();
        let quantizer =
            IncrementQuantizer::new(encoder.increment_lsb_arcsec(), scenario.imu.quantize);
        let raw_limit = encoder.increment_raw_limit();
        let seed = sim.seed();
        Ok(Self {
            sim,
            quantizer,
            raw_limit,
            encoder,
            imu_noise: rng_stream(seed, STREAM_IMU_NOISE),
            star_noise: rng_stream(seed, STREAM_STAR_NOISE),
            star_timing: rng_stream(seed, STREAM_STAR_TIMING),
            epoch_us: scenario.time.bus_epoch_unix_s * 1_000_000,
            next_sample: 1,
            sample_count: sim.imu_sample_count(),
            next_star: 0,
            star_count: sim.star_tracker.count(sim.duration()),
            pending_imu: None,
            pending_star: None,
            counters: [0; 3],
            bus: BusScheduler::new(scenario.time.frame_spacing_us),
            queue: VecDeque::with_capacity(8),
            scratch: Vec::with_capacity(8),
            stats: StreamStats::default(),
            failed: false,
            sensor_faults: SensorFaults::new(&scenario.faults, seed),
            bus_faults: BusFaults::new(
                &scenario.faults,
                seed,
                scenario.time.bus_epoch_unix_s * 1_000_000 + sim.vehicle_start_us(),
                db,
            ),
            clean_done: false,
            other_heads: sim
                .other_star_heads
                .iter()
                .enumerate()
                .map(|(i, model)| {
                    let (noise, timing) = head_streams(i + 1);
                    Ok(HeadStream {
                        encoder: StarEncoder::new(db, i + 1)?,
                        noise: rng_stream(seed, noise),
                        timing: rng_stream(seed, timing),
                        next: 0,
                        count: model.count(sim.duration()),
                        pending: None,
                        counter: 0,
                    })
                })
                .collect::<Result<Vec<_>, SimError>>()?,
        })
    }

    pub fn stats(&self) -> StreamStats {
        self.stats
    }

    /// What each fault hit so far (flat fault order, see [`crate::faults`]).
    pub fn fault_hits(&self) -> Vec<Hits> {
        let mut hits = self.sensor_faults.hits.clone();
        for (h, b) in hits.iter_mut().zip(&self.bus_faults.hits) {
            h.merge(b);
        }
        hits
    }

    /// (IMU samples produced, total) for progress reports.
    pub fn progress(&self) -> (u64, u64) {
        (self.next_sample - 1, self.sample_count)
    }

    fn next_counter(&mut self, which: usize) -> u8 {
        let value = self.counters[which];
        self.counters[which] = (value + 1) & 0x0F;
        value
    }

    fn imu_group(&mut self, n: u64) -> Result<PendingGroup, SimError> {
        let sim = self.sim;
        let scenario = sim.scenario();
        let t_run = sim.imu.sample_time(n);
        let exact = sim.imu.exact_increment(&sim.trajectory, &sim.bias, n);
        let noise = increment_noise_arcsec(&sim.imu, &mut self.imu_noise);
        let increment = [0, 1, 2].map(|k| rad_to_arcsec(exact[k]) + noise[k]);
        let mut raw = self.quantizer.quantize(increment);
        let faults = self.sensor_faults.imu_sample(t_run);
        if faults.reset_counters {
            self.counters[IMU_COUNTER] = 0;
            self.counters[IMU_TIME_COUNTER] = 0;
        }
        let lsb = self.encoder.increment_lsb_arcsec();
        for k in 0..3 {
            raw[k] += (faults.spike_arcsec[k] / lsb).round() as i64;
        }
        if let Some(k) = (0..3).find(|&k| raw[k].abs() > self.raw_limit) {
            return Err(SimError::OutOfRange {
                what: "IMU increment",
                t_run_s: t_run,
                reason: format!(
                    "axis {k}: {:.3} arcsec per sample exceeds the DBC range (rate too high for T_q)",
                    increment[k]
                ),
            });
        }
        let sample_index = offset_sample_index(
            scenario
                .imu
                .first_sample_index
                .wrapping_add(((n - 1) % 65536) as u16),
            faults.sample_index_offset,
        );
        let release = sim.vehicle_start_us() + seconds_to_us(t_run + scenario.imu.latency_s);
        self.stats.imu_samples += 1;
        if faults.dropped {
            return Ok(PendingGroup {
                release_us: self.epoch_us + release,
                frames: Vec::new(),
            });
        }
        let counter = self.next_counter(IMU_COUNTER);
        let data = ImuFrameData {
            raw,
            sample_index,
            status: faults.status,
        };
        let mut frames = self.encoder.imu_sample(&data, counter)?.to_vec();
        let tov_vehicle_us = (sim.vehicle_start_us() + seconds_to_us(t_run))
            .saturating_add_signed(faults.tov_step_us);
        if n.is_multiple_of(u64::from(scenario.imu.time_message_every)) {
            let counter = self.next_counter(IMU_TIME_COUNTER);
            frames.push(self.encoder.imu_time(
                sample_index,
                wrap_vehicle_us(tov_vehicle_us),
                counter,
            )?);
            self.stats.imu_time_frames += 1;
        }
        Ok(PendingGroup {
            release_us: self.epoch_us + release,
            frames,
        })
    }

    fn star_group(&mut self, k: u64) -> Result<PendingGroup, SimError> {
        let sim = self.sim;
        let m = sim.star_tracker.measure(
            k,
            &sim.trajectory,
            sim.vehicle_start_us(),
            &mut self.star_noise,
            &mut self.star_timing,
        );
        let release = m.tov_vehicle_us + seconds_to_us(sim.scenario().star_tracker.latency_s);
        self.stats.star_measurements += 1;
        let faults = self.sensor_faults.star(m.t_run);
        if faults.reset_counter {
            self.counters[STAR_COUNTER] = 0;
        }
        if faults.dropped {
            return Ok(PendingGroup {
                release_us: self.epoch_us + release,
                frames: Vec::new(),
            });
        }
        let valid = m.valid && !faults.lost_lock;
        let q_measured = match (valid, faults.outlier_rad) {
            (false, _) => nalgebra::UnitQuaternion::identity(),
            (true, Some(e)) => apply_outlier(&m.q_measured, &e),
            (true, None) => m.q_measured,
        };
        let q = q_measured.into_inner();
        let counter = self.next_counter(STAR_COUNTER);
        let data = StarFrameData {
            q_wxyz: [q.w, q.i, q.j, q.k],
            valid,
            num_stars: if valid { m.num_stars } else { 0 },
            tov_us: wrap_vehicle_us(m.tov_vehicle_us.saturating_add_signed(faults.tov_step_us)),
        };
        let frames = self.encoder.star(&data, counter)?.to_vec();
        if !valid {
            self.stats.star_invalid += 1;
        }
        Ok(PendingGroup {
            release_us: self.epoch_us + release,
            frames,
        })
    }

    /// Measurement `k` of head `index + 2` (`other_heads[index]`).
    fn other_head_group(&mut self, index: usize, k: u64) -> Result<PendingGroup, SimError> {
        let sim = self.sim;
        let head = &mut self.other_heads[index];
        let m = sim.other_star_heads[index].measure(
            k,
            &sim.trajectory,
            sim.vehicle_start_us(),
            &mut head.noise,
            &mut head.timing,
        );
        let release = m.tov_vehicle_us + seconds_to_us(sim.scenario().star_tracker.latency_s);
        self.stats.star_measurements += 1;
        let q = m.q_measured.into_inner();
        let counter = head.counter;
        head.counter = (counter + 1) & 0x0F;
        let data = StarFrameData {
            q_wxyz: [q.w, q.i, q.j, q.k],
            valid: m.valid,
            num_stars: m.num_stars,
            tov_us: wrap_vehicle_us(m.tov_vehicle_us),
        };
        let frames = head.encoder.star(&data, counter)?.to_vec();
        if !m.valid {
            self.stats.star_invalid += 1;
        }
        Ok(PendingGroup {
            release_us: self.epoch_us + release,
            frames,
        })
    }

    fn refill_pending(&mut self) -> Result<(), SimError> {
        if self.pending_imu.is_none() && self.next_sample <= self.sample_count {
            let n = self.next_sample;
            self.next_sample += 1;
            self.pending_imu = Some(self.imu_group(n)?);
        }
        if self.pending_star.is_none() && self.next_star < self.star_count {
            let k = self.next_star;
            self.next_star += 1;
            self.pending_star = Some(self.star_group(k)?);
        }
        for index in 0..self.other_heads.len() {
            let head = &self.other_heads[index];
            if head.pending.is_none() && head.next < head.count {
                let k = head.next;
                self.other_heads[index].next += 1;
                self.other_heads[index].pending = Some(self.other_head_group(index, k)?);
            }
        }
        Ok(())
    }

    /// Put the earliest pending group on the bus (on a tie: IMU first, then
    /// the heads in order).
    fn schedule_next_group(&mut self) -> Result<bool, SimError> {
        self.refill_pending()?;
        let take_imu = match (&self.pending_imu, &self.pending_star) {
            (Some(i), Some(s)) => i.release_us <= s.release_us,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => false,
        };
        let earliest_first = match (&self.pending_imu, &self.pending_star) {
            (Some(_), _) if take_imu => self.pending_imu.as_ref(),
            (_, Some(_)) => self.pending_star.as_ref(),
            _ => None,
        }
        .map(|g| g.release_us);
        // A later head goes first only when strictly earlier.
        let other = self
            .other_heads
            .iter()
            .enumerate()
            .filter_map(|(i, h)| h.pending.as_ref().map(|g| (i, g.release_us)))
            .min_by_key(|&(i, release)| (release, i))
            .filter(|&(_, release)| earliest_first.is_none_or(|first| release < first));
        let group = match (other, earliest_first) {
            (Some((i, _)), _) => self.other_heads[i].pending.take(),
            (None, Some(_)) if take_imu => self.pending_imu.take(),
            (None, Some(_)) => self.pending_star.take(),
            (None, None) => return Ok(false),
        };
        if let Some(group) = group.filter(|g| !g.frames.is_empty()) {
            self.scratch.clear();
            self.bus
                .place(group.release_us, &group.frames, &mut self.scratch);
            self.queue.extend(self.scratch.drain(..));
        }
        Ok(true)
    }
}

impl SensorStream<'_> {
    /// The next scheduled frame before bus faults.
    fn next_clean(&mut self) -> Option<Result<BusFrame, SimError>> {
        while self.queue.is_empty() {
            match self.schedule_next_group() {
                Ok(true) => {}
                Ok(false) => return None,
                Err(e) => return Some(Err(e)),
            }
        }
        self.queue.pop_front().map(Ok)
    }
}

impl Iterator for SensorStream<'_> {
    type Item = Result<BusFrame, SimError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if self.failed {
                return None;
            }
            if let Some(frame) = self.bus_faults.pop() {
                self.stats.frames += 1;
                return Some(Ok(frame));
            }
            if self.clean_done {
                return None;
            }
            match self.next_clean() {
                Some(Ok(frame)) => self.bus_faults.push(frame),
                Some(Err(e)) => {
                    self.failed = true;
                    return Some(Err(e));
                }
                None => {
                    self.clean_done = true;
                    self.bus_faults.finish();
                }
            }
        }
    }
}
