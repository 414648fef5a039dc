//! The simulator's sensor data as the core sees them, for the end-to-end
//! estimator tests without the bus (`tests/estimator_sim.rs`,
//! `tests/star_heads.rs`): IMU samples from exact increments by quadrature,
//! the sensor stream's noise stream and quantisation with carry to the DBC
//! LSB; every star-tracker head's measurements from its own streams.
//! Also the calibration tests' helpers (`tests/estimator_calibration_filter.rs`):
//! scenario loading, paper.toml's scans without holds, a full gyro matrix
//! on top of the scenario's, and every accepted calibration of a run.
#![allow(dead_code, clippy::unwrap_used)]

use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::{
    Calibration, ImuSample, ImuStatus, MissingAxes, StarMeasurement,
};
use ads_gateway::units::ARCSEC;
use ads_sim::imu_model::{increment_noise_arcsec, IncrementQuantizer};
use ads_sim::scenario::{ScenarioFile, SegmentConfig};
use ads_sim::simulation::{rng_stream, Simulation, STREAM_IMU_NOISE};
use ads_sim::star_tracker_model::{head_streams, StarTrackerModel};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// DBC resolution of the increments (dbc/ads.dbc: 5e-5 arcsec).
pub const INCREMENT_LSB_ARCSEC: f64 = 5e-5;

/// Every IMU sample of the run with its bus arrival time (run time, s), with
/// the gyro matrix `extra_g` applied on top of the scenario's (1 + m)S^Δ
/// (the identity but in the full-model calibration tests).
pub fn imu_samples(sim: &Simulation, extra_g: &Matrix3<f64>) -> Vec<(f64, ImuSample)> {
    let scenario = sim.scenario();
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    let mut imu_noise = rng_stream(sim.seed(), STREAM_IMU_NOISE);
    let mut quantizer = IncrementQuantizer::new(INCREMENT_LSB_ARCSEC, scenario.imu.quantize);
    (1..=sim.imu_sample_count())
        .map(|n| {
            let exact = extra_g * sim.imu.exact_increment(&sim.trajectory, &sim.bias, n);
            let noise = increment_noise_arcsec(&sim.imu, &mut imu_noise);
            let raw = quantizer.quantize([0, 1, 2].map(|k| exact[k] / ARCSEC + noise[k]));
            let dtheta_g = Vector3::from(raw.map(|r| r as f64 * INCREMENT_LSB_ARCSEC * ARCSEC));
            let t_run = sim.imu.sample_time(n);
            let sample = ImuSample {
                seq: n,
                tov: start + t_run,
                dtheta_g,
                status: ImuStatus::Ok,
                missing: MissingAxes::None,
            };
            (t_run + scenario.imu.latency_s, sample)
        })
        .collect()
}

/// Every head's measurements with their bus arrival times (run time, s),
/// head 1 first.
pub fn star_measurements(sim: &Simulation) -> Vec<(f64, StarMeasurement)> {
    let config = &sim.scenario().star_tracker;
    let mut list = Vec::new();
    for head in 0..StarTrackerModel::head_count(config) {
        let model = StarTrackerModel::head(config, head);
        let (noise_stream, timing_stream) = head_streams(head);
        let mut noise = rng_stream(sim.seed(), noise_stream);
        let mut timing = rng_stream(sim.seed(), timing_stream);
        for k in 0..model.count(sim.duration()) {
            let m = model.measure(
                k,
                &sim.trajectory,
                sim.vehicle_start_us(),
                &mut noise,
                &mut timing,
            );
            let measurement = StarMeasurement {
                head,
                tov: m.tov_vehicle_us as f64 * 1e-6,
                q_inertial_to_sensor: m.q_measured,
                valid: m.valid,
                num_stars: m.num_stars,
            };
            list.push((m.t_run + config.latency_s, measurement));
        }
    }
    list
}

pub enum Event {
    Imu(ImuSample),
    Star(StarMeasurement),
}

pub fn load(scenario: &str, seed: u64) -> Simulation {
    Simulation::new(scenario_file(scenario, seed)).unwrap()
}

pub fn scenario_file(scenario: &str, seed: u64) -> ScenarioFile {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sim/scenarios")
        .join(scenario);
    let mut file = ScenarioFile::load(&path).unwrap();
    file.scenario.seed = seed;
    file
}

/// paper.toml's calibration phase without its holds: the four scans back to
/// back (600 s), the rate passing through zero only at the joins — never
/// quiet for 10 s, so the paper's method never freezes a bias.
pub fn scans_without_holds(seed: u64) -> Simulation {
    let mut file = scenario_file("paper.toml", seed);
    file.scenario
        .segments
        .retain(|s| matches!(s, SegmentConfig::Scan { .. }));
    file.scenario.segments.truncate(4);
    file.scenario.duration_s = 600.0;
    Simulation::new(file).unwrap()
}

/// IMU samples and every head's measurements in bus-arrival order.
pub fn events(sim: &Simulation) -> Vec<(f64, Event)> {
    events_with(sim, &Matrix3::identity())
}

/// As [`events`], with `extra_g` applied to the increments as in
/// [`imu_samples`].
pub fn events_with(sim: &Simulation, extra_g: &Matrix3<f64>) -> Vec<(f64, Event)> {
    let mut list: Vec<(f64, Event)> = imu_samples(sim, extra_g)
        .into_iter()
        .map(|(t, s)| (t, Event::Imu(s)))
        .collect();
    list.extend(
        star_measurements(sim)
            .into_iter()
            .map(|(t, m)| (t, Event::Star(m))),
    );
    list.sort_by(|a, b| a.0.total_cmp(&b.0));
    list
}

/// The estimator with the scenario's orbit.
pub fn estimator_for(sim: &Simulation, mut config: EstimatorConfig) -> Estimator {
    let orbit = &sim.scenario().orbit;
    config.orbit.altitude_km = orbit.altitude_km;
    config.orbit.inclination_deg = orbit.inclination_deg;
    config.orbit.raan_deg = orbit.raan_deg;
    config.orbit.arg_latitude_deg = orbit.arg_latitude_deg;
    config.orbit.epoch_s = 0.0;
    Estimator::new(config).unwrap()
}

/// Every accepted calibration of a run through the core.
pub fn calibrations(
    sim: &Simulation,
    config: EstimatorConfig,
    extra_g: &Matrix3<f64>,
) -> Vec<Calibration> {
    let mut est = estimator_for(sim, config);
    let mut accepted = Vec::new();
    for (_, event) in events_with(sim, extra_g) {
        match event {
            Event::Imu(s) => est.handle_imu(s),
            Event::Star(m) => est.handle_star(m),
        }
        while let Some(c) = est.poll_calibration() {
            accepted.push(c);
        }
        while est.poll_output().is_some() {}
    }
    accepted
}

/// Drive `est` through every event of the run; the last calibration it
/// accepted.
pub fn run_to_last_calibration(est: &mut Estimator, sim: &Simulation) -> Option<Calibration> {
    let mut last = None;
    for (_, event) in events(sim) {
        match event {
            Event::Imu(s) => est.handle_imu(s),
            Event::Star(m) => est.handle_star(m),
        }
        if let Some(c) = est.poll_calibration() {
            last = Some(c);
        }
        while est.poll_output().is_some() {}
    }
    last
}
