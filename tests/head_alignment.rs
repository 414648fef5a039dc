//! End-to-end: a star-tracker head mounted a few arcseconds off what the
//! configuration says is found by the calibration filter and, once a
//! calibration is accepted, taken off that head's measurements by the
//! attitude estimators (issue 11, item 5).
//! `sim/scenarios/two-heads-misaligned.toml` mounts head 2 (3, −4, 5)″ about
//! body (x, y, z) off its configured mounting; the core, configured as
//! `examples/two-heads.toml` (nominal mountings), is fed the simulator's
//! frames without the bus in arrival order, and the last accepted
//! calibration's head-2 mounting error is compared with the truth; the
//! post-calibration astro attitude RMS is scored as `ads-sim score` does.
//!
//! Figures: `cargo test -p ads-gateway --test head_alignment -- --nocapture`
//! (and `scripts/heads-figures` for seeds 1-3 through the bus).
#![allow(clippy::unwrap_used)]

use ads_gateway::estimator::attitude::rotation::rotation_vector_from_quaternion;
use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::{Calibration, Mode};
use ads_gateway::gateway::config::GatewayConfig;
use ads_gateway::units::ARCSEC;
use ads_sim::simulation::Simulation;
use nalgebra::Vector3;
use std::path::Path;

mod sim_events;
use sim_events::{events, Event};

fn config() -> EstimatorConfig {
    GatewayConfig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/two-heads.toml"))
        .unwrap()
        .estimator
}

struct Run {
    last: Calibration,
    truth_arcsec: Vector3<f64>,
    /// Astro-corrected attitude RMS per body axis after the first accepted
    /// (or loaded) calibration, from 60 s on (arcsec).
    astro_rms: [f64; 3],
}

fn run(seed: u64, config: EstimatorConfig, loaded: Option<Calibration>) -> Run {
    let file = sim_events::scenario_file("two-heads-misaligned.toml", seed);
    let truth_arcsec = Vector3::from(
        file.scenario.star_tracker.heads[1]
            .mounting_error_arcsec
            .unwrap(),
    );
    let sim = Simulation::new(file).unwrap();
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    let mut est = Estimator::new(config).unwrap();
    let mut calibrated = loaded.is_some();
    if let Some(c) = loaded {
        est.apply_calibration(c);
    }
    let mut last = None;
    let (mut sum, mut n) = ([0.0; 3], 0u64);
    for (_, event) in events(&sim) {
        match event {
            Event::Imu(s) => est.handle_imu(s),
            Event::Star(m) => est.handle_star(m),
        }
        if let Some(c) = est.poll_calibration() {
            last = Some(c);
            calibrated = true;
        }
        while let Some(o) = est.poll_output() {
            let t_run = o.tov - start;
            if !calibrated || o.mode != Mode::AstroCorrected || t_run < 60.0 {
                continue;
            }
            let truth = sim.truth(t_run);
            let e = rotation_vector_from_quaternion(
                &(truth.q_inertial_to_body.inverse() * o.q_inertial_to_body),
            );
            for k in 0..3 {
                sum[k] += e[k] * e[k];
            }
            n += 1;
        }
    }
    Run {
        last: last.unwrap(),
        truth_arcsec,
        astro_rms: sum.map(|s| (s / n.max(1) as f64).sqrt() / ARCSEC),
    }
}

fn last_calibration(seed: u64) -> (Calibration, Vector3<f64>) {
    let r = run(seed, config(), None);
    (r.last, r.truth_arcsec)
}

#[test]
fn a_head_mounting_error_is_found_and_reported() {
    // Found (seeds 1, 2, 3), found − true (x, y, z): (0.46, 0.08, −0.19)″,
    // (−0.12, −0.03, 0.10)″, (0.02, 0.03, −0.14)″ with σ (0.24, 0.04, 0.24)″
    // (x and z are about a boresight: head 2's for x, head 1's for z).
    const BOUND: [f64; 3] = [0.9, 0.15, 0.4];
    for seed in 1..=3 {
        let (calibration, truth) = last_calibration(seed);
        let head2 = calibration.head_mounting[0].unwrap();
        assert_eq!(calibration.head_mounting[1], None);
        let found = Vector3::from(head2.error) / ARCSEC;
        let sigma = Vector3::from(head2.sigma) / ARCSEC;
        let error = found - truth;
        println!(
            "seed {seed}, head 2 mounting error: found {found:.3?}″ ± {sigma:.3?}″ (truth {truth:?}″), error {error:.3?}″, calibration {} at {:.0} s",
            calibration.count, calibration.accepted_at
        );
        for k in 0..3 {
            assert!(
                error[k].abs() <= BOUND[k],
                "seed {seed} axis {k}: {:.3}″",
                error[k]
            );
            // Consistent σ: found |error| ≤ 1.9σ.
            assert!(
                error[k].abs() <= 3.0 * sigma[k],
                "seed {seed} axis {k}: σ {:.3}″",
                sigma[k]
            );
        }
    }
}

#[test]
fn the_found_mounting_error_is_applied_to_the_attitude() {
    let seed = 1;
    let applied = run(seed, config(), None);
    let mut off = config();
    off.calibration.apply_head_mounting = false;
    let not_applied = run(seed, off, None);
    // A restart: the last calibration of the applied run (Δ, m and head 2's
    // mounting error) loaded at start as from the state file.
    let from_state = run(seed, config(), Some(applied.last));
    println!(
        "seed {seed} post-cal astro RMS (x, y, z) arcsec: applied {:.3?}, not applied {:.3?}, loaded at start (restart) {:.3?}",
        applied.astro_rms, not_applied.astro_rms, from_state.astro_rms
    );
    // today (`cargo test -p ads-gateway --test head_alignment -- --nocapture`,
    // seed 1): applied (0.365, 0.239, 0.503)″, not applied (1.109, 2.139,
    // 4.906)″, loaded at start (0.343, 0.229, 0.457)″; head 2 mounted as
    // configured (two-heads.toml, tests/star_heads.rs) (0.361, 0.219, 0.340)″.
    let applied_bound = [0.75, 0.5, 1.0];
    let loaded_bound = [0.7, 0.46, 0.92];
    for k in 0..3 {
        assert!(
            applied.astro_rms[k] < applied_bound[k],
            "axis {k}: applied {:.3}″",
            applied.astro_rms[k]
        );
        assert!(
            from_state.astro_rms[k] < loaded_bound[k],
            "axis {k}: loaded {:.3}″",
            from_state.astro_rms[k]
        );
    }
    // Not applied, the mounting error stays in the attitude (2.1″ about
    // body y, 4.9″ about z): the comparison shows it is the mounting.
    assert!(not_applied.astro_rms[1] > 1.0 && not_applied.astro_rms[2] > 2.5);
}
