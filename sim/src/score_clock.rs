//! From an output's time of validity back to the run time of the truth
//! when the vehicle clock stepped (`[[faults.clock_step]]`).
//!
//! The gateway stamps each output with a time on the IMU's time base. After
//! an IMU clock step of `step_s` at run time `at_s`, that base is `step_s`
//! off the truth: an output valid at vehicle run time v is the estimate of
//! the true instant v − step_s. Scoring it against truth(v) instead would
//! charge the estimator with the whole motion of the vehicle over the step
//! (148,065″ RMS for a 60-s step back on quick.toml).
//!
//! After a step back the same vehicle times occur twice, so v alone does not
//! say which segment of the clock an output belongs to; the order of the
//! outputs does (the log's timestamps do not: replay stamps outputs with
//! vehicle time, which stepped too). The estimator's outputs go forward in
//! true time. Each candidate t = v − offset_k must lie in its own segment
//! [at_k, at_k+1); of those, the first at or after the previous output's
//! true time is taken (the earliest, for the first output).

use crate::faults::{ClockStep, Sensor};

/// The IMU clock's segments: from `start_s` (run time) on, vehicle time =
/// run time + `offset_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClockSegments {
    /// Sorted by start; the first starts at −∞ with offset 0.
    segments: Vec<(f64, f64)>,
    /// True run time of the previous output (s).
    previous_s: f64,
}

impl ClockSegments {
    /// The segments the IMU clock steps of a scenario make (steps that name
    /// only the star tracker do not move output times).
    pub fn from_steps(steps: &[ClockStep]) -> ClockSegments {
        let mut imu: Vec<&ClockStep> = steps
            .iter()
            .filter(|s| s.sensors.contains(&Sensor::Imu))
            .collect();
        imu.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let mut segments = vec![(f64::NEG_INFINITY, 0.0)];
        let mut offset = 0.0;
        for step in imu {
            offset += step.step_s;
            segments.push((step.at_s, offset));
        }
        ClockSegments {
            segments,
            previous_s: f64::NEG_INFINITY,
        }
    }

    /// Whether the IMU clock stepped at all.
    pub fn has_steps(&self) -> bool {
        self.segments.len() > 1
    }

    /// The true run time of the next output, valid at vehicle run time
    /// `vehicle_run_s`.
    pub fn true_run_time(&mut self, vehicle_run_s: f64) -> f64 {
        if !self.has_steps() {
            return vehicle_run_s;
        }
        let candidate = |k: usize| vehicle_run_s - self.segments[k].1;
        let in_segment = |k: usize| {
            let t = candidate(k);
            let end = self.segments.get(k + 1).map_or(f64::INFINITY, |s| s.0);
            t >= self.segments[k].0 && t < end
        };
        let not_before = self.previous_s - OUTPUT_ORDER_SLACK_S;
        let earliest = |ks: &mut dyn Iterator<Item = usize>| {
            ks.min_by(|&a, &b| candidate(a).total_cmp(&candidate(b)))
        };
        let segments = 0..self.segments.len();
        let k = earliest(
            &mut segments
                .clone()
                .filter(|&k| in_segment(k) && candidate(k) >= not_before),
        )
        .or_else(|| earliest(&mut segments.clone().filter(|&k| in_segment(k))))
        .unwrap_or(0);
        let t = candidate(k);
        self.previous_s = t;
        t
    }
}

/// Outputs go forward in true time; this much back is rounding (s).
const OUTPUT_ORDER_SLACK_S: f64 = 1e-3;

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values: no arithmetic on them
mod tests {
    use super::*;

    fn step(at_s: f64, step_s: f64, sensors: Vec<Sensor>) -> ClockStep {
        ClockStep {
            at_s,
            step_s,
            sensors,
        }
    }

    #[test]
    fn without_imu_steps_the_vehicle_time_is_the_run_time() {
        let mut c = ClockSegments::from_steps(&[step(10.0, -5.0, vec![Sensor::StarTracker])]);
        assert_eq!(c.true_run_time(20.0), 20.0);
    }

    #[test]
    fn a_step_back_is_resolved_by_the_order_of_the_outputs() {
        let mut c = ClockSegments::from_steps(&[step(60.0, -60.0, vec![Sensor::Imu])]);
        assert_eq!(c.true_run_time(0.5), 0.5);
        assert_eq!(c.true_run_time(59.5), 59.5);
        // The same vehicle times after the step are 60 s later.
        assert_eq!(c.true_run_time(0.5), 60.5);
        assert_eq!(c.true_run_time(0.625), 60.625);
    }

    #[test]
    fn a_step_forward_and_a_small_step_back() {
        let mut c = ClockSegments::from_steps(&[
            step(30.0, 100.0, vec![Sensor::Imu, Sensor::StarTracker]),
            step(50.0, -0.5, vec![Sensor::Imu]),
        ]);
        let mut at = |vehicle: f64, truth: f64| {
            let t = c.true_run_time(vehicle);
            assert!((t - truth).abs() < 1e-9, "{vehicle} -> {t}, not {truth}");
        };
        at(29.0, 29.0);
        at(131.0, 31.0);
        // Vehicle 149.7: 49.7 before the second step, or 50.2 after it.
        at(149.7, 49.7);
        at(149.9, 49.9);
        at(149.7, 50.2);
    }
}
