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
//! frames. Rolling counters are kept per group type (IMU sample, IMU_Time,
//! star tracker), each starting at 0. Times of validity on the bus are the
//! vehicle µs modulo 2³², so a run can cross the counter wrap.

use std::collections::VecDeque;

use ads_gateway::can::dbc::Database;
use rand_chacha::ChaCha20Rng;

use crate::bus_schedule::{BusFrame, BusScheduler};
use crate::error::SimError;
use crate::frames::{ImuFrameData, SensorEncoder, StarFrameData};
use crate::imu_model::{increment_noise_arcsec, IncrementQuantizer};
use crate::simulation::{
    rng_stream, Simulation, STREAM_IMU_NOISE, STREAM_STAR_NOISE, STREAM_STAR_TIMING,
};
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
        })
    }

    pub fn stats(&self) -> StreamStats {
        self.stats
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
        let raw = self.quantizer.quantize(increment);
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
        let sample_index = scenario
            .imu
            .first_sample_index
            .wrapping_add(((n - 1) % 65536) as u16);
        let counter = self.next_counter(IMU_COUNTER);
        let data = ImuFrameData {
            raw,
            sample_index,
            status: 0,
        };
        let mut frames = self.encoder.imu_sample(&data, counter)?.to_vec();
        let tov_vehicle_us = sim.vehicle_start_us() + seconds_to_us(t_run);
        if n.is_multiple_of(u64::from(scenario.imu.time_message_every)) {
            let counter = self.next_counter(IMU_TIME_COUNTER);
            frames.push(self.encoder.imu_time(
                sample_index,
                wrap_vehicle_us(tov_vehicle_us),
                counter,
            )?);
            self.stats.imu_time_frames += 1;
        }
        self.stats.imu_samples += 1;
        let release = sim.vehicle_start_us() + seconds_to_us(t_run + scenario.imu.latency_s);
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
        let q = m.q_measured.into_inner();
        let counter = self.next_counter(STAR_COUNTER);
        let data = StarFrameData {
            q_wxyz: [q.w, q.i, q.j, q.k],
            valid: m.valid,
            num_stars: m.num_stars,
            tov_us: wrap_vehicle_us(m.tov_vehicle_us),
        };
        let frames = self.encoder.star(&data, counter)?.to_vec();
        self.stats.star_measurements += 1;
        if !m.valid {
            self.stats.star_invalid += 1;
        }
        let release = m.tov_vehicle_us + seconds_to_us(sim.scenario().star_tracker.latency_s);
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
        Ok(())
    }

    /// Put the earliest pending group on the bus (IMU first on a tie).
    fn schedule_next_group(&mut self) -> Result<bool, SimError> {
        self.refill_pending()?;
        let take_imu = match (&self.pending_imu, &self.pending_star) {
            (Some(i), Some(s)) => i.release_us <= s.release_us,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => return Ok(false),
        };
        let group = if take_imu {
            self.pending_imu.take()
        } else {
            self.pending_star.take()
        };
        if let Some(group) = group {
            self.scratch.clear();
            self.bus
                .place(group.release_us, &group.frames, &mut self.scratch);
            self.queue.extend(self.scratch.drain(..));
        }
        Ok(true)
    }
}

impl Iterator for SensorStream<'_> {
    type Item = Result<BusFrame, SimError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        if self.queue.is_empty() {
            match self.schedule_next_group() {
                Ok(true) => {}
                Ok(false) => return None,
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
        let frame = self.queue.pop_front()?;
        self.stats.frames += 1;
        Some(Ok(frame))
    }
}
