//! Fault injection: sensor and bus faults laid over a clean run.
//!
//! - [`config`]: the `[faults]` section and its range checks;
//! - [`sensor_faults`]: faults in what a sensor measures or sends (IMU
//!   spikes, gaps and status, star-tracker outliers, dropouts and loss of
//!   lock, sensor restarts, vehicle clock steps), applied per sample or
//!   measurement inside [`crate::sensor_stream`];
//! - [`bus_faults`]: faults of the bus itself (frame loss, CRC corruption,
//!   duplicates, reordering, silence, error frames), applied to the
//!   scheduled frames.
//!
//! Determinism: fault number i (in the order of [`FaultsConfig`]'s lists)
//! draws from its own ChaCha stream [`FAULT_STREAM_BASE`] + i of the run's
//! seed, and only when it applies, so the clean streams (noise, timing)
//! are drawn exactly as without faults and the truth is unchanged.
//! Every fault is listed in truth.json ([`InjectedFault`]) with its window
//! and what it hit.

pub mod bus_faults;
pub mod config;
pub mod sensor_faults;

use rand_chacha::ChaCha20Rng;
use serde::{Deserialize, Serialize};

pub use config::FaultsConfig;

use crate::simulation::rng_stream;

/// Random stream of fault 0; fault i uses this + i.
pub const FAULT_STREAM_BASE: u64 = 64;

/// The generator of fault number `index`.
pub fn fault_rng(seed: u64, index: usize) -> ChaCha20Rng {
    rng_stream(seed, FAULT_STREAM_BASE + index as u64)
}

/// One fault as listed in truth.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InjectedFault {
    /// The `[faults]` list it comes from (frame_loss, imu_spike, …).
    pub class: String,
    /// Its position in that list.
    pub index: usize,
    /// The configured window (run time, s); single events have end = start.
    pub start_s: f64,
    pub end_s: f64,
    /// The fault's parameters in words.
    pub description: String,
    /// What it hit (frames, samples or measurements; restarts and clock
    /// steps count 1 when they took effect).
    pub hits: u64,
    /// Run time of the first and last thing it hit (s).
    pub first_hit_s: Option<f64>,
    pub last_hit_s: Option<f64>,
}

impl InjectedFault {
    /// The time the fault is over: the later of its window end and its last hit.
    pub fn effective_end_s(&self) -> f64 {
        self.last_hit_s.map_or(self.end_s, |t| t.max(self.end_s))
    }

    /// The time it began: its first hit, or its window start.
    pub fn effective_start_s(&self) -> f64 {
        self.first_hit_s
            .map_or(self.start_s, |t| t.min(self.start_s))
    }
}

/// Hit bookkeeping of one fault.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Hits {
    pub count: u64,
    pub first_s: Option<f64>,
    pub last_s: Option<f64>,
}

impl Hits {
    /// One more hit at run time `t_run` (hits may come out of time order:
    /// the stream prepares the next IMU and star-tracker groups together).
    pub fn record(&mut self, t_run: f64) {
        self.count += 1;
        self.first_s = Some(self.first_s.map_or(t_run, |f| f.min(t_run)));
        self.last_s = Some(self.last_s.map_or(t_run, |l| l.max(t_run)));
    }

    pub fn merge(&mut self, other: &Hits) {
        self.count += other.count;
        self.first_s = match (self.first_s, other.first_s) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        self.last_s = match (self.last_s, other.last_s) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
    }
}

fn span_text(start: f64, end: f64) -> String {
    format!("{start} s to {end} s")
}

fn messages_text(messages: &[String]) -> String {
    if messages.is_empty() {
        "every sensor message".to_string()
    } else {
        messages.join(", ")
    }
}

fn value_text(f: &config::ValueFault, what: &str) -> String {
    let direction = f
        .axis
        .map_or("a random direction".to_string(), |a| format!("{a:?}"));
    match f.end_s {
        None => format!(
            "one {what} of {} arcsec about {direction}, first at or after {} s",
            f.size_arcsec, f.start_s
        ),
        Some(end) => format!(
            "{what}s of {} arcsec about {direction}, rate {}, {}",
            f.size_arcsec,
            f.rate,
            span_text(f.start_s, end)
        ),
    }
}

/// The faults in flat order (fault number i), with their descriptions.
pub fn describe(faults: &FaultsConfig) -> Vec<InjectedFault> {
    let mut out = Vec::with_capacity(faults.count());
    let mut push = |class: &str, index: usize, start: f64, end: f64, description: String| {
        out.push(InjectedFault {
            class: class.to_string(),
            index,
            start_s: start,
            end_s: end,
            description,
            hits: 0,
            first_hit_s: None,
            last_hit_s: None,
        });
    };
    let spans = |push: &mut dyn FnMut(&str, usize, f64, f64, String),
                 class: &str,
                 list: &[config::Span],
                 what: &str| {
        for (i, s) in list.iter().enumerate() {
            push(
                class,
                i,
                s.start_s,
                s.end_s,
                format!("{what}, {}", span_text(s.start_s, s.end_s)),
            );
        }
    };
    for (class, list, verb) in [
        ("frame_loss", &faults.frame_loss, "lost"),
        ("crc_corruption", &faults.crc_corruption, "with a bad CRC"),
        ("duplicate", &faults.duplicate, "duplicated"),
    ] {
        for (i, f) in list.iter().enumerate() {
            push(
                class,
                i,
                f.start_s,
                f.end_s,
                format!(
                    "{} % of frames {verb} ({}), {}",
                    f.rate * 100.0,
                    messages_text(&f.messages),
                    span_text(f.start_s, f.end_s)
                ),
            );
        }
    }
    for (i, f) in faults.reorder.iter().enumerate() {
        push(
            "reorder",
            i,
            f.start_s,
            f.end_s,
            format!(
                "frames shuffled in windows of {} ({}), {}",
                f.window,
                messages_text(&f.messages),
                span_text(f.start_s, f.end_s)
            ),
        );
    }
    spans(
        &mut push,
        "bus_silence",
        &faults.bus_silence,
        "nothing on the bus",
    );
    for (i, f) in faults.error_frames.iter().enumerate() {
        push(
            "error_frames",
            i,
            f.start_s,
            f.end_s,
            format!(
                "{} error frames per second, {}",
                f.rate_hz,
                span_text(f.start_s, f.end_s)
            ),
        );
    }
    for (i, f) in faults.imu_spike.iter().enumerate() {
        let end = f.end_s.unwrap_or(f.start_s);
        push("imu_spike", i, f.start_s, end, value_text(f, "IMU spike"));
    }
    spans(&mut push, "imu_gap", &faults.imu_gap, "no IMU samples");
    for (i, f) in faults.imu_status.iter().enumerate() {
        push(
            "imu_status",
            i,
            f.start_s,
            f.end_s,
            format!(
                "IMU_Status {:?} ({}), {}",
                f.status,
                f.status.raw(),
                span_text(f.start_s, f.end_s)
            ),
        );
    }
    for (i, f) in faults.star_outlier.iter().enumerate() {
        let end = f.end_s.unwrap_or(f.start_s);
        push(
            "star_outlier",
            i,
            f.start_s,
            end,
            value_text(f, "star-tracker outlier"),
        );
    }
    spans(
        &mut push,
        "star_dropout",
        &faults.star_dropout,
        "no star-tracker measurements",
    );
    spans(
        &mut push,
        "star_loss_of_lock",
        &faults.star_loss_of_lock,
        "star tracker reports no solution (ST_Valid = 0)",
    );
    for (i, f) in faults.sensor_restart.iter().enumerate() {
        push(
            "sensor_restart",
            i,
            f.at_s,
            f.at_s,
            format!(
                "{:?} restarts at {} s: counters from 0, sample index {:+}",
                f.sensor, f.at_s, f.sample_index_step
            ),
        );
    }
    for (i, f) in faults.clock_step.iter().enumerate() {
        push(
            "clock_step",
            i,
            f.at_s,
            f.at_s,
            format!(
                "vehicle clock steps by {:+} s at {} s ({:?})",
                f.step_s, f.at_s, f.sensors
            ),
        );
    }
    out
}

/// Flat fault numbers: where each list starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultIndex {
    pub frame_loss: usize,
    pub crc_corruption: usize,
    pub duplicate: usize,
    pub reorder: usize,
    pub bus_silence: usize,
    pub error_frames: usize,
    pub imu_spike: usize,
    pub imu_gap: usize,
    pub imu_status: usize,
    pub star_outlier: usize,
    pub star_dropout: usize,
    pub star_loss_of_lock: usize,
    pub sensor_restart: usize,
    pub clock_step: usize,
    pub total: usize,
}

impl FaultIndex {
    /// Same order as [`describe`].
    pub fn new(f: &FaultsConfig) -> Self {
        let mut next = 0;
        let mut take = |n: usize| {
            let start = next;
            next += n;
            start
        };
        Self {
            frame_loss: take(f.frame_loss.len()),
            crc_corruption: take(f.crc_corruption.len()),
            duplicate: take(f.duplicate.len()),
            reorder: take(f.reorder.len()),
            bus_silence: take(f.bus_silence.len()),
            error_frames: take(f.error_frames.len()),
            imu_spike: take(f.imu_spike.len()),
            imu_gap: take(f.imu_gap.len()),
            imu_status: take(f.imu_status.len()),
            star_outlier: take(f.star_outlier.len()),
            star_dropout: take(f.star_dropout.len()),
            star_loss_of_lock: take(f.star_loss_of_lock.len()),
            sensor_restart: take(f.sensor_restart.len()),
            clock_step: take(f.clock_step.len()),
            total: next,
        }
    }
}

/// `describe` with the hits filled in.
pub fn injected(faults: &FaultsConfig, hits: &[Hits]) -> Vec<InjectedFault> {
    let mut list = describe(faults);
    for (fault, h) in list.iter_mut().zip(hits) {
        fault.hits = h.count;
        fault.first_hit_s = h.first_s;
        fault.last_hit_s = h.last_s;
    }
    list
}

/// Is `t` in [start, end)?
pub fn within(t: f64, start: f64, end: f64) -> bool {
    t >= start && t < end
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn flat_order_matches_the_description_order() {
        let text = r#"
[[faults.frame_loss]]
start_s = 1
end_s = 2
rate = 0.1
[[faults.imu_gap]]
start_s = 3
end_s = 4
[[faults.clock_step]]
at_s = 5
step_s = 1
"#;
        let f = FaultsConfig::parse_file(text, std::path::Path::new("f.toml")).unwrap_or_default();
        let index = FaultIndex::new(&f);
        let list = describe(&f);
        assert_eq!(index.total, 3);
        assert_eq!(list[index.frame_loss].class, "frame_loss");
        assert_eq!(list[index.imu_gap].class, "imu_gap");
        assert_eq!(list[index.clock_step].class, "clock_step");
    }
}
