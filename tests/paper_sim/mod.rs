//! The paper scenario (`sim/scenarios/paper.toml`) fed to the core without
//! the bus: the simulator's own truth and sensor models (exact increments
//! by quadrature, the same noise streams and quantisation with carry as its
//! sensor stream, the same star-tracker model), in bus-arrival order. Shared
//! by the end-to-end estimator tests that score against the analytic truth.
#![allow(dead_code, clippy::unwrap_used)]

use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::{ImuSample, ImuStatus, StarMeasurement};
use ads_sim::imu_model::{increment_noise_arcsec, IncrementQuantizer};
use ads_sim::scenario::ScenarioFile;
use ads_sim::simulation::{
    rng_stream, Simulation, STREAM_IMU_NOISE, STREAM_STAR_NOISE, STREAM_STAR_TIMING,
};
use nalgebra::Vector3;
use std::path::Path;

use ads_gateway::units::ARCSEC;
/// DBC resolution of the increments (dbc/ads.dbc: 5e-5 arcsec).
const INCREMENT_LSB_ARCSEC: f64 = 5e-5;

pub enum Event {
    Imu(ImuSample),
    Star(StarMeasurement),
}

pub fn load(seed: u64) -> Simulation {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("sim/scenarios/paper.toml");
    let mut file = ScenarioFile::load(&path).unwrap();
    file.scenario.seed = seed;
    Simulation::new(file).unwrap()
}

/// The sensor data of the run in bus-arrival order.
pub fn events(sim: &Simulation) -> Vec<(f64, Event)> {
    let scenario = sim.scenario();
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    let mut imu_noise = rng_stream(sim.seed(), STREAM_IMU_NOISE);
    let mut star_noise = rng_stream(sim.seed(), STREAM_STAR_NOISE);
    let mut star_timing = rng_stream(sim.seed(), STREAM_STAR_TIMING);
    let mut quantizer = IncrementQuantizer::new(INCREMENT_LSB_ARCSEC, scenario.imu.quantize);
    let mut list = Vec::new();
    for n in 1..=sim.imu_sample_count() {
        let exact = sim.imu.exact_increment(&sim.trajectory, &sim.bias, n);
        let noise = increment_noise_arcsec(&sim.imu, &mut imu_noise);
        let raw = quantizer.quantize([0, 1, 2].map(|k| exact[k] / ARCSEC + noise[k]));
        let dtheta_g = Vector3::from(raw.map(|r| r as f64 * INCREMENT_LSB_ARCSEC * ARCSEC));
        let t_run = sim.imu.sample_time(n);
        list.push((
            t_run + scenario.imu.latency_s,
            Event::Imu(ImuSample {
                seq: n,
                tov: start + t_run,
                dtheta_g,
                status: ImuStatus::Ok,
            }),
        ));
    }
    for k in 0..sim.star_tracker.count(sim.duration()) {
        let m = sim.star_tracker.measure(
            k,
            &sim.trajectory,
            sim.vehicle_start_us(),
            &mut star_noise,
            &mut star_timing,
        );
        list.push((
            m.t_run + scenario.star_tracker.latency_s,
            Event::Star(StarMeasurement {
                tov: m.tov_vehicle_us as f64 * 1e-6,
                q_inertial_to_sensor: m.q_measured,
                valid: m.valid,
                num_stars: m.num_stars,
            }),
        ));
    }
    list.sort_by(|a, b| a.0.total_cmp(&b.0));
    list
}

pub fn estimator_for(sim: &Simulation, mut config: EstimatorConfig) -> Estimator {
    let orbit = &sim.scenario().orbit;
    config.orbit.altitude_km = orbit.altitude_km;
    config.orbit.inclination_deg = orbit.inclination_deg;
    config.orbit.raan_deg = orbit.raan_deg;
    config.orbit.arg_latitude_deg = orbit.arg_latitude_deg;
    config.orbit.epoch_s = 0.0;
    Estimator::new(config).unwrap()
}
