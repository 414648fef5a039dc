//! The IMU: measured quasi-coordinate increments per the paper's eq. (1),
//!
//!   i^ω_m,s = Int(t_s, T_q, ω^g_m) + δ^n_s,   ω^g_m = (1 + m)·S^Δ·(ω + b^g),
//!
//! with S^Δ = exp([Δ×]) the exact rotation of rotation vector Δ (≈ I + [Δ×]),
//! m and Δ constant over a run. Sample n (n = 1, 2, …) integrates over
//! [(n − 1)·T_q, n·T_q] in run time and is valid at its end. Because m and S^Δ
//! are constant, Int(ω^g_m) = (1 + m)·S^Δ·(∫ω dt + ∫b^g dt): ∫ω by
//! Gauss–Legendre on the analytic truth rate, split at the trajectory's
//! breakpoints (error far below 1e-6 arcsec: see the tests), ∫b^g exactly.
//! δ^n_s is white, σ per axis per sample. Quantisation to the DBC resolution
//! carries the remainder into the next sample, as an integrating gyro does,
//! so the sum of increments never drifts from the sum of true angles by more
//! than half an LSB.

use nalgebra::{Rotation3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

use crate::bias_model::BiasModel;
use crate::quadrature::GaussLegendre;
use crate::scenario::ImuConfig;
use crate::trajectory::Trajectory;
use crate::units::{arcsec_to_rad, rad_to_arcsec};

/// Gauss–Legendre points per breakpoint-free piece of an IMU interval.
pub const QUADRATURE_POINTS: usize = 8;

/// The constant error model of the IMU.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuModel {
    pub period: f64,
    /// 1 + m.
    pub scale: f64,
    /// S^Δ: body/tracker basis → IMU basis G.
    pub s_delta: Rotation3<f64>,
    pub noise_sigma_rad: f64,
    rule: GaussLegendre,
}

impl ImuModel {
    pub fn new(config: &ImuConfig) -> Self {
        let delta = Vector3::from(config.misalignment_arcsec).map(arcsec_to_rad);
        Self {
            period: config.period_s,
            scale: 1.0 + config.scale_error,
            s_delta: Rotation3::new(delta),
            noise_sigma_rad: arcsec_to_rad(config.noise_arcsec),
            rule: GaussLegendre::new(QUADRATURE_POINTS),
        }
    }

    /// Run time at the end of sample n's interval (its time of validity).
    pub fn sample_time(&self, n: u64) -> f64 {
        n as f64 * self.period
    }

    /// ∫ ω_body dt over [a, b] (rad), split at the trajectory's breakpoints.
    pub fn integrate_rate(
        &self,
        trajectory: &Trajectory,
        a: f64,
        b: f64,
        rule: &GaussLegendre,
    ) -> Vector3<f64> {
        let v = rule.integrate_piecewise(a, b, trajectory.breakpoints_within(a, b), |t| {
            let w = trajectory.state(t).omega_body;
            [w.x, w.y, w.z]
        });
        Vector3::from(v)
    }

    /// The noise-free measured increment of sample n in G (rad).
    pub fn exact_increment(
        &self,
        trajectory: &Trajectory,
        bias: &BiasModel,
        n: u64,
    ) -> Vector3<f64> {
        self.exact_increment_with(trajectory, bias, n, &self.rule)
    }

    /// As [`Self::exact_increment`] with another quadrature rule (for tests).
    pub fn exact_increment_with(
        &self,
        trajectory: &Trajectory,
        bias: &BiasModel,
        n: u64,
        rule: &GaussLegendre,
    ) -> Vector3<f64> {
        let (a, b) = (self.sample_time(n - 1), self.sample_time(n));
        let body = self.integrate_rate(trajectory, a, b, rule) + bias.integral(a, b);
        self.s_delta * body * self.scale
    }

    /// The bias as it appears in the measured rate, (1 + m)·S^Δ·b^g, in G (rad/s):
    /// the quantity the estimator's observer estimates.
    pub fn bias_in_g(&self, bias: &BiasModel, t: f64) -> Vector3<f64> {
        self.s_delta * bias.value(t) * self.scale
    }
}

/// One IMU sample as it goes on the bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuMeasurement {
    /// Sample number n ≥ 1 (valid at n·T_q run time).
    pub n: u64,
    /// Increment before quantisation: exact + noise (arcsec, G).
    pub increment_arcsec: [f64; 3],
    /// Raw DBC value per axis (units of the LSB).
    pub raw: [i64; 3],
}

/// Turns exact increments into noisy, quantised bus values (stateful:
/// the quantisation remainder is carried to the next sample).
#[derive(Debug, Clone, PartialEq)]
pub struct IncrementQuantizer {
    lsb_arcsec: f64,
    carry_remainder: bool,
    carry_arcsec: [f64; 3],
}

impl IncrementQuantizer {
    /// `carry_remainder` false rounds each sample on its own (the codec's rounding).
    pub fn new(lsb_arcsec: f64, carry_remainder: bool) -> Self {
        Self {
            lsb_arcsec,
            carry_remainder,
            carry_arcsec: [0.0; 3],
        }
    }

    pub fn quantize(&mut self, increment_arcsec: [f64; 3]) -> [i64; 3] {
        let mut raw = [0i64; 3];
        for k in 0..3 {
            let wanted = increment_arcsec[k] + self.carry_arcsec[k];
            let q = (wanted / self.lsb_arcsec).round();
            raw[k] = q as i64;
            if self.carry_remainder {
                self.carry_arcsec[k] = wanted - q * self.lsb_arcsec;
            }
        }
        raw
    }
}

/// Draw white increment noise (arcsec) for one sample.
pub fn increment_noise_arcsec(model: &ImuModel, rng: &mut impl Rng) -> [f64; 3] {
    let sigma = rad_to_arcsec(model.noise_sigma_rad);
    [0; 3].map(|_| sigma * rng.sample::<f64, _>(StandardNormal))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::scenario::{BiasConfig, ScenarioFile};
    use approx::assert_abs_diff_eq;
    use rand::SeedableRng;
    use rand_chacha::ChaCha20Rng;
    use std::path::Path;

    fn setup() -> (ImuModel, Trajectory, BiasModel) {
        let text = r#"
name = "t"
duration_s = 60
[imu]
scale_error = 0.005
misalignment_arcsec = [20, -15, 30]
[imu.bias]
constant_arcsec_s = [0.5, -0.3, 0.8]
random_walk_arcsec_s_per_sqrt_s = 0.001
sinusoid_amplitude_arcsec_s = [0.05, 0.05, 0.05]
[[segment]]
kind = "scan"
duration_s = 20
axis = [1, 0, 0]
rate_deg_s = 0.9
turn_axis = [0, 0, 1]
turn_rate_deg_s = 0.4
ramp_s = 5
[[segment]]
kind = "slew"
axis = [0.3, 1, -0.2]
angle_deg = 60
peak_rate_deg_s = 5
max_accel_deg_s2 = 2
[[segment]]
kind = "hold"
"#;
        let s = ScenarioFile::parse(text, Path::new("t.toml"))
            .unwrap()
            .scenario;
        let traj = Trajectory::from_scenario(&s).unwrap();
        let bias = BiasModel::new(
            &s.imu.bias,
            s.duration_s,
            &mut ChaCha20Rng::seed_from_u64(1),
        );
        (ImuModel::new(&s.imu), traj, bias)
    }

    #[test]
    fn quadrature_error_is_far_below_a_microarcsecond() {
        let (imu, traj, bias) = setup();
        // Reference: 16 points on each quarter of every piece.
        let fine = GaussLegendre::new(16);
        let mut worst: f64 = 0.0;
        for n in (1..=60 * 128).step_by(7) {
            let (a, b) = (imu.sample_time(n - 1), imu.sample_time(n));
            let mut cuts: Vec<f64> = traj.breakpoints_within(a, b).to_vec();
            cuts.extend((1..4).map(|q| a + (b - a) * f64::from(q) / 4.0));
            cuts.sort_by(f64::total_cmp);
            let reference = Vector3::from(fine.integrate_piecewise(a, b, &cuts, |t| {
                let w = traj.state(t).omega_body;
                [w.x, w.y, w.z]
            }));
            let reference = imu.s_delta * (reference + bias.integral(a, b)) * imu.scale;
            let got = imu.exact_increment(&traj, &bias, n);
            worst = worst.max(rad_to_arcsec((got - reference).amax()));
        }
        println!("worst quadrature error {worst:.3e} arcsec");
        assert!(worst < 1e-6, "worst quadrature error {worst:e} arcsec");
    }

    #[test]
    fn increment_of_a_constant_rate_is_rate_times_period() {
        let text = "name = \"t\"\nduration_s = 10\n[[segment]]\nkind = \"spline\"\naxis = [0, 0, 1]\nrate_knots = [[0, 2], [10, 2]]\n";
        let s = ScenarioFile::parse(text, Path::new("t.toml"))
            .unwrap()
            .scenario;
        let traj = Trajectory::from_scenario(&s).unwrap();
        let bias = BiasModel::new(
            &BiasConfig::default(),
            10.0,
            &mut ChaCha20Rng::seed_from_u64(1),
        );
        let imu = ImuModel::new(&s.imu);
        let inc = imu.exact_increment(&traj, &bias, 100);
        assert_abs_diff_eq!(rad_to_arcsec(inc.z), 2.0 * 3600.0 / 128.0, epsilon = 1e-9);
        assert_abs_diff_eq!(inc.x, 0.0);
    }

    #[test]
    fn misalignment_and_scale_enter_as_the_paper_writes() {
        let (imu, traj, bias) = setup();
        let n = 1000;
        let (a, b) = (imu.sample_time(n - 1), imu.sample_time(n));
        let body = imu.integrate_rate(&traj, a, b, &GaussLegendre::new(8)) + bias.integral(a, b);
        let delta = Vector3::new(20.0, -15.0, 30.0).map(arcsec_to_rad);
        // First order: (1 + m)(I + [Δ×]) v; the exact rotation differs by
        // the second-order term, at most |Δ|²/2·|v|.
        let first_order = (body + delta.cross(&body)) * 1.005;
        let got = imu.exact_increment(&traj, &bias, n);
        let second_order = 0.5 * delta.norm_squared() * body.norm() * 1.005;
        assert!((got - first_order).norm() <= second_order * (1.0 + 1e-6));
        assert!((got - first_order).norm() >= 0.1 * second_order);
        let from_quaternion =
            nalgebra::UnitQuaternion::from_scaled_axis(delta).to_rotation_matrix();
        assert_abs_diff_eq!(
            (imu.s_delta.matrix() - from_quaternion.matrix()).amax(),
            0.0,
            epsilon = 1e-16
        );
    }

    #[test]
    fn carried_quantisation_never_drifts() {
        let mut q = IncrementQuantizer::new(5e-5, true);
        let mut exact_sum = [0.0; 3];
        let mut raw_sum = [0i64; 3];
        let mut rng = ChaCha20Rng::seed_from_u64(5);
        for _ in 0..100_000 {
            let x = [0; 3].map(|_| rng.random_range(-3.0..3.0) * 1e-3 + 1.234_567e-4);
            let r = q.quantize(x);
            for k in 0..3 {
                exact_sum[k] += x[k];
                raw_sum[k] += r[k];
            }
        }
        for k in 0..3 {
            let err = raw_sum[k] as f64 * 5e-5 - exact_sum[k];
            assert!(err.abs() <= 0.5 * 5e-5 + 1e-12, "axis {k}: {err}");
        }
    }

    #[test]
    fn uncarried_quantisation_rounds_each_sample() {
        let mut q = IncrementQuantizer::new(5e-5, false);
        assert_eq!(q.quantize([1.2e-4, -1.3e-4, 2.5e-5 * 0.99]), [2, -3, 0]);
        assert_eq!(q.quantize([1.2e-4, -1.3e-4, 0.0]), [2, -3, 0]);
    }
}
