//! End-to-end estimator test with two star-tracker heads
//! (`sim/scenarios/two-heads.toml`: 1″ across the boresight, 8″ about it,
//! boresights along body z and body x; head 2 without lock 700–800 s, head 1
//! 1000–1100 s), fed to the core without the bus in arrival order from the
//! simulator's own models, configured as `examples/two-heads.toml`. Scored
//! as `ads-sim score` does: body-frame error rotation vectors of the
//! astro-corrected outputs after the first accepted calibration.
//!
//! Figures: `cargo test -p ads-gateway --test star_heads -- --nocapture`.
#![allow(clippy::unwrap_used)]

use ads_gateway::estimator::attitude::rotation::rotation_vector_from_quaternion;
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::Mode;
use ads_gateway::gateway::config::GatewayConfig;
use ads_gateway::units::ARCSEC;
use ads_sim::simulation::Simulation;
use std::path::Path;

mod sim_events;
use sim_events::{events, Event};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn simulation(seed: u64) -> Simulation {
    simulation_with(seed, |_| {})
}

fn simulation_with(seed: u64, edit: impl FnOnce(&mut ads_sim::scenario::Scenario)) -> Simulation {
    let mut file = sim_events::scenario_file("two-heads.toml", seed);
    edit(&mut file.scenario);
    Simulation::new(file).unwrap()
}

/// `examples/two-heads.toml`, cut to its first `heads` heads.
fn estimator(heads: usize) -> Estimator {
    let mut config = GatewayConfig::load(&repo().join("examples/two-heads.toml"))
        .unwrap()
        .estimator;
    config.star_tracker.heads.truncate(heads);
    Estimator::new(config).unwrap()
}

struct Figures {
    /// Post-calibration astro-corrected attitude RMS per body axis (arcsec).
    astro_rms: [f64; 3],
    /// Astro-corrected outputs inside each head's lock-loss window (when
    /// not maneuvering) over all outputs there.
    astro_in_head_losses: [(u64, u64); 2],
}

fn run(seed: u64, heads: usize) -> Figures {
    let sim = simulation(seed);
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    let mut est = estimator(heads);
    let mut calibrated = false;
    let (mut sum, mut n) = ([0.0; 3], 0u64);
    let mut losses = [(0u64, 0u64); 2];
    let windows = [(700.0, 800.0), (1000.0, 1100.0)];
    for (_, event) in events(&sim) {
        match event {
            Event::Imu(s) => est.handle_imu(s),
            Event::Star(m) => est.handle_star(m),
        }
        calibrated |= est.poll_calibration().is_some();
        while let Some(o) = est.poll_output() {
            let t_run = o.tov - start;
            let truth = sim.truth(t_run);
            for (k, (from, to)) in windows.iter().enumerate() {
                if (*from..*to).contains(&t_run) && truth.omega_body.norm() < 1f64.to_radians() {
                    losses[k].1 += 1;
                    losses[k].0 += u64::from(o.mode == Mode::AstroCorrected);
                }
            }
            if !calibrated || o.mode != Mode::AstroCorrected || t_run < 60.0 {
                continue;
            }
            let e = rotation_vector_from_quaternion(
                &(truth.q_inertial_to_body.inverse() * o.q_inertial_to_body),
            );
            for k in 0..3 {
                sum[k] += e[k] * e[k];
            }
            n += 1;
        }
    }
    assert!(calibrated, "seed {seed}, {heads} head(s): no calibration");
    Figures {
        astro_rms: sum.map(|s| (s / n.max(1) as f64).sqrt() / ARCSEC),
        astro_in_head_losses: losses,
    }
}

#[test]
fn two_heads_fuse_both_and_ride_out_each_heads_lock_loss() {
    let two = run(1, 2);
    let one = run(1, 1);
    println!(
        "seed 1 post-cal astro RMS (x, y, z) arcsec: two heads {:.3?}, head 1 alone {:.3?}",
        two.astro_rms, one.astro_rms
    );
    println!(
        "astro-corrected outputs in the lock losses (head 2 700-800 s, head 1 1000-1100 s): {:?}",
        two.astro_in_head_losses
    );
    // today (seed 1, `cargo test -p ads-gateway --test star_heads -- --nocapture`): two heads
    // (0.882, 0.310, 0.577)″; head 1 alone
    // (0.390, 0.374, 2.106)″. About head 1's boresight (body z) the second
    // head brings the error from 2.1″ down to 0.6″; body x, head 2's
    // boresight, loses (8″ about x while head 1 is out, and after maneuvers;
    // README "Two star-tracker heads").
    let bound = [1.7, 0.6, 1.1];
    for k in 0..3 {
        assert!(
            two.astro_rms[k] < bound[k],
            "axis {k}: {:.3}″ ≥ {:.2}″",
            two.astro_rms[k],
            bound[k]
        );
    }
    assert!(two.astro_rms[2] < 0.5 * one.astro_rms[2]);
    // Either head alone keeps the estimate astro-corrected: nearly every
    // quiet output inside each window is (643/644 and 609/614 measured).
    for (k, (astro, all)) in two.astro_in_head_losses.iter().enumerate() {
        assert!(*all > 500, "window {k}: {all} outputs");
        assert!(
            *astro as f64 >= 0.99 * *all as f64,
            "window {k}: {astro}/{all}"
        );
    }
    // Head 1 alone is inertial-only through its own loss.
    let (astro, all) = one.astro_in_head_losses[1];
    assert!(
        astro * 10 < all,
        "head 1 alone in its loss: {astro}/{all} astro"
    );
}

#[test]
fn synchronised_heads_are_both_fused() {
    // Both heads valid at the very same instants (no jitter, head 2 not
    // offset): the second of a pair is not stale.
    let sim = simulation_with(1, |s| {
        s.star_tracker.jitter_s = 0.0;
        s.star_tracker.heads[1].first_tov_s = None;
    });
    let fused = |heads: usize| {
        let mut est = estimator(heads);
        for (_, event) in events(&sim) {
            match event {
                Event::Imu(s) => est.handle_imu(s),
                Event::Star(m) => est.handle_star(m),
            }
            while est.poll_output().is_some() {}
        }
        (est.stats().star_fused, est.stats().star_rejected_stale)
    };
    let (two, two_stale) = fused(2);
    let (one, _) = fused(1);
    println!(
        "synchronised heads: fused {two} with two heads ({two_stale} stale), {one} with head 1"
    );
    assert_eq!(two_stale, 0);
    // Measured: 3061 against 1532 (head 2 is out 100 s, head 1 another 100 s).
    assert!(two as f64 > 1.9 * one as f64, "{two} vs {one}");
}
