//! Vehicle clock steps (`[[faults.clock_step]]`) undone for scoring: after a
//! step of s seconds at run time a, every time of validity the IMU puts on
//! the bus is s later than the truth, so the gateway's outputs (stamped on
//! the IMU's time base) and the replay's output log times are too. The
//! score compares each output with the truth at the instant it really
//! describes, t_true = t_clock − S, where S is the sum of the steps in
//! effect at t_true.
//!
//! A clock time can be on more than one branch (after a step back by s, the
//! clock shows the last s seconds again), so the branch is chosen by
//! continuity, as a reader of a time series would: among the candidates
//! consistent with their branch, the earliest one not before the previous
//! output's true time (outputs run forward in time); if none, the one
//! nearest it. This assumes the outputs are stamped on the sensors' clock
//! as it read at the instant each describes, and needs steps longer than an
//! output period. The gateway does just that: its core runs on a time base
//! the step does not move, and each output leaves stamped on the vehicle
//! clock of its own instant (`src/gateway/sensors/core_time.rs`): an output
//! valid before the step, though sent after the gateway saw it (outputs
//! leave a fixed delay after their time of validity), carries the old
//! clock's time, one valid after it the new clock's.

use crate::faults::config::{ClockStep, Sensor};
use crate::units::US_PER_S;

/// How far an output may seem to go back in true time and still be read as
/// following the previous one (s): a little more than one output period.
const BACKWARD_SLACK_S: f64 = 0.2;

/// The IMU's clock steps of a run, as branches of constant offset.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ClockMap {
    /// (run time the branch starts, clock − truth on it (s)), in time order;
    /// the first branch starts at −∞ with offset 0.
    branches: Vec<(f64, f64)>,
    previous_true_s: Option<f64>,
}

impl ClockMap {
    /// The map of the IMU's steps among `steps` (the time base of the outputs).
    pub fn new(steps: &[ClockStep]) -> Self {
        let mut imu: Vec<&ClockStep> = steps
            .iter()
            .filter(|c| c.sensors.contains(&Sensor::Imu))
            .collect();
        imu.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let mut branches = vec![(f64::NEG_INFINITY, 0.0)];
        let mut offset = 0.0;
        for c in imu {
            offset += c.step_s;
            branches.push((c.at_s, offset));
        }
        Self {
            branches,
            previous_true_s: None,
        }
    }

    /// No step at all: true time = clock time.
    pub fn is_identity(&self) -> bool {
        self.branches.len() == 1
    }

    /// [`Self::true_time`] for a time of validity on the vehicle time base
    /// (µs), a run that starts at `start_us`.
    pub fn true_tov_us(&mut self, tov_us: u64, start_us: u64) -> u64 {
        let start = i128::from(start_us);
        let clock_s = (i128::from(tov_us) - start) as f64 / US_PER_S;
        let true_s = self.true_time(clock_s);
        (start + (true_s * US_PER_S).round() as i128).max(0) as u64
    }

    /// The true run time of the next output stamped at run time `clock_s` on
    /// the stepped clock (outputs fed in log order).
    pub fn true_time(&mut self, clock_s: f64) -> f64 {
        if self.is_identity() {
            return clock_s;
        }
        // The true times this clock time can mean: one per branch whose span
        // holds it (an iterator, no allocation per output).
        let branches = &self.branches;
        let consistent = || {
            branches
                .iter()
                .enumerate()
                .filter_map(move |(k, &(start, offset))| {
                    let t = clock_s - offset;
                    let end = branches.get(k + 1).map_or(f64::INFINITY, |b| b.0);
                    (t >= start && t < end).then_some(t)
                })
        };
        let t = match self.previous_true_s {
            None => consistent().next().unwrap_or(clock_s),
            Some(previous) => {
                let forward = consistent()
                    .filter(|&t| t >= previous - BACKWARD_SLACK_S)
                    .reduce(f64::min);
                let all = branches.iter().map(|&(_, offset)| clock_s - offset);
                forward.unwrap_or_else(|| {
                    all.min_by(|a, b| (a - previous).abs().total_cmp(&(b - previous).abs()))
                        .unwrap_or(clock_s)
                })
            }
        };
        self.previous_true_s = Some(t);
        t
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    fn step(at_s: f64, step_s: f64) -> ClockStep {
        ClockStep {
            at_s,
            step_s,
            sensors: vec![Sensor::Imu, Sensor::StarTracker],
        }
    }

    #[test]
    fn no_step_is_the_identity() {
        let mut map = ClockMap::new(&[]);
        assert!(map.is_identity());
        assert_eq!(map.true_time(12.5), 12.5);
    }

    #[test]
    fn a_step_back_is_undone_on_the_new_clock() {
        // Back 60 s at 60 s: the clock shows 0.125 s at true 60.125 s.
        let mut new_clock = ClockMap::new(&[step(60.0, -60.0)]);
        assert_eq!(new_clock.true_time(59.875), 59.875);
        assert_eq!(new_clock.true_time(0.125), 60.125);
        // Forty seconds without outputs, then the clock reads 40 s: still
        // after the step (true 100 s), not the first pass over 40 s.
        assert_eq!(new_clock.true_time(40.0), 100.0);
    }

    #[test]
    fn outputs_every_period_across_a_step_meet_their_true_times() {
        // As the gateway stamps them: the clock of each output's instant.
        for step_s in [-60.0, -100.0, 60.0] {
            let mut map = ClockMap::new(&[step(60.0, step_s)]);
            for k in 0..24 {
                let t = 58.5 + f64::from(k) * 0.125;
                let clock = if t >= 60.0 { t + step_s } else { t };
                assert_eq!(map.true_time(clock), t, "step {step_s} s, t = {t} s");
            }
        }
    }

    #[test]
    fn steps_forward_and_back_add_up() {
        let mut map = ClockMap::new(&[step(100.0, -1.0), step(50.0, 1.0)]);
        assert_eq!(map.true_time(49.875), 49.875);
        assert_eq!(map.true_time(51.125), 50.125);
        assert_eq!(map.true_time(100.875), 99.875);
        // After both steps the offset is 0 again.
        assert_eq!(map.true_time(100.125), 100.125);
    }

    #[test]
    fn a_star_tracker_only_step_leaves_the_outputs_alone() {
        let mut map = ClockMap::new(&[ClockStep {
            at_s: 10.0,
            step_s: 5.0,
            sensors: vec![Sensor::StarTracker],
        }]);
        assert!(map.is_identity());
        assert_eq!(map.true_time(20.0), 20.0);
    }
}
