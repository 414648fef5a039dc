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
//!
//! The full gyro model (Pittelkau 2001's nine parameters of M; an option,
//! off by default) generalises the paper's (1 + m)·S^Δ to
//!
//!   ω^g_m = M·(ω + b^g),  M = (I + D + L)·(1 + m)·S^Δ,
//!
//! with D = diag(per-axis scale errors) and L = [[0,0,0],[a,0,0],[b,c,0]]
//! the non-orthogonality of the triad. When D = L = 0 the arithmetic is the
//! paper model's, operation for operation, so the frames are byte-identical.
//!
//! A thermal drift of the misalignment, Δ(t) = Δ + A·sin(2πt/P + φ), makes M
//! time-varying. M is then taken at each sample's mid-time: the error of
//! that against the exact ∫M(t)(ω + b)dt is ≈ |Ṁ|·|ω̇|·T_q³/12 plus
//! |M̈|·|ω|·T_q³/24, below 1e-11 arcsec per sample for a drift of a few
//! arcsec per orbit and the rates of the scenarios (see the test).

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

use crate::bias_model::BiasModel;
use crate::quadrature::GaussLegendre;
use crate::scenario::{ImuConfig, MisalignmentDriftConfig};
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
    /// I + D + L of the full model; None when D = L = 0 (the paper's model).
    pub triad: Option<Matrix3<f64>>,
    /// Δ (rad) at run time 0 without drift, and the drift if there is one.
    delta: Vector3<f64>,
    drift: Option<MisalignmentDrift>,
    pub noise_sigma_rad: f64,
    rule: GaussLegendre,
}

/// Δ(t) − Δ = A·sin(2πt/P + φ), in rad.
#[derive(Debug, Clone, PartialEq)]
pub struct MisalignmentDrift {
    amplitude: Vector3<f64>,
    angular_frequency: f64,
    phase: Vector3<f64>,
}

impl MisalignmentDrift {
    /// None when the configured amplitude is zero.
    pub fn new(config: &MisalignmentDriftConfig) -> Option<Self> {
        config.is_active().then(|| Self {
            amplitude: Vector3::from(config.amplitude_arcsec).map(arcsec_to_rad),
            angular_frequency: 2.0 * std::f64::consts::PI / config.period_s,
            phase: Vector3::from(config.phase_deg).map(f64::to_radians),
        })
    }

    /// Δ(t) − Δ (rad).
    pub fn offset(&self, t: f64) -> Vector3<f64> {
        let w = self.angular_frequency;
        Vector3::from_fn(|k, _| self.amplitude[k] * (w * t + self.phase[k]).sin())
    }
}

/// I + D + L from the configured per-axis scale errors and non-orthogonality.
pub fn triad_matrix(
    scale_error_per_axis: [f64; 3],
    nonorthogonality_arcsec: [f64; 3],
) -> Matrix3<f64> {
    let [sx, sy, sz] = scale_error_per_axis;
    let [a, b, c] = nonorthogonality_arcsec.map(arcsec_to_rad);
    Matrix3::new(1.0 + sx, 0.0, 0.0, a, 1.0 + sy, 0.0, b, c, 1.0 + sz)
}

impl ImuModel {
    pub fn new(config: &ImuConfig) -> Self {
        let delta = Vector3::from(config.misalignment_arcsec).map(arcsec_to_rad);
        let full_model = config.scale_error_per_axis.iter().any(|v| *v != 0.0)
            || config.nonorthogonality_arcsec.iter().any(|v| *v != 0.0);
        Self {
            period: config.period_s,
            scale: 1.0 + config.scale_error,
            s_delta: Rotation3::new(delta),
            triad: full_model
                .then(|| triad_matrix(config.scale_error_per_axis, config.nonorthogonality_arcsec)),
            delta,
            drift: MisalignmentDrift::new(&config.misalignment_drift),
            noise_sigma_rad: arcsec_to_rad(config.noise_arcsec),
            rule: GaussLegendre::new(QUADRATURE_POINTS),
        }
    }

    /// Δ(t) (rad): the configured Δ plus the thermal drift, if any.
    pub fn misalignment_at(&self, t: f64) -> Vector3<f64> {
        match &self.drift {
            Some(drift) => self.delta + drift.offset(t),
            None => self.delta,
        }
    }

    /// S^Δ(t).
    pub fn s_delta_at(&self, t: f64) -> Rotation3<f64> {
        match &self.drift {
            Some(_) => Rotation3::new(self.misalignment_at(t)),
            None => self.s_delta,
        }
    }

    /// M(t) = (I + D + L)·(1 + m)·S^Δ(t): body rate + bias → measured rate in G.
    pub fn gyro_matrix_at(&self, t: f64) -> Matrix3<f64> {
        let m = self.s_delta_at(t).into_inner() * self.scale;
        match &self.triad {
            Some(triad) => triad * m,
            None => m,
        }
    }

    /// M applied to a body-basis vector at run time t, with the paper model's
    /// arithmetic when D = L = 0 and there is no drift.
    fn apply_gyro_matrix(&self, t: f64, body: Vector3<f64>) -> Vector3<f64> {
        let in_g = self.s_delta_at(t) * body * self.scale;
        match &self.triad {
            Some(triad) => triad * in_g,
            None => in_g,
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
        self.apply_gyro_matrix(0.5 * (a + b), body)
    }

    /// The bias as it appears in the measured rate, M·b^g ((1 + m)·S^Δ·b^g in
    /// the paper's model), in G (rad/s): the quantity the estimator's observer estimates.
    pub fn bias_in_g(&self, bias: &BiasModel, t: f64) -> Vector3<f64> {
        self.apply_gyro_matrix(t, bias.value(t))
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
        setup_with("", 0.001)
    }

    /// The test scenario with more `[imu]` lines and a random-walk density.
    fn setup_with(imu_lines: &str, random_walk: f64) -> (ImuModel, Trajectory, BiasModel) {
        let text = format!(
            r#"
name = "t"
duration_s = 60
[imu]
scale_error = 0.005
misalignment_arcsec = [20, -15, 30]
{imu_lines}
[imu.bias]
constant_arcsec_s = [0.5, -0.3, 0.8]
random_walk_arcsec_s_per_sqrt_s = {random_walk}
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
"#
        );
        let s = ScenarioFile::parse(&text, Path::new("t.toml"))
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
    fn full_model_is_the_interface_matrix_times_the_paper_model() {
        let lines =
            "scale_error_per_axis = [3e-4, -2e-4, 5e-4]\nnonorthogonality_arcsec = [10, -20, 30]";
        let (full, traj, bias) = setup_with(lines, 0.001);
        let (paper, _, _) = setup();
        assert!(paper.triad.is_none());
        let a = arcsec_to_rad(1.0);
        let triad = Matrix3::new(
            1.0003,
            0.0,
            0.0, //
            10.0 * a,
            0.9998,
            0.0, //
            -20.0 * a,
            30.0 * a,
            1.0005,
        );
        assert_abs_diff_eq!((full.triad.unwrap() - triad).amax(), 0.0, epsilon = 1e-15);
        let expected_m = triad * paper.s_delta.matrix() * 1.005;
        assert_abs_diff_eq!(
            (full.gyro_matrix_at(7.0) - expected_m).amax(),
            0.0,
            epsilon = 1e-15
        );
        for n in [1, 500, 3000, 7000] {
            let want = triad * paper.exact_increment(&traj, &bias, n);
            let got = full.exact_increment(&traj, &bias, n);
            assert_abs_diff_eq!((got - want).amax(), 0.0, epsilon = 1e-18);
        }
        let t = 12.3;
        let want = triad * paper.bias_in_g(&bias, t);
        assert_abs_diff_eq!(
            (full.bias_in_g(&bias, t) - want).amax(),
            0.0,
            epsilon = 1e-18
        );
    }

    #[test]
    fn drifting_misalignment_follows_its_sinusoid_and_is_integrated_exactly() {
        let lines = "[imu.misalignment_drift]\namplitude_arcsec = [3, -2, 4]\nperiod_s = 60\nphase_deg = [0, 90, 200]";
        let (imu, traj, bias) = setup_with(lines, 0.0);
        let delta = Vector3::new(20.0, -15.0, 30.0);
        let at = |t: f64| rad_to_arcsec(1.0) * imu.misalignment_at(t);
        assert_abs_diff_eq!(
            (at(0.0) - delta - Vector3::new(0.0, -2.0, 4.0 * 200f64.to_radians().sin())).amax(),
            0.0,
            epsilon = 1e-9
        );
        assert_abs_diff_eq!(
            (at(15.0) - delta - Vector3::new(3.0, 0.0, 4.0 * 290f64.to_radians().sin())).amax(),
            0.0,
            epsilon = 1e-9
        );
        // Reference: ∫ M(t)(ω + b) dt by 16-point Gauss–Legendre on quarters.
        // A period of 60 s makes Ṁ ~100x faster than a drift over an orbit.
        let fine = GaussLegendre::new(16);
        let mut worst: f64 = 0.0;
        for n in (1..=60 * 128).step_by(11) {
            let (a, b) = (imu.sample_time(n - 1), imu.sample_time(n));
            let mut cuts: Vec<f64> = traj.breakpoints_within(a, b).to_vec();
            cuts.extend((1..4).map(|q| a + (b - a) * f64::from(q) / 4.0));
            cuts.sort_by(f64::total_cmp);
            let reference = Vector3::from(fine.integrate_piecewise(a, b, &cuts, |t| {
                let v = imu.gyro_matrix_at(t) * (traj.state(t).omega_body + bias.value(t));
                [v.x, v.y, v.z]
            }));
            let got = imu.exact_increment(&traj, &bias, n);
            worst = worst.max(rad_to_arcsec((got - reference).amax()));
        }
        println!("worst mid-time error of the drifting M {worst:.3e} arcsec");
        // Achieved ~1e-12 arcsec (bound of the module doc, with the 60-s period).
        assert!(worst < 1e-9, "worst error {worst:e} arcsec");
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
