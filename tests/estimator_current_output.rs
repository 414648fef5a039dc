//! The current-time output (`Estimator::poll_current_output`, issue 10) on
//! the paper scenario, without the bus, against the analytic truth at its
//! time of validity, beside the delayed output of the same run:
//! - its time of validity trails the newest IMU sample by at most one IMU
//!   period when it is polled;
//! - its astro-corrected attitude RMS per axis is ≤ 1.5× the delayed
//!   output's (issue 10's bar), and within ~2× of the figure found;
//! - it has no steps: the largest change of its error between consecutive
//!   outputs is of the order of the delayed output's.
//!
//! `cargo test -p ads-gateway --test estimator_current_output -- --nocapture`
//! prints the figures.
#![allow(clippy::unwrap_used)]

mod sim_events;

use ads_gateway::estimator::attitude::rotation::rotation_vector_from_quaternion;
use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::types::Mode;
use ads_gateway::units::ARCSEC;
use ads_sim::simulation::Simulation;
use nalgebra::{UnitQuaternion, Vector3};
use sim_events::{estimator_for, events, Event};

/// paper.toml with another seed.
fn load(seed: u64) -> Simulation {
    sim_events::load("paper.toml", seed)
}

/// Per-axis RMS and the largest step of the error between consecutive outputs.
#[derive(Debug, Default)]
struct ErrorStats {
    sum_sq: [f64; 3],
    n: u64,
    last: Option<(f64, Vector3<f64>)>,
    max_step: f64,
}

impl ErrorStats {
    fn add(&mut self, tov: f64, e: Vector3<f64>, period: f64) {
        for k in 0..3 {
            self.sum_sq[k] += e[k] * e[k];
        }
        self.n += 1;
        if let Some((t, last)) = self.last {
            if (tov - t - period).abs() < 1e-6 {
                self.max_step = self.max_step.max((e - last).norm());
            }
        }
        self.last = Some((tov, e));
    }

    fn rms_arcsec(&self) -> [f64; 3] {
        self.sum_sq
            .map(|s| (s / self.n.max(1) as f64).sqrt() / ARCSEC)
    }
}

struct RunResult {
    delayed: ErrorStats,
    current: ErrorStats,
    current_inertial: ErrorStats,
    delayed_inertial: ErrorStats,
    /// Newest IMU tov − output tov when polled: largest (s).
    max_lag_s: f64,
    current_outputs: u64,
}

fn run(seed: u64) -> RunResult {
    let sim = load(seed);
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    let mut est = estimator_for(&sim, EstimatorConfig::paper());
    let period = est.config().output_period();
    let error = |tov: f64, q: &UnitQuaternion<f64>| {
        let truth = sim.truth(tov - start);
        rotation_vector_from_quaternion(&(truth.q_inertial_to_body.inverse() * q))
    };
    let mut r = RunResult {
        delayed: ErrorStats::default(),
        current: ErrorStats::default(),
        current_inertial: ErrorStats::default(),
        delayed_inertial: ErrorStats::default(),
        max_lag_s: 0.0,
        current_outputs: 0,
    };
    let mut calibrated = false;
    let mut newest_imu_tov = f64::NAN;
    for (_, event) in events(&sim) {
        match event {
            Event::Imu(s) => {
                newest_imu_tov = s.tov;
                est.handle_imu(s);
            }
            Event::Star(m) => est.handle_star(m),
        }
        calibrated |= est.poll_calibration().is_some();
        while let Some(o) = est.poll_output() {
            if !calibrated || o.tov - start < 60.0 {
                continue;
            }
            let e = error(o.tov, &o.q_inertial_to_body);
            match o.mode {
                Mode::AstroCorrected => r.delayed.add(o.tov, e, period),
                Mode::InertialOnly => r.delayed_inertial.add(o.tov, e, period),
                _ => {}
            }
        }
        while let Some(c) = est.poll_current_output() {
            r.current_outputs += 1;
            r.max_lag_s = r.max_lag_s.max(newest_imu_tov - c.tov);
            if !calibrated || c.tov - start < 60.0 {
                continue;
            }
            let e = error(c.tov, &c.q_inertial_to_body);
            match c.mode {
                Mode::AstroCorrected => r.current.add(c.tov, e, period),
                Mode::InertialOnly => r.current_inertial.add(c.tov, e, period),
                _ => {}
            }
        }
    }
    assert_eq!(est.stats().current_outputs_dropped, 0);
    r
}

fn max3(v: [f64; 3]) -> f64 {
    v.into_iter().fold(0.0, f64::max)
}

#[test]
fn current_output_is_current_and_about_as_accurate_as_the_delayed_one() {
    let imu_period = EstimatorConfig::paper().imu_period();
    let mut worst_ratio = 0.0f64;
    let mut worst_current = 0.0f64;
    let mut worst_step_ratio = 0.0f64;
    for seed in 1..=3 {
        let r = run(seed);
        let (d, c) = (r.delayed.rms_arcsec(), r.current.rms_arcsec());
        println!(
            "seed {seed}: post-cal astro RMS delayed {d:.4?} ({} outputs), current {c:.4?} ({}) arcsec; \
             inertial RMS delayed {:.3?}, current {:.3?} arcsec; largest step of the error between \
             consecutive outputs: delayed {:.4}, current {:.4} arcsec; largest lag behind the newest \
             IMU sample {:.6} s; {} current outputs",
            r.delayed.n,
            r.current.n,
            r.delayed_inertial.rms_arcsec(),
            r.current_inertial.rms_arcsec(),
            r.delayed.max_step / ARCSEC,
            r.current.max_step / ARCSEC,
            r.max_lag_s,
            r.current_outputs,
        );
        assert!(r.max_lag_s <= imu_period, "lag {} s", r.max_lag_s);
        assert!(r.current.n as f64 >= 0.95 * r.delayed.n as f64);
        for k in 0..3 {
            worst_ratio = worst_ratio.max(c[k] / d[k]);
        }
        worst_current = worst_current.max(max3(c));
        worst_step_ratio = worst_step_ratio.max(r.current.max_step / r.delayed.max_step);
    }
    println!(
        "worst current/delayed RMS ratio {worst_ratio:.3}, worst current axis {worst_current:.4} arcsec, \
         worst step ratio {worst_step_ratio:.3}"
    );
    // Issue 10's bar is 1.5; found 1.006 (1.007 when the bound was set:
    // the predictor adds 0.7 % at most), so the bound is 1 + 2 × 0.007.
    assert!(worst_ratio <= 1.015, "{worst_ratio}");
    // Within 2x of the figures found (below).
    assert!(
        worst_current <= 2.0 * FOUND_WORST_CURRENT_ARCSEC,
        "{worst_current}"
    );
    assert!(
        worst_step_ratio <= 2.0 * FOUND_WORST_STEP_RATIO,
        "{worst_step_ratio}"
    );
}

/// Worst axis of the current output's post-calibration astro RMS, seeds 1–3
/// (today 0.1057″, seed 3 z: `cargo test -p ads-gateway --test estimator_current_output --
/// --nocapture`).
const FOUND_WORST_CURRENT_ARCSEC: f64 = 0.106;
/// Worst ratio of the current output's largest error step to the delayed
/// one's (today 0.712, seed 1: the τ = T_p decay smooths a correction a
/// little more than the output filter's FIR does).
const FOUND_WORST_STEP_RATIO: f64 = 0.712;
