//! The calibration filter (an MEKF augmented with the gyro calibration,
//! `estimator::calibration::augmented_filter`) on the paper scenario.
#![allow(clippy::unwrap_used)]

mod estimator_calibration_support;

use ads_gateway::estimator::attitude::observer_gains::SingleAxisNoise;
use ads_gateway::estimator::calibration::augmented_filter::{
    CalibrationFilter, CalibrationFilterTuning,
};
use ads_gateway::estimator::calibration::filter_input::FilterInput;
use ads_gateway::estimator::calibration::gyro_model::GyroModel;
use ads_gateway::estimator::mekf::measurement_update::{InnovationGate, CHI_SQUARE_3DOF_999};
use ads_gateway::units::ARCSEC;
use estimator_calibration_support::*;
use nalgebra::{Matrix3, Vector3};

fn tuning(bias_rw: f64) -> CalibrationFilterTuning {
    CalibrationFilterTuning {
        noise: SingleAxisNoise {
            star_tracker_sigma: 0.33 * ARCSEC,
            angle_random_walk: 0.001 * ARCSEC * 128f64.sqrt(),
            rate_random_walk: bias_rw * ARCSEC,
        },
        parameter_random_walk: 0.0,
        initial_bias_sigma: 2.0 * ARCSEC,
        initial_misalignment_sigma: 60.0 * ARCSEC,
        initial_scale_sigma: 0.01,
        gate: InnovationGate {
            chi_square_threshold: CHI_SQUARE_3DOF_999,
        },
        covariance_step: 0.125,
    }
}

#[test]
fn direct_filter_on_the_paper_scenario() {
    for seed in [1u64, 2, 3] {
        let sim = load("paper.toml", seed);
        let start = sim.vehicle_start_us() as f64 * 1e-6;
        let truth_delta = Vector3::from(sim.scenario().imu.misalignment_arcsec) * ARCSEC;
        let truth_m = sim.scenario().imu.scale_error;
        let mut input = FilterInput::new(
            CalibrationFilter::new(GyroModel::Paper, tuning(3e-4)),
            sim.scenario().imu.period_s,
        );
        let mut next_report = 100.0;
        for (_, event) in events(&sim, &Matrix3::identity()) {
            match event {
                Event::Imu(s) => input.push_imu(s.tov, &s.dtheta_g),
                Event::Star(m) => {
                    if m.valid && m.num_stars >= 3 {
                        input.push_star(m.tov, &m.q_inertial_to_sensor)
                    }
                    if m.tov - start >= next_report {
                        next_report += 100.0;
                        let g = input.filter.gyro();
                        let p = input.filter.parameter_covariance();
                        let sd = Vector3::from_fn(|k, _| p[(k, k)].sqrt()) / ARCSEC;
                        println!(
                            "seed {seed} t {:.0}: Δ err {:.3?}″ σ {:.3?}″, m err {:.6} % σ {:.6} %",
                            m.tov - start,
                            (g.misalignment - truth_delta) / ARCSEC,
                            sd,
                            (g.scale_error - truth_m) * 100.0,
                            p[(3, 3)].sqrt() * 100.0
                        );
                    }
                }
            }
        }
        println!("{:?}", input.counts);
    }
}
