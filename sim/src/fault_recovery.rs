//! What each injected fault did to the outputs, and how long the estimator
//! took to recover, measured point by point against the clean run of the
//! same scenario and seed (`ads-sim score --clean-series FILE`).
//!
//! The bar at an output valid at t is
//!   bar(t) = max(2 × RMS_clean(t), |δφ_clean(t)|),
//! RMS_clean(t) = the RMS of the clean run's |δφ| over its outputs valid in
//! [t − W/2, t + W/2] ([`CLEAN_WINDOW_S`] = 10 s): "2× the clean run's RMS"
//! over the same stretch of the maneuver plan, so a slew flown on the IMU
//! alone is held to the clean error of that slew, not to the error of a
//! hold. |δφ_clean(t)| (the clean output nearest t, within half an output
//! period) is there because both runs see the same sensor noise: an
//! output no worse than the clean run at the same instant is back, even on
//! the rare sample where the clean run itself is over 2× its RMS.
//!
//! Per fault (truth.json `faults`, its window widened to its first and last
//! hit): the outputs valid during it, the worst |δφ| during it and up to
//! the next fault, the outputs during it over the bar, and the
//! re-convergence time — from the fault's end to the first output after
//! the last one over the bar before the next fault (or the end of the
//! scored window), 0 if none was over, None if no output followed the last
//! excursion or none came after the fault's end (a fault that lasts to the
//! end of the run has no re-convergence to measure). Its bar
//! ([`reconvergence_bar_s`]): 10 s, 30 s after a clock step or a sensor
//! restart (issue 9); it is met only when the run went on for at least the
//! bar after the fault (`watched_s`).

use serde::Serialize;

use crate::faults::InjectedFault;

/// Width of the clean run's RMS window around each output (s).
pub const CLEAN_WINDOW_S: f64 = 10.0;
/// The faulted output is back when under this many times the clean RMS.
pub const CLEAN_RMS_FACTOR: f64 = 2.0;

/// One output's attitude error, as the recovery measure needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSample {
    pub t_run: f64,
    /// |δφ| (arcsec).
    pub attitude_norm_arcsec: f64,
}

/// The seconds allowed from a fault's end to re-convergence.
pub fn reconvergence_bar_s(class: &str) -> f64 {
    match class {
        "clock_step" | "sensor_restart" => 30.0,
        _ => 10.0,
    }
}

/// The clean run's errors, in time order, with the bar they set.
#[derive(Debug, Clone, PartialEq)]
pub struct CleanReference {
    samples: Vec<ErrorSample>,
    /// Half an output period (s): how near a clean output must be to count
    /// as "the same instant".
    same_instant_s: f64,
}

impl CleanReference {
    pub fn new(mut samples: Vec<ErrorSample>, output_period_s: f64) -> Self {
        samples.sort_by(|a, b| a.t_run.total_cmp(&b.t_run));
        Self {
            samples,
            same_instant_s: 0.5 * output_period_s,
        }
    }

    pub fn samples(&self) -> &[ErrorSample] {
        &self.samples
    }

    fn between(&self, from: f64, to: f64) -> &[ErrorSample] {
        let a = self.samples.partition_point(|s| s.t_run < from);
        let b = self.samples.partition_point(|s| s.t_run <= to);
        &self.samples[a..b.max(a)]
    }

    /// RMS of |δφ| over the clean outputs valid in [from, to] (arcsec).
    pub fn rms(&self, from: f64, to: f64) -> Option<f64> {
        let s = self.between(from, to);
        (!s.is_empty()).then(|| {
            (s.iter()
                .map(|e| e.attitude_norm_arcsec * e.attitude_norm_arcsec)
                .sum::<f64>()
                / s.len() as f64)
                .sqrt()
        })
    }

    /// The bar at `t` (arcsec); None where the clean run has no output in
    /// the window (nothing to compare with).
    pub fn bar(&self, t: f64) -> Option<f64> {
        let half = 0.5 * CLEAN_WINDOW_S;
        let rms = self.rms(t - half, t + half)?;
        let same_instant = self
            .between(t - self.same_instant_s, t + self.same_instant_s)
            .iter()
            .min_by(|a, b| (a.t_run - t).abs().total_cmp(&(b.t_run - t).abs()))
            .map_or(0.0, |e| e.attitude_norm_arcsec);
        Some((CLEAN_RMS_FACTOR * rms).max(same_instant))
    }

    /// Is the faulted output `s` over the bar? (Not where there is no bar.)
    pub fn is_over(&self, s: &ErrorSample) -> bool {
        s.attitude_norm_arcsec.is_nan()
            || self
                .bar(s.t_run)
                .is_some_and(|b| s.attitude_norm_arcsec > b)
    }
}

/// The effect of one fault.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultEffect {
    pub class: String,
    pub index: usize,
    pub description: String,
    pub hits: u64,
    /// The fault as measured: first hit (or window start) to last hit (or window end).
    pub start_s: f64,
    pub end_s: f64,
    /// Outputs valid in [start_s, end_s].
    pub outputs_during: u64,
    /// Of them, over the bar (with a clean reference).
    pub outputs_over_bar_during: Option<u64>,
    /// Largest |δφ| among them (arcsec).
    pub worst_attitude_error_during_arcsec: Option<f64>,
    /// Largest |δφ| from start_s to the next fault (arcsec).
    pub worst_attitude_error_after_arcsec: Option<f64>,
    /// Outputs from end_s to the next fault.
    pub outputs_after: u64,
    /// The clean run's RMS |δφ| over the [`CLEAN_WINDOW_S`] after end_s
    /// (arcsec): the level the faulted run must come back to (2× it).
    pub clean_rms_after_arcsec: Option<f64>,
    /// Seconds from end_s until every output is under the bar up to the
    /// next fault (0 if none was over from start_s on); None if it never
    /// came back (or no output followed), or without a clean reference.
    pub reconvergence_s: Option<f64>,
    /// The bar on reconvergence_s (s).
    pub reconvergence_bar_s: f64,
    /// reconvergence_s ≤ reconvergence_bar_s and watched_s ≥ it (false
    /// without a clean reference).
    pub reconverged_in_time: bool,
    /// How long after end_s the outputs were watched: horizon_s − end_s (s).
    pub watched_s: f64,
    /// Where the watch after the fault ends: the next fault's start or the
    /// end of the scored window (s).
    pub horizon_s: f64,
}

/// Seconds from the fault's `end` to the first sample after its last
/// excursion (the last sample in [start, horizon) over the bar), from which
/// every sample up to `horizon` is under it: 0 if no sample from `start` on
/// was over; None if no sample follows the last excursion, or none comes
/// after `end`.
pub fn reconvergence_time(
    samples: &[ErrorSample],
    clean: &CleanReference,
    start: f64,
    end: f64,
    horizon: f64,
) -> Option<f64> {
    let mut after: Vec<&ErrorSample> = samples
        .iter()
        .filter(|s| s.t_run >= start && s.t_run < horizon)
        .collect();
    after.sort_by(|a, b| a.t_run.total_cmp(&b.t_run));
    if !after.iter().any(|s| s.t_run > end) {
        return None;
    }
    let last_bad = after.iter().rposition(|s| clean.is_over(s));
    match last_bad {
        None => Some(0.0),
        Some(i) => after.get(i + 1).map(|s| (s.t_run - end).max(0.0)),
    }
}

/// The effect of every fault (samples in time order or not).
pub fn fault_effects(
    faults: &[InjectedFault],
    samples: &[ErrorSample],
    clean: Option<&CleanReference>,
    scored_until_s: f64,
) -> Vec<FaultEffect> {
    faults
        .iter()
        .map(|f| {
            let start = f.effective_start_s();
            let end = f.effective_end_s();
            let horizon = faults
                .iter()
                .map(InjectedFault::effective_start_s)
                .filter(|&s| s > end)
                .fold(scored_until_s, f64::min);
            let during: Vec<&ErrorSample> = samples
                .iter()
                .filter(|s| s.t_run >= start && s.t_run <= end)
                .collect();
            let after: Vec<f64> = samples
                .iter()
                .filter(|s| s.t_run >= start && s.t_run < horizon)
                .map(|s| s.attitude_norm_arcsec)
                .collect();
            let max = |v: &mut dyn Iterator<Item = f64>| v.reduce(f64::max);
            let bar_s = reconvergence_bar_s(&f.class);
            let reconvergence =
                clean.and_then(|c| reconvergence_time(samples, c, start, end, horizon));
            FaultEffect {
                class: f.class.clone(),
                index: f.index,
                description: f.description.clone(),
                hits: f.hits,
                start_s: start,
                end_s: end,
                outputs_during: during.len() as u64,
                outputs_over_bar_during: clean
                    .map(|c| during.iter().filter(|s| c.is_over(s)).count() as u64),
                worst_attitude_error_during_arcsec: max(&mut during
                    .iter()
                    .map(|s| s.attitude_norm_arcsec)),
                worst_attitude_error_after_arcsec: max(&mut after.iter().copied()),
                outputs_after: samples
                    .iter()
                    .filter(|s| s.t_run > end && s.t_run < horizon)
                    .count() as u64,
                clean_rms_after_arcsec: clean.and_then(|c| c.rms(end, end + CLEAN_WINDOW_S)),
                reconvergence_s: reconvergence,
                reconvergence_bar_s: bar_s,
                reconverged_in_time: reconvergence.is_some_and(|t| t <= bar_s)
                    && horizon - end >= bar_s,
                horizon_s: horizon,
                watched_s: horizon - end,
            }
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    fn samples(errors: &[(f64, f64)]) -> Vec<ErrorSample> {
        errors
            .iter()
            .map(|&(t_run, e)| ErrorSample {
                t_run,
                attitude_norm_arcsec: e,
            })
            .collect()
    }

    /// A clean run with |δφ| = `level` at every output from 0 to 100 s.
    fn flat_clean(level: f64) -> CleanReference {
        CleanReference::new(
            (0..=800)
                .map(|k| ErrorSample {
                    t_run: k as f64 * 0.125,
                    attitude_norm_arcsec: level,
                })
                .collect(),
            0.125,
        )
    }

    #[test]
    fn the_bar_is_twice_the_local_clean_rms_or_the_clean_error_at_that_instant() {
        // Clean: 1″ everywhere but 3″ at 50 s exactly.
        let mut clean: Vec<ErrorSample> = flat_clean(1.0).samples().to_vec();
        clean[400].attitude_norm_arcsec = 3.0;
        let clean = CleanReference::new(clean, 0.125);
        // At 40 s the window [35, 45] is all 1″: bar 2″.
        assert_eq!(clean.bar(40.0), Some(2.0));
        // At 50 s the clean run itself is at 3″ (over its 2.04″ bar).
        assert_eq!(clean.bar(50.0), Some(3.0));
        // Nothing to compare with after the clean run's last output + W/2.
        assert_eq!(clean.bar(200.0), None);
        let rms = clean.rms(45.0, 55.0).unwrap_or_default();
        assert!((rms - (89.0f64 / 81.0).sqrt()).abs() < 1e-12, "{rms}");
    }

    #[test]
    fn reconvergence_is_measured_from_the_fault_end_to_the_last_excursion() {
        let clean = flat_clean(3.0); // bar 6″
        let s = samples(&[
            (9.0, 1.0),
            (10.0, 50.0),
            (11.0, 20.0),
            (12.0, 2.0),
            (13.0, 9.0),
            (14.0, 2.0),
            (15.0, 1.0),
        ]);
        // Over at 10, 11 and 13 (a relapse), under from 14 on.
        assert_eq!(reconvergence_time(&s, &clean, 10.0, 10.0, 100.0), Some(4.0));
        assert_eq!(reconvergence_time(&s, &clean, 10.0, 11.5, 100.0), Some(2.5));
        assert_eq!(reconvergence_time(&s, &clean, 14.0, 14.0, 100.0), Some(0.0));
        assert_eq!(
            reconvergence_time(&s, &flat_clean(0.2), 10.0, 10.0, 100.0),
            None
        );
        assert_eq!(reconvergence_time(&s, &clean, 20.0, 20.0, 100.0), None);
        // A fault that lasts to the last output: nothing after it to watch.
        assert_eq!(reconvergence_time(&s, &clean, 9.0, 15.0, 100.0), None);
    }

    #[test]
    fn effects_stop_at_the_next_fault_and_carry_their_bar() {
        let fault = |class: &str, start: f64, end: f64| InjectedFault {
            class: class.to_string(),
            index: 0,
            start_s: start,
            end_s: end,
            description: String::new(),
            hits: 1,
            first_hit_s: None,
            last_hit_s: None,
        };
        let faults = [
            fault("imu_spike", 10.0, 10.0),
            fault("clock_step", 20.0, 21.0),
        ];
        let s = samples(&[
            (9.0, 1.0),
            (10.0, 30.0),
            (12.0, 1.0),
            (20.0, 40.0),
            (25.0, 1.0),
        ]);
        let clean = flat_clean(1.0); // bar 2″
        let e = fault_effects(&faults, &s, Some(&clean), 100.0);
        assert_eq!(e[0].worst_attitude_error_during_arcsec, Some(30.0));
        assert_eq!(e[0].worst_attitude_error_after_arcsec, Some(30.0));
        assert_eq!(e[0].outputs_over_bar_during, Some(1));
        assert_eq!(e[0].reconvergence_s, Some(2.0));
        assert_eq!((e[0].reconvergence_bar_s, e[0].horizon_s), (10.0, 20.0));
        assert!(e[0].reconverged_in_time);
        assert_eq!(e[0].outputs_after, 1);
        assert_eq!(e[0].clean_rms_after_arcsec, Some(1.0));
        assert_eq!(e[1].outputs_during, 1);
        assert_eq!(e[1].reconvergence_s, Some(4.0));
        assert_eq!(e[1].reconvergence_bar_s, 30.0);
        assert_eq!(e[1].watched_s, 79.0);
        // The spike's watch ends at the clock step 10 s later: just enough.
        assert_eq!(e[0].watched_s, 10.0);
        // Without a clean run: the errors, but no re-convergence.
        let bare = fault_effects(&faults, &s, None, 100.0);
        assert_eq!(bare[0].reconvergence_s, None);
        assert!(!bare[0].reconverged_in_time);
        assert_eq!(bare[0].outputs_over_bar_during, None);
    }
}
