//! End-to-end: a star-tracker head mounted a few arcseconds off what the
//! configuration says is found by the calibration filter (issue 11, item 5).
//! `sim/scenarios/two-heads-misaligned.toml` mounts head 2 (3, −4, 5)″ about
//! body (x, y, z) off its configured mounting; the core, configured as
//! `examples/two-heads.toml` (nominal mountings), is fed the simulator's
//! frames without the bus in arrival order, and the last accepted
//! calibration's head-2 mounting error is compared with the truth.
//!
//! Figures: `cargo test -p ads-gateway --test head_alignment -- --nocapture`
//! (and `scripts/heads-figures` for seeds 1-3 through the bus).
#![allow(clippy::unwrap_used)]

use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::Calibration;
use ads_gateway::gateway::config::GatewayConfig;
use ads_gateway::units::ARCSEC;
use ads_sim::simulation::Simulation;
use nalgebra::Vector3;
use std::path::Path;

mod sim_events;
use sim_events::{events, Event};

fn last_calibration(seed: u64) -> (Calibration, Vector3<f64>) {
    let file = sim_events::scenario_file("two-heads-misaligned.toml", seed);
    let truth = Vector3::from(
        file.scenario.star_tracker.heads[1]
            .mounting_error_arcsec
            .unwrap(),
    );
    let sim = Simulation::new(file).unwrap();
    let config =
        GatewayConfig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/two-heads.toml"))
            .unwrap()
            .estimator;
    let mut est = Estimator::new(config).unwrap();
    let mut last = None;
    for (_, event) in events(&sim) {
        match event {
            Event::Imu(s) => est.handle_imu(s),
            Event::Star(m) => est.handle_star(m),
        }
        if let Some(c) = est.poll_calibration() {
            last = Some(c);
        }
        while est.poll_output().is_some() {}
    }
    (last.unwrap(), truth)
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
