//! What each injected fault did to the outputs, and how long the estimator
//! took to recover: for every fault listed in truth.json, the outputs whose
//! time of validity falls in the fault (its window widened to its first and
//! last hit), the worst attitude error among them, and the re-convergence
//! time — from the fault's end until the attitude error |δφ| is back under
//! a threshold and stays there up to the next fault (or the end of the
//! scored window).
//!
//! The threshold is 3σ of the clean run: 3 × the norm of the clean run's
//! attitude RMS vector (|δφ| of a 3-D error with per-axis RMS σ_k has
//! RMS √Σσ_k²), given on the command line from a run of the same scenario
//! without faults (`--clean-rms-arcsec`), or else measured on the outputs
//! before the first fault (after the convergence time).

use serde::Serialize;

use crate::faults::InjectedFault;

/// One output's attitude error, as the recovery measure needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSample {
    pub t_run: f64,
    /// |δφ| (arcsec).
    pub attitude_norm_arcsec: f64,
}

/// The reference the threshold comes from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reference {
    /// Norm of the clean attitude RMS vector (arcsec).
    pub rms_norm_arcsec: f64,
    /// "clean run" (given) or "pre-fault window" (measured here).
    pub source: &'static str,
    /// 3 × rms_norm_arcsec.
    pub threshold_arcsec: f64,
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
    /// Largest |δφ| among them (arcsec).
    pub worst_attitude_error_during_arcsec: Option<f64>,
    /// Largest |δφ| from start_s to the next fault (arcsec).
    pub worst_attitude_error_after_arcsec: Option<f64>,
    /// Outputs from end_s to the next fault.
    pub outputs_after: u64,
    /// Seconds from end_s until |δφ| < threshold for good (0 if it never
    /// left); None if it never came back (or no output followed).
    pub reconvergence_s: Option<f64>,
}

/// The reference from a given clean RMS norm, or from the samples before
/// `first_fault_s` and after `exclude_first_s`.
pub fn reference(
    samples: &[ErrorSample],
    clean_rms_norm_arcsec: Option<f64>,
    exclude_first_s: f64,
    first_fault_s: f64,
) -> Option<Reference> {
    let (rms, source) = match clean_rms_norm_arcsec {
        Some(rms) => (rms, "clean run"),
        None => {
            let pre: Vec<f64> = samples
                .iter()
                .filter(|s| s.t_run >= exclude_first_s && s.t_run < first_fault_s)
                .map(|s| s.attitude_norm_arcsec)
                .collect();
            if pre.is_empty() {
                return None;
            }
            let mean_square = pre.iter().map(|e| e * e).sum::<f64>() / pre.len() as f64;
            (mean_square.sqrt(), "pre-fault window")
        }
    };
    Some(Reference {
        rms_norm_arcsec: rms,
        source,
        threshold_arcsec: 3.0 * rms,
    })
}

/// Seconds from the fault's `end` to the first sample after its last
/// excursion (the last sample in [start, horizon) at or over `threshold`),
/// from which every sample up to `horizon` is under it: 0 if no sample
/// from `start` on was over; None if no sample follows the last excursion.
pub fn reconvergence_time(
    samples: &[ErrorSample],
    start: f64,
    end: f64,
    horizon: f64,
    threshold: f64,
) -> Option<f64> {
    let after: Vec<&ErrorSample> = samples
        .iter()
        .filter(|s| s.t_run >= start && s.t_run < horizon)
        .collect();
    let last_bad = after
        .iter()
        .rposition(|s| s.attitude_norm_arcsec.is_nan() || s.attitude_norm_arcsec >= threshold);
    match last_bad {
        None if after.is_empty() => None,
        None => Some(0.0),
        Some(i) => after.get(i + 1).map(|s| (s.t_run - end).max(0.0)),
    }
}

/// The effect of every fault (samples in time order or not).
pub fn fault_effects(
    faults: &[InjectedFault],
    samples: &[ErrorSample],
    reference: Option<&Reference>,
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
            let during: Vec<f64> = samples
                .iter()
                .filter(|s| s.t_run >= start && s.t_run <= end)
                .map(|s| s.attitude_norm_arcsec)
                .collect();
            let after: Vec<f64> = samples
                .iter()
                .filter(|s| s.t_run >= start && s.t_run < horizon)
                .map(|s| s.attitude_norm_arcsec)
                .collect();
            let max = |v: &[f64]| v.iter().copied().reduce(f64::max);
            FaultEffect {
                class: f.class.clone(),
                index: f.index,
                description: f.description.clone(),
                hits: f.hits,
                start_s: start,
                end_s: end,
                outputs_during: during.len() as u64,
                worst_attitude_error_during_arcsec: max(&during),
                worst_attitude_error_after_arcsec: max(&after),
                outputs_after: samples
                    .iter()
                    .filter(|s| s.t_run > end && s.t_run < horizon)
                    .count() as u64,
                reconvergence_s: reference.and_then(|r| {
                    reconvergence_time(samples, start, end, horizon, r.threshold_arcsec)
                }),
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

    #[test]
    fn reconvergence_is_measured_from_the_fault_end_to_the_last_excursion() {
        let s = samples(&[
            (9.0, 1.0),
            (10.0, 50.0),
            (11.0, 20.0),
            (12.0, 2.0),
            (13.0, 9.0),
            (14.0, 2.0),
            (15.0, 1.0),
        ]);
        // Threshold 6: bad at 10, 11 and 13 (a relapse), good from 14 on.
        assert_eq!(reconvergence_time(&s, 10.0, 10.0, 100.0, 6.0), Some(4.0));
        assert_eq!(reconvergence_time(&s, 10.0, 11.5, 100.0, 6.0), Some(2.5));
        assert_eq!(reconvergence_time(&s, 14.0, 14.0, 100.0, 6.0), Some(0.0));
        assert_eq!(reconvergence_time(&s, 10.0, 10.0, 100.0, 0.5), None);
        assert_eq!(reconvergence_time(&s, 20.0, 20.0, 100.0, 6.0), None);
    }

    #[test]
    fn the_reference_comes_from_the_clean_run_or_the_pre_fault_window() {
        let s = samples(&[(1.0, 100.0), (70.0, 3.0), (80.0, 4.0), (90.0, 500.0)]);
        let r = reference(&s, None, 60.0, 85.0).unwrap_or_else(|| unreachable!());
        assert!((r.rms_norm_arcsec - 12.5f64.sqrt()).abs() < 1e-12);
        assert!((r.threshold_arcsec - 3.0 * 12.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(r.source, "pre-fault window");
        let given = reference(&s, Some(0.2), 60.0, 85.0).unwrap_or_else(|| unreachable!());
        assert_eq!(
            (given.threshold_arcsec, given.source),
            (0.6000000000000001, "clean run")
        );
        assert!(reference(&s, None, 60.0, 65.0).is_none());
    }

    #[test]
    fn effects_stop_at_the_next_fault() {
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
        let faults = [fault("a", 10.0, 10.0), fault("b", 20.0, 21.0)];
        let s = samples(&[
            (9.0, 1.0),
            (10.0, 30.0),
            (12.0, 1.0),
            (20.0, 40.0),
            (25.0, 1.0),
        ]);
        let r = Reference {
            rms_norm_arcsec: 1.0,
            source: "clean run",
            threshold_arcsec: 3.0,
        };
        let e = fault_effects(&faults, &s, Some(&r), 100.0);
        assert_eq!(e[0].worst_attitude_error_during_arcsec, Some(30.0));
        assert_eq!(e[0].worst_attitude_error_after_arcsec, Some(30.0));
        assert_eq!(e[0].reconvergence_s, Some(2.0));
        assert_eq!(e[0].outputs_after, 1);
        assert_eq!(e[1].outputs_during, 1);
        assert_eq!(e[1].reconvergence_s, Some(4.0));
    }
}
