//! Where the inputs cannot support an attitude estimate: the spans of run
//! time in which no estimator could give one, read from the sensor frames
//! actually on the bus (sensors.log, faults included), so that "outputs
//! kept" is measured against what the inputs allowed, not against a clean
//! run.
//!
//! An IMU sample is *usable* when its IMU_Increment_XY and IMU_Increment_Z
//! frames both arrived with a correct E2E CRC (paired by E2E counter within
//! [`PAIRING_WINDOW_S`]) and IMU_Status is ok (0) or degraded (1);
//! saturated (2) and failed (3) samples carry no usable rate. A star fix
//! is usable when ST_Time (ST_Valid = 1) and the four ST_Quaternion frames
//! arrived with a correct CRC and one counter. Outliers count as usable:
//! they are CRC-valid and only the estimator can tell them.
//!
//! Between two usable IMU samples further apart than the gateway bridges
//! (`imu.max_bridged_gap_samples` + 1 periods, half a period of slack),
//! the attitude is lost: the rotation in the gap is unknown. It is known
//! again at the first usable star fix after the gap. The span
//! [last sample before the gap, that star fix] is *uncovered*: outputs
//! valid in it are not expected. Everything else (lost or corrupt frames
//! the gateway can bridge, star-tracker dropouts with the IMU running,
//! restarts, clock steps) leaves the inputs able to support an estimate.
//!
//! Times are run times of arrival (log time − bus epoch − vehicle start),
//! IMU samples moved back by the IMU latency to their time of validity:
//! the bus times, which clock steps do not move.

use std::path::Path;

use ads_gateway::can::candump::LogReader;
use ads_gateway::can::dbc::{Database, Signal};
use ads_gateway::can::e2e;
use ads_gateway::can::frame::CanFrame;
use serde::Serialize;

use crate::error::SimError;
use crate::frames::SealedMessage;
use crate::truth_files::TruthJson;

/// Two frames of one sample or measurement (same E2E counter) arrive
/// within this of each other (s); the 4-bit counter repeats every 16
/// samples (125 ms at 128 Hz), so the pairing is unambiguous.
pub const PAIRING_WINDOW_S: f64 = 0.05;

/// A span of run time (s) in which the inputs support no estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Uncovered {
    pub start_s: f64,
    pub end_s: f64,
}

/// The usable inputs of a run, as run times (s).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UsableInputs {
    /// Times of validity of usable IMU samples (unsorted).
    pub imu_s: Vec<f64>,
    /// Arrival times of usable star fixes (unsorted).
    pub star_s: Vec<f64>,
}

/// The uncovered spans, merged and in time order: every gap between usable
/// IMU samples longer than `max_gap_s`, from the sample before it to the
/// first usable star fix at or after the sample that ends it (the run's
/// end, `end_s`, if none comes).
pub fn uncovered_spans(inputs: &UsableInputs, max_gap_s: f64, end_s: f64) -> Vec<Uncovered> {
    let mut imu = inputs.imu_s.clone();
    imu.sort_by(f64::total_cmp);
    let mut stars = inputs.star_s.clone();
    stars.sort_by(f64::total_cmp);
    let mut spans: Vec<Uncovered> = Vec::new();
    for pair in imu.windows(2) {
        let (before, after) = (pair[0], pair[1]);
        if after - before <= max_gap_s {
            continue;
        }
        let fix = stars.partition_point(|&t| t < after);
        let end = stars.get(fix).copied().unwrap_or(end_s).max(after);
        match spans.last_mut() {
            Some(last) if before <= last.end_s => last.end_s = last.end_s.max(end),
            _ => spans.push(Uncovered {
                start_s: before,
                end_s: end,
            }),
        }
    }
    spans
}

/// Is `t` inside one of `spans` (closed ends)?
pub fn is_uncovered(spans: &[Uncovered], t: f64) -> bool {
    spans.iter().any(|s| t >= s.start_s && t <= s.end_s)
}

/// Outputs wanted for "outputs ≥ 99 % of expected wherever the inputs allow
/// an estimate".
pub const OUTPUTS_KEPT_BAR: f64 = 0.99;

/// The faulted run's outputs against the clean run's, where the inputs
/// allowed an estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OutputsKept {
    /// Clean outputs valid outside the uncovered spans.
    pub expected: u64,
    /// Of them, those with a faulted output within half an output period.
    pub kept: u64,
    /// Clean outputs left out because the inputs allowed no estimate.
    pub uncovered: u64,
    /// kept / expected (None when nothing was expected).
    pub fraction: Option<f64>,
    pub bar: f64,
    /// fraction ≥ bar.
    pub enough: bool,
}

/// Counts [`OutputsKept`]: `clean_s` and `faulted_s` are the times of
/// validity (true run time) of the two runs' outputs.
pub fn outputs_kept(
    clean_s: &[f64],
    faulted_s: &[f64],
    spans: &[Uncovered],
    output_period_s: f64,
) -> OutputsKept {
    let mut faulted = faulted_s.to_vec();
    faulted.sort_by(f64::total_cmp);
    let half = 0.5 * output_period_s;
    let (mut expected, mut kept, mut uncovered) = (0u64, 0u64, 0u64);
    for &t in clean_s {
        if is_uncovered(spans, t) {
            uncovered += 1;
            continue;
        }
        expected += 1;
        let i = faulted.partition_point(|&f| f < t - half);
        if faulted.get(i).is_some_and(|&f| f <= t + half) {
            kept += 1;
        }
    }
    let fraction = (expected > 0).then(|| kept as f64 / expected as f64);
    OutputsKept {
        expected,
        kept,
        uncovered,
        fraction,
        bar: OUTPUTS_KEPT_BAR,
        enough: fraction.is_some_and(|f| f >= OUTPUTS_KEPT_BAR),
    }
}

/// A frame's message, CRC and counter, found once.
struct Sealed {
    id: ads_gateway::CanId,
    crc: Signal,
    counter: Signal,
}

impl Sealed {
    fn new(db: &Database, name: &str) -> Result<Self, SimError> {
        let m = SealedMessage::new(db, name)?;
        Ok(Self {
            id: m.message().id,
            crc: m.crc().clone(),
            counter: m.counter().clone(),
        })
    }

    /// The counter of a frame of this message with a correct CRC.
    fn counter_of(&self, frame: &CanFrame) -> Option<i64> {
        if frame.id() != self.id || e2e::check(frame, &self.crc).is_err() {
            return None;
        }
        self.counter.decode_raw(frame.data()).ok()
    }
}

/// Frames of one kind that passed the CRC: (run time of arrival, counter).
type Arrivals = Vec<(f64, i64)>;

/// Is there a frame with `counter` in `arrivals` (sorted by time) within
/// [`PAIRING_WINDOW_S`] of `t`?
fn paired(arrivals: &Arrivals, t: f64, counter: i64) -> bool {
    let from = arrivals.partition_point(|&(a, _)| a < t - PAIRING_WINDOW_S);
    arrivals[from..]
        .iter()
        .take_while(|&&(a, _)| a <= t + PAIRING_WINDOW_S)
        .any(|&(_, c)| c == counter)
}

/// Reads the usable inputs from a sensors log (sensors.log of `generate`).
pub fn usable_inputs(log_path: &Path, json: &TruthJson) -> Result<UsableInputs, SimError> {
    let db = Database::builtin_ads();
    let xy = Sealed::new(&db, "IMU_Increment_XY")?;
    let z = Sealed::new(&db, "IMU_Increment_Z")?;
    let status = SealedMessage::new(&db, "IMU_Increment_Z")?.signal("IMU_Status")?;
    let quaternions = [
        "ST_Quaternion_W",
        "ST_Quaternion_X",
        "ST_Quaternion_Y",
        "ST_Quaternion_Z",
    ]
    .map(|name| Sealed::new(&db, name));
    let quaternions = {
        let mut v = Vec::with_capacity(4);
        for q in quaternions {
            v.push(q?);
        }
        v
    };
    let st_time = Sealed::new(&db, "ST_Time")?;
    let st_valid = SealedMessage::new(&db, "ST_Time")?.signal("ST_Valid")?;

    let zero_us = (json.bus_epoch_unix_s as f64 * 1e6) as i128 + i128::from(json.vehicle_start_us);
    let reader = LogReader::open(log_path)
        .map_err(|e| SimError::io(format!("opening {}", log_path.display()), e))?;
    let mut xy_arrivals: Arrivals = Vec::new();
    let mut z_usable: Arrivals = Vec::new();
    let mut quaternion_arrivals: Vec<Arrivals> = vec![Vec::new(); 4];
    let mut fixes: Arrivals = Vec::new();
    for item in reader {
        let Ok(record) = item else { continue };
        let t = &record.time;
        let log_us = i128::from(t.secs) * 1_000_000 + i128::from(t.nanos / 1000);
        let run_s = (log_us - zero_us) as f64 / 1e6;
        let frame = &record.frame;
        if let Some(c) = xy.counter_of(frame) {
            xy_arrivals.push((run_s, c));
        } else if let Some(c) = z.counter_of(frame) {
            if matches!(status.decode_raw(frame.data()), Ok(0 | 1)) {
                z_usable.push((run_s, c));
            }
        } else if let Some(c) = st_time.counter_of(frame) {
            if st_valid.decode_raw(frame.data()) == Ok(1) {
                fixes.push((run_s, c));
            }
        } else if let Some(k) = quaternions.iter().position(|q| q.id == frame.id()) {
            if let Some(c) = quaternions[k].counter_of(frame) {
                quaternion_arrivals[k].push((run_s, c));
            }
        }
    }
    for arrivals in [&mut xy_arrivals]
        .into_iter()
        .chain(quaternion_arrivals.iter_mut())
    {
        arrivals.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    Ok(UsableInputs {
        imu_s: z_usable
            .iter()
            .filter(|&&(t, c)| paired(&xy_arrivals, t, c))
            .map(|&(t, _)| t - json.imu_latency_s)
            .collect(),
        star_s: fixes
            .iter()
            .filter(|&&(t, c)| quaternion_arrivals.iter().all(|q| paired(q, t, c)))
            .map(|&(t, _)| t)
            .collect(),
    })
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    fn grid(from: f64, to: f64, step: f64) -> Vec<f64> {
        let n = ((to - from) / step).round() as usize;
        (0..=n).map(|k| from + k as f64 * step).collect()
    }

    #[test]
    fn a_bridgeable_gap_leaves_everything_covered() {
        let mut imu = grid(0.0, 1.0, 0.125);
        imu.remove(3); // one missing sample: 0.25 s apart
        let inputs = UsableInputs {
            imu_s: imu,
            star_s: vec![0.5],
        };
        assert!(uncovered_spans(&inputs, 0.3, 1.0).is_empty());
    }

    #[test]
    fn a_long_gap_is_uncovered_until_the_next_star_fix_after_it() {
        // Samples every 0.125 s with nothing in (2, 3); stars at 1 Hz + 0.3.
        let mut imu = grid(0.0, 2.0, 0.125);
        imu.extend(grid(3.0, 6.0, 0.125));
        let inputs = UsableInputs {
            imu_s: imu,
            star_s: grid(0.3, 5.3, 1.0),
        };
        let spans = uncovered_spans(&inputs, 0.3, 6.0);
        // The fix at 2.3 s came during the gap: no use; the next is 3.3 s.
        assert_eq!(
            spans,
            [Uncovered {
                start_s: 2.0,
                end_s: 3.3
            }]
        );
        assert!(is_uncovered(&spans, 2.5) && is_uncovered(&spans, 3.3));
        assert!(!is_uncovered(&spans, 1.9) && !is_uncovered(&spans, 3.4));
    }

    #[test]
    fn gaps_before_one_fix_merge_and_no_fix_means_the_run_end() {
        let inputs = UsableInputs {
            imu_s: vec![0.0, 1.0, 1.1, 2.0, 2.1],
            star_s: vec![2.05],
        };
        assert_eq!(
            uncovered_spans(&inputs, 0.3, 9.0),
            [Uncovered {
                start_s: 0.0,
                end_s: 2.05
            }]
        );
        let no_star = UsableInputs {
            imu_s: vec![0.0, 1.0],
            star_s: vec![],
        };
        assert_eq!(
            uncovered_spans(&no_star, 0.3, 9.0),
            [Uncovered {
                start_s: 0.0,
                end_s: 9.0
            }]
        );
    }

    #[test]
    fn outputs_are_kept_where_the_clean_run_had_one_outside_uncovered_spans() {
        let clean = grid(0.0, 9.875, 0.125); // 80 outputs
                                             // The faulted run lost 1 s (8 outputs) to an uncovered span and
                                             // 2 more outputs elsewhere; its times are off by 1 µs.
        let faulted: Vec<f64> = clean
            .iter()
            .filter(|&&t| !(2.0..3.0).contains(&t) && t != 5.0 && t != 6.0)
            .map(|t| t + 1e-6)
            .collect();
        let spans = [Uncovered {
            start_s: 2.0,
            end_s: 2.875,
        }];
        let k = outputs_kept(&clean, &faulted, &spans, 0.125);
        assert_eq!((k.expected, k.kept, k.uncovered), (72, 70, 8));
        assert!(!k.enough);
        let all = outputs_kept(&clean, &clean, &[], 0.125);
        assert_eq!((all.expected, all.kept, all.fraction), (80, 80, Some(1.0)));
        assert!(all.enough);
        assert_eq!(outputs_kept(&[], &clean, &[], 0.125).fraction, None);
    }

    #[test]
    fn pairing_needs_the_same_counter_close_in_time() {
        let arrivals: Arrivals = vec![(1.0, 3), (1.01, 4), (1.2, 3)];
        assert!(paired(&arrivals, 1.02, 3));
        assert!(paired(&arrivals, 1.02, 4));
        assert!(!paired(&arrivals, 1.02, 5));
        assert!(!paired(&arrivals, 1.1, 3));
    }
}
