//! paper.toml's sensor data in process, for the end-to-end estimator tests
//! (`tests/estimator_sim.rs`, `tests/estimator_current_output.rs`): short
//! names over the shared `tests/sim_events/`.
#![allow(dead_code)]

#[path = "../sim_events/mod.rs"]
mod sim_events;

use ads_sim::simulation::Simulation;
pub use sim_events::{estimator_for, Event};

/// paper.toml with another seed.
pub fn load(seed: u64) -> Simulation {
    sim_events::load("paper.toml", seed)
}

/// The run's sensor data in bus-arrival order.
pub fn events(sim: &Simulation) -> Vec<(f64, Event)> {
    sim_events::events(sim, &nalgebra::Matrix3::identity())
}
