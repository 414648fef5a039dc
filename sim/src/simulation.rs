//! One run's complete truth: scenario + seed → trajectory, bias realisation,
//! IMU and star-tracker models, orbit, and the random streams for noise.
//!
//! Randomness is a ChaCha20 generator seeded with the run's seed, split
//! into independent streams (`set_stream`) per concept, so that e.g. the
//! star-tracker settings never change the gyro noise sequence:
//! stream 1 bias random walk (drawn here, at construction), 2 IMU noise,
//! 3 star-tracker noise, 4 star-tracker timing (jitter, number of stars).
//! Rebuilding a `Simulation` from the same scenario text and seed — as
//! `score` does from truth.json — gives the same truth bit for bit.

use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;

use crate::bias_model::BiasModel;
use crate::error::SimError;
use crate::imu_model::ImuModel;
use crate::orbit::{roll_yaw_pitch_312, CircularOrbit};
use crate::scenario::{Scenario, ScenarioFile};
use crate::star_tracker_model::StarTrackerModel;
use crate::trajectory::Trajectory;
use crate::units::US_PER_S;

/// Random stream numbers (see the module docs).
pub const STREAM_BIAS: u64 = 1;
pub const STREAM_IMU_NOISE: u64 = 2;
pub const STREAM_STAR_NOISE: u64 = 3;
pub const STREAM_STAR_TIMING: u64 = 4;

/// A seeded generator on one stream.
pub fn rng_stream(seed: u64, stream: u64) -> ChaCha20Rng {
    let mut rng = ChaCha20Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// The truth of one run.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub file: ScenarioFile,
    pub trajectory: Trajectory,
    pub bias: BiasModel,
    pub imu: ImuModel,
    /// Head 1 of the star tracker (the only one without `heads`).
    pub star_tracker: StarTrackerModel,
    /// Heads 2 and 3, when the scenario has them.
    pub other_star_heads: Vec<StarTrackerModel>,
    pub orbit: CircularOrbit,
}

/// Everything true at one instant, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRecord {
    pub t_run: f64,
    pub t_vehicle: f64,
    pub q_inertial_to_body: UnitQuaternion<f64>,
    pub omega_body: Vector3<f64>,
    pub omega_dot_body: Vector3<f64>,
    /// (1 + m)·S^Δ·b^g in G (rad/s): what the estimator's bias estimates.
    pub bias_g: Vector3<f64>,
    /// Roll, yaw, pitch (rad) of B with respect to the orbital frame, 3-1-2.
    pub roll_yaw_pitch_orbital: [f64; 3],
}

impl Simulation {
    /// Build the truth of a checked scenario.
    pub fn new(file: ScenarioFile) -> Result<Self, SimError> {
        let scenario = &file.scenario;
        let trajectory = Trajectory::from_scenario(scenario).map_err(|e| e.in_file(&file.path))?;
        let mut bias_rng = rng_stream(scenario.seed, STREAM_BIAS);
        let bias = BiasModel::new(&scenario.imu.bias, scenario.duration_s, &mut bias_rng);
        Ok(Self {
            imu: ImuModel::new(&scenario.imu),
            star_tracker: StarTrackerModel::new(&scenario.star_tracker),
            other_star_heads: (1..StarTrackerModel::head_count(&scenario.star_tracker))
                .map(|h| StarTrackerModel::head(&scenario.star_tracker, h))
                .collect(),
            orbit: CircularOrbit::new(&scenario.orbit),
            trajectory,
            bias,
            file,
        })
    }

    pub fn scenario(&self) -> &Scenario {
        &self.file.scenario
    }

    pub fn seed(&self) -> u64 {
        self.file.scenario.seed
    }

    pub fn duration(&self) -> f64 {
        self.file.scenario.duration_s
    }

    /// Vehicle time of the run start (µs).
    pub fn vehicle_start_us(&self) -> u64 {
        self.file.scenario.vehicle_start_us()
    }

    /// Vehicle time (s) of a run time.
    pub fn vehicle_time(&self, t_run: f64) -> f64 {
        self.vehicle_start_us() as f64 / US_PER_S + t_run
    }

    /// Number of IMU samples: n = 1..=count, sample n valid at n·T_q.
    pub fn imu_sample_count(&self) -> u64 {
        (self.duration() / self.imu.period + 1e-9).floor() as u64
    }

    /// The truth at run time `t_run`.
    pub fn truth(&self, t_run: f64) -> TruthRecord {
        let state = self.trajectory.state(t_run);
        let t_vehicle = self.vehicle_time(t_run);
        let q_orbital = self.orbit.q_inertial_to_orbital(t_vehicle);
        TruthRecord {
            t_run,
            t_vehicle,
            q_inertial_to_body: state.q_inertial_to_body,
            omega_body: state.omega_body,
            omega_dot_body: state.omega_dot_body,
            bias_g: self.imu.bias_in_g(&self.bias, t_run),
            roll_yaw_pitch_orbital: roll_yaw_pitch_312(&q_orbital, &state.q_inertial_to_body),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::Rng;
    use std::path::Path;

    #[test]
    fn streams_are_independent_and_reproducible() {
        let a: Vec<u32> = (0..4).map(|_| rng_stream(7, 2).random()).collect();
        let mut r = rng_stream(7, 2);
        let b: Vec<u32> = (0..4).map(|_| r.random()).collect();
        let mut s = rng_stream(7, 3);
        let c: Vec<u32> = (0..4).map(|_| s.random()).collect();
        assert_eq!(a[0], b[0]);
        assert_ne!(b, c);
    }

    #[test]
    fn same_scenario_and_seed_give_the_same_truth() {
        let text = "name = \"t\"\nduration_s = 30\n[imu.bias]\nrandom_walk_arcsec_s_per_sqrt_s = 0.01\n[[segment]]\nkind = \"hold\"\n";
        let f = ScenarioFile::parse(text, Path::new("t.toml")).unwrap();
        let a = Simulation::new(f.clone()).unwrap();
        let b = Simulation::new(f.clone()).unwrap();
        assert_eq!(a.truth(17.3), b.truth(17.3));
        let c = Simulation::new(f.with_overrides(Some(2), None).unwrap()).unwrap();
        assert_ne!(a.truth(17.3).bias_g, c.truth(17.3).bias_g);
        assert_eq!(a.imu_sample_count(), 30 * 128);
    }
}
