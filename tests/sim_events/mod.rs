//! The simulator's sensor data as the core sees them, for the end-to-end
//! estimator tests without the bus (`tests/estimator_sim.rs`,
//! `tests/star_heads.rs`): IMU samples from exact increments by quadrature,
//! the sensor stream's noise stream and quantisation with carry to the DBC
//! LSB; every star-tracker head's measurements from its own streams.

use ads_gateway::estimator::types::{ImuSample, ImuStatus, StarMeasurement};
use ads_gateway::units::ARCSEC;
use ads_sim::imu_model::{increment_noise_arcsec, IncrementQuantizer};
use ads_sim::simulation::{rng_stream, Simulation, STREAM_IMU_NOISE};
use ads_sim::star_tracker_model::{head_streams, StarTrackerModel};
use nalgebra::Vector3;

/// DBC resolution of the increments (dbc/ads.dbc: 5e-5 arcsec).
pub const INCREMENT_LSB_ARCSEC: f64 = 5e-5;

/// Every IMU sample of the run with its bus arrival time (run time, s).
pub fn imu_samples(sim: &Simulation) -> Vec<(f64, ImuSample)> {
    let scenario = sim.scenario();
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    let mut imu_noise = rng_stream(sim.seed(), STREAM_IMU_NOISE);
    let mut quantizer = IncrementQuantizer::new(INCREMENT_LSB_ARCSEC, scenario.imu.quantize);
    (1..=sim.imu_sample_count())
        .map(|n| {
            let exact = sim.imu.exact_increment(&sim.trajectory, &sim.bias, n);
            let noise = increment_noise_arcsec(&sim.imu, &mut imu_noise);
            let raw = quantizer.quantize([0, 1, 2].map(|k| exact[k] / ARCSEC + noise[k]));
            let dtheta_g = Vector3::from(raw.map(|r| r as f64 * INCREMENT_LSB_ARCSEC * ARCSEC));
            let t_run = sim.imu.sample_time(n);
            let sample = ImuSample {
                seq: n,
                tov: start + t_run,
                dtheta_g,
                status: ImuStatus::Ok,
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
