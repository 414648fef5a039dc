//! `ads-sim bound`: the Cramér–Rao lower bound of the gyro calibration on a
//! scenario, from its rotation history and its configured sensor noises.
//!
//! Method: the Fisher information of the joint linearised problem, computed
//! as the covariance of the Kalman filter of the linear Gaussian error model
//! (for a linear Gaussian model the filter's covariance *is* the inverse
//! Fisher information, so this is the bound itself, not a Monte-Carlo
//! estimate; it costs one pass over the run instead of hundreds of batch
//! solutions). The state is x = [δθ, δb, δp]: attitude error (body, rad),
//! bias error (rad/s) and the calibration parameters p, with
//!
//!   δθ̇ = −[ω×]δθ − δb − G(ω)·δp + w_g,   δḃ = w_b,   δṗ = 0,
//!
//! the attitude error of integrating ω̂ = M̂⁻¹ω_m − b̂ against the truth ω(t)
//! (first order in the small M − I). G(ω) for the paper's model
//! p = (Δ, m): G = [−[ω×] | ω] (δω̂ = ω×δΔ − ω δm − δb); for the full model
//! p = the nine elements of δM: G = ωᵀ ⊗ I. w_g is the gyro's angle random
//! walk (σ_g² per increment of T_q: density σ_g²/T_q), w_b the bias random
//! walk (density σ_u², the scenario's `random_walk_arcsec_s_per_sqrt_s`).
//! Each valid star-tracker measurement at its time of validity observes
//! δθ + v, v ~ N(0, σ_a²I). The prior is diffuse (σ 1000× the result), so the
//! bound is the information of the data alone. Quantisation (LSB/√12 ≈
//! 1.4e-5″, far below σ_g) is left out; the bias's constant is part of δb
//! (diffuse prior), its thermal sinusoid has states of its own (below).
//!
//! The bound is that of all the data up to the run's end: a calibration
//! accepted at T is to be compared with the bound of the first T seconds,
//! `ads-sim bound --duration T` (nadir.toml's last calibration, accepted at
//! 1220 s: (0.062, 0.042, 0.057)″ against (0.051, 0.037, 0.053)″ at 1800 s).
//!
//! The bound depends on the seed only through the tracker's timing jitter
//! (µs): seeds 1–3 of a scenario give the same figures to many digits.
//!
//! # The thermal sinusoid
//! A scenario's bias may carry a sinusoid of known period P
//! (`sinusoid_period_s`, thermal, once per orbit) and amplitude a few
//! hundredths of ″/s. Its drift, 2πA/P (0.06″/s over 5926 s: 6.4e-5″/s²),
//! is no random walk of σ_u = 1e-4″/s^1.5 (that moves the bias by
//! σ_u√T = 1e-3″/s in T = 100 s, the sinusoid by 6.4e-3″/s), so the walk
//! alone does not contain it: a bound without it is that of a scenario
//! without the sinusoid. No estimator knows its amplitudes and phases, so
//! the bound of the scenario as generated takes them as unknowns with a
//! diffuse prior: δb_total = δb + sin(2πt/P)·δs_s + cos(2πt/P)·δs_c,
//! δṡ = 0 (6 states; the period is taken as known, which can only lower
//! the bound). `alignment_sigma_arcsec`/`scale_sigma_pct` are this bound;
//! `without_thermal` is the one that leaves the sinusoid out (the figures
//! before, for comparison). Without a sinusoid in the scenario both agree;
//! on nadir.toml they agree to four digits too: over a run of a fraction of
//! the period the sinusoid is a ramp and a curvature of the bias, which the
//! whole run pins down at almost no cost to the calibration.
//!
//! The full model's 9 elements E of δM are reported as Pittelkau's
//! parameters: per-axis scale E_ii, misalignment Δx = −E_12, Δy = E_02,
//! Δz = −E_01, and non-orthogonality a = E_10 + E_01, b = E_20 + E_02,
//! c = E_21 + E_12 (from δM = D + L + [Δ×] to first order; m is part of D).

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::Serialize;

use crate::simulation::{rng_stream, Simulation, STREAM_STAR_NOISE, STREAM_STAR_TIMING};
use crate::units::{arcsec_to_rad, rad_to_arcsec};

/// Propagation step between star-tracker measurements (s): at 5 deg/s the
/// second-order transition matrix errs by (ω·dt)³/6 ≈ 1e-8 of δθ per step.
pub const STEP_S: f64 = 0.05;

/// Which calibration parameters are estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum GyroModel {
    /// Δ (3) and m (1): the paper's.
    Paper,
    /// The 9 elements of M (Pittelkau 2001).
    Full,
}

impl GyroModel {
    fn parameters(self) -> usize {
        match self {
            Self::Paper => 4,
            Self::Full => 9,
        }
    }

    /// G(ω): the rate error per unit of each parameter (3 × parameters).
    fn sensitivity(self, omega: &Vector3<f64>) -> DMatrix<f64> {
        match self {
            Self::Paper => {
                let mut g = DMatrix::zeros(3, 4);
                g.view_mut((0, 0), (3, 3))
                    .copy_from(&(-omega.cross_matrix()));
                g.view_mut((0, 3), (3, 1)).copy_from(omega);
                g
            }
            Self::Full => {
                let mut g = DMatrix::zeros(3, 9);
                for i in 0..3 {
                    for j in 0..3 {
                        g[(i, 3 * i + j)] = omega[j];
                    }
                }
                g
            }
        }
    }
}

/// The bound of one scenario run (1σ).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationBound {
    pub scenario: String,
    pub seed: u64,
    pub duration_s: f64,
    pub star_measurements_used: u64,
    /// The paper's model: σ of Δ per axis (arcsec) and of m (%).
    pub alignment_sigma_arcsec: [f64; 3],
    pub scale_sigma_pct: f64,
    /// The full model: per-axis scale σ (ppm), misalignment σ (arcsec),
    /// non-orthogonality σ [a, b, c] (arcsec).
    pub full_scale_sigma_ppm: [f64; 3],
    pub full_alignment_sigma_arcsec: [f64; 3],
    pub full_nonorthogonality_sigma_arcsec: [f64; 3],
    /// The paper model's bound with the thermal sinusoid left out (module
    /// docs): σ of Δ (arcsec) and of m (%).
    pub without_thermal: PaperModelBound,
    pub method: &'static str,
}

/// The paper model's σ of Δ per axis (arcsec) and of m (%).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperModelBound {
    pub alignment_sigma_arcsec: [f64; 3],
    pub scale_sigma_pct: f64,
}

/// Noise densities of the error model, from the scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Noise {
    /// Angle random walk density (rad²/s).
    angle: f64,
    /// Bias random walk density (rad²/s³).
    bias: f64,
    /// Star-tracker variance per axis (rad²).
    star: f64,
    /// Angular frequency 2π/P of the bias's thermal sinusoid (rad/s), when
    /// the scenario has one and the bound takes its coefficients as
    /// unknowns.
    thermal: Option<f64>,
}

impl Noise {
    /// States of the thermal sinusoid's coefficients (0 or 6).
    fn thermal_states(&self) -> usize {
        if self.thermal.is_some() {
            6
        } else {
            0
        }
    }
}

fn noise(sim: &Simulation) -> Noise {
    let s = sim.scenario();
    let sigma_g = arcsec_to_rad(s.imu.noise_arcsec);
    let sigma_u = arcsec_to_rad(s.imu.bias.random_walk_arcsec_s_per_sqrt_s);
    let b = &s.imu.bias;
    let thermal = (b.sinusoid_amplitude_arcsec_s.iter().any(|a| *a != 0.0)
        && b.sinusoid_period_s > 0.0)
        .then(|| 2.0 * std::f64::consts::PI / b.sinusoid_period_s);
    Noise {
        angle: sigma_g * sigma_g / s.imu.period_s,
        bias: sigma_u * sigma_u,
        star: arcsec_to_rad(s.star_tracker.noise_arcsec).powi(2),
        thermal,
    }
}

/// Times of validity (run time) of the valid star-tracker measurements.
fn star_times(sim: &Simulation) -> Vec<f64> {
    let mut noise = rng_stream(sim.seed(), STREAM_STAR_NOISE);
    let mut timing = rng_stream(sim.seed(), STREAM_STAR_TIMING);
    // Bounded by the checked duration and tracker period (≤ 1.1e6).
    (0..sim.star_tracker.count(sim.duration()))
        .map(|k| {
            sim.star_tracker.measure(
                k,
                &sim.trajectory,
                sim.vehicle_start_us(),
                &mut noise,
                &mut timing,
            )
        })
        .filter(|m| m.valid)
        .map(|m| m.t_run)
        .collect()
}

/// The filter's covariance of the calibration parameters at the run's end.
fn parameter_covariance(sim: &Simulation, model: GyroModel, noise: &Noise) -> (DMatrix<f64>, u64) {
    let np = model.parameters();
    let cal = 6 + noise.thermal_states();
    let n = cal + np;
    // Diffuse prior: 0.01 rad, 1e-4 rad/s (bias and sinusoid coefficients),
    // 0.01 per parameter.
    let mut p = DMatrix::<f64>::zeros(n, n);
    for k in 0..n {
        p[(k, k)] = if k < 3 || k >= cal { 1e-4 } else { 1e-8 };
    }
    let mut t = 0.0;
    let mut used = 0u64;
    for tov in star_times(sim) {
        while t < tov - 1e-12 {
            let dt = (tov - t).min(STEP_S);
            propagate(sim, model, noise, &mut p, t, dt);
            t += dt;
        }
        update(&mut p, noise.star);
        used += 1;
    }
    (p.view((cal, cal), (np, np)).into_owned(), used)
}

/// P ← Φ P Φᵀ + Q over [t, t + dt], ω taken at the mid-point.
fn propagate(
    sim: &Simulation,
    model: GyroModel,
    noise: &Noise,
    p: &mut DMatrix<f64>,
    t: f64,
    dt: f64,
) {
    let n = p.nrows();
    let t_mid = t + 0.5 * dt;
    let omega = sim.trajectory.state(t_mid).omega_body;
    let mut f = DMatrix::<f64>::zeros(n, n);
    f.view_mut((0, 0), (3, 3))
        .copy_from(&(-omega.cross_matrix()));
    f.view_mut((0, 3), (3, 3))
        .copy_from(&(-Matrix3::identity()));
    // The sinusoid's bias error sin·δs_s + cos·δs_c enters like δb.
    if let Some(w) = noise.thermal {
        let (sin, cos) = (w * t_mid).sin_cos();
        f.view_mut((0, 6), (3, 3))
            .copy_from(&(-Matrix3::identity() * sin));
        f.view_mut((0, 9), (3, 3))
            .copy_from(&(-Matrix3::identity() * cos));
    }
    let cal = 6 + noise.thermal_states();
    let g = model.sensitivity(&omega);
    f.view_mut((0, cal), (3, n - cal)).copy_from(&(-g));
    let fdt = &f * dt;
    let phi = DMatrix::<f64>::identity(n, n) + &fdt + &fdt * &fdt * 0.5;
    let mut q = DMatrix::<f64>::zeros(n, n);
    for k in 0..3 {
        q[(k, k)] = noise.angle * dt + noise.bias * dt.powi(3) / 3.0;
        q[(k, k + 3)] = -noise.bias * dt * dt / 2.0;
        q[(k + 3, k)] = -noise.bias * dt * dt / 2.0;
        q[(k + 3, k + 3)] = noise.bias * dt;
    }
    *p = &phi * &*p * phi.transpose() + q;
}

/// Measurement update with z = δθ + v (Joseph form, symmetric).
fn update(p: &mut DMatrix<f64>, star_variance: f64) {
    let n = p.nrows();
    let mut h = DMatrix::<f64>::zeros(3, n);
    h.view_mut((0, 0), (3, 3)).fill_with_identity();
    let s = &h * &*p * h.transpose() + DMatrix::<f64>::identity(3, 3) * star_variance;
    let Some(s_inv) = s.try_inverse() else {
        return;
    };
    let k = &*p * h.transpose() * s_inv;
    let i_kh = DMatrix::<f64>::identity(n, n) - &k * &h;
    let joseph = &i_kh * &*p * i_kh.transpose() + &k * k.transpose() * star_variance;
    *p = (&joseph + joseph.transpose()) * 0.5;
}

fn sigmas(c: &DMatrix<f64>) -> DVector<f64> {
    c.diagonal().map(|v| v.max(0.0).sqrt())
}

/// Δ, a, b, c from the nine elements E (row-major) of δM: rows of T.
fn pittelkau_transform() -> DMatrix<f64> {
    let e = |i: usize, j: usize| 3 * i + j;
    let mut t = DMatrix::<f64>::zeros(9, 9);
    // Per-axis scale.
    for k in 0..3 {
        t[(k, e(k, k))] = 1.0;
    }
    // Δx = −E_12, Δy = E_02, Δz = −E_01.
    t[(3, e(1, 2))] = -1.0;
    t[(4, e(0, 2))] = 1.0;
    t[(5, e(0, 1))] = -1.0;
    // a = E_10 + E_01, b = E_20 + E_02, c = E_21 + E_12.
    for (row, (i, j)) in [(6, (1, 0)), (7, (2, 0)), (8, (2, 1))] {
        t[(row, e(i, j))] = 1.0;
        t[(row, e(j, i))] = 1.0;
    }
    t
}

/// The bound on a scenario run, both models.
pub fn calibration_bound(sim: &Simulation) -> CalibrationBound {
    let noise = noise(sim);
    let (paper, used) = parameter_covariance(sim, GyroModel::Paper, &noise);
    let (full, _) = parameter_covariance(sim, GyroModel::Full, &noise);
    let no_thermal = Noise {
        thermal: None,
        ..noise
    };
    let without_thermal = if noise.thermal.is_some() {
        sigmas(&parameter_covariance(sim, GyroModel::Paper, &no_thermal).0)
    } else {
        sigmas(&paper)
    };
    let t = pittelkau_transform();
    let full = sigmas(&(&t * full * t.transpose()));
    let paper = sigmas(&paper);
    let arcsec3 = |v: &DVector<f64>, k: usize| [0, 1, 2].map(|i| rad_to_arcsec(v[k + i]));
    CalibrationBound {
        scenario: sim.scenario().name.clone(),
        seed: sim.seed(),
        duration_s: sim.duration(),
        star_measurements_used: used,
        alignment_sigma_arcsec: arcsec3(&paper, 0),
        scale_sigma_pct: paper[3] * 100.0,
        full_scale_sigma_ppm: [0, 1, 2].map(|i| full[i] * 1e6),
        full_alignment_sigma_arcsec: arcsec3(&full, 3),
        full_nonorthogonality_sigma_arcsec: arcsec3(&full, 6),
        without_thermal: PaperModelBound {
            alignment_sigma_arcsec: arcsec3(&without_thermal, 0),
            scale_sigma_pct: without_thermal[3] * 100.0,
        },
        method: "Cramér-Rao bound of the joint linearised problem (attitude, bias random walk and thermal sinusoid coefficients, calibration): the Kalman covariance of the linear Gaussian error model with a diffuse prior, at the end of the run",
    }
}

impl CalibrationBound {
    /// One line per figure.
    pub fn table(&self) -> String {
        let f3 = |v: [f64; 3], d: usize| format!("({:.d$}, {:.d$}, {:.d$})", v[0], v[1], v[2]);
        format!(
            "{} seed {}: CRLB (1 sigma) after {} s, {} star-tracker measurements\n\
             paper model: alignment {} arcsec, scale {:.7} %\n\
             paper model, thermal sinusoid left out: alignment {} arcsec, scale {:.7} %\n\
             full model:  per-axis scale {} ppm, alignment {} arcsec, non-orthogonality {} arcsec\n",
            self.scenario,
            self.seed,
            self.duration_s,
            self.star_measurements_used,
            f3(self.alignment_sigma_arcsec, 4),
            self.scale_sigma_pct,
            f3(self.without_thermal.alignment_sigma_arcsec, 4),
            self.without_thermal.scale_sigma_pct,
            f3(self.full_scale_sigma_ppm, 3),
            f3(self.full_alignment_sigma_arcsec, 4),
            f3(self.full_nonorthogonality_sigma_arcsec, 4),
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::scenario::ScenarioFile;
    use std::path::Path;

    fn sim(star_noise: f64, gyro_noise: f64, walk: f64, segments: &str) -> Simulation {
        sim_with(star_noise, gyro_noise, walk, "", segments)
    }

    /// `bias`: more `[imu.bias]` lines.
    fn sim_with(
        star_noise: f64,
        gyro_noise: f64,
        walk: f64,
        bias: &str,
        segments: &str,
    ) -> Simulation {
        let text = format!(
            "name = \"t\"\nduration_s = 300\n[imu]\nnoise_arcsec = {gyro_noise}\n[imu.bias]\nrandom_walk_arcsec_s_per_sqrt_s = {walk}\n{bias}[star_tracker]\nnoise_arcsec = {star_noise}\n{segments}"
        );
        Simulation::new(ScenarioFile::parse(&text, Path::new("t.toml")).unwrap()).unwrap()
    }

    const TWO_AXES: &str = "[[segment]]\nkind = \"scan\"\nduration_s = 150\naxis = [1, 0, 0]\nrate_deg_s = 0.8\nturn_axis = [0, 1, 0]\nturn_rate_deg_s = 0.4\nramp_s = 10\n[[segment]]\nkind = \"scan\"\nduration_s = 150\naxis = [0, 0, 1]\nrate_deg_s = 0.8\nturn_axis = [0, 1, 0]\nturn_rate_deg_s = 0.3\nramp_s = 10\n";

    #[test]
    fn the_bound_scales_with_the_star_tracker_noise_alone() {
        let a = calibration_bound(&sim(0.33, 0.0, 0.0, TWO_AXES));
        let b = calibration_bound(&sim(0.66, 0.0, 0.0, TWO_AXES));
        for k in 0..3 {
            let ratio = b.alignment_sigma_arcsec[k] / a.alignment_sigma_arcsec[k];
            approx::assert_relative_eq!(ratio, 2.0, epsilon = 1e-3);
        }
        approx::assert_relative_eq!(b.scale_sigma_pct / a.scale_sigma_pct, 2.0, epsilon = 1e-3);
    }

    #[test]
    fn rotation_about_one_axis_leaves_the_alignment_about_it_unobservable() {
        let one_axis = "[[segment]]\nkind = \"spline\"\naxis = [0, 0, 1]\nrate_knots = [[0, 0], [10, 1], [290, 1], [300, 0]]\n";
        let b = calibration_bound(&sim(0.33, 0.001, 1e-4, one_axis));
        let rich = calibration_bound(&sim(0.33, 0.001, 1e-4, TWO_AXES));
        let [x, y, z] = b.alignment_sigma_arcsec;
        // Δ about the rotation axis does not change the measured rate's direction:
        // only the prior (0.01 rad = 2063") bounds it.
        // x, y: 2.2" (at a constant rate ω×δΔ looks like a bias error: only
        // the two ramps separate them), z: 2063".
        assert!(z > 1000.0, "{z}");
        assert!(x < 5.0 && y < 5.0, "{x} {y}");
        assert!(
            rich.alignment_sigma_arcsec.iter().all(|s| *s < 1.0),
            "{:?}",
            rich.alignment_sigma_arcsec
        );
    }

    /// The sinusoid's coefficients are unknowns: they can only add to the
    /// bound; without a sinusoid in the scenario nothing changes.
    #[test]
    fn an_unknown_thermal_sinusoid_can_only_raise_the_bound() {
        let plain = calibration_bound(&sim(0.33, 0.001, 1e-4, TWO_AXES));
        for k in 0..3 {
            approx::assert_relative_eq!(
                plain.alignment_sigma_arcsec[k],
                plain.without_thermal.alignment_sigma_arcsec[k],
                max_relative = 1e-15
            );
        }
        let thermal_bias =
            "sinusoid_amplitude_arcsec_s = [0.05, 0.04, 0.06]\nsinusoid_period_s = 5926\n";
        let b = calibration_bound(&sim_with(0.33, 0.001, 1e-4, thermal_bias, TWO_AXES));
        for k in 0..3 {
            approx::assert_relative_eq!(
                b.without_thermal.alignment_sigma_arcsec[k],
                plain.alignment_sigma_arcsec[k],
                max_relative = 1e-12
            );
            assert!(b.alignment_sigma_arcsec[k] >= plain.alignment_sigma_arcsec[k] * (1.0 - 1e-9));
        }
        assert!(b.scale_sigma_pct >= plain.scale_sigma_pct * (1.0 - 1e-9));
    }

    #[test]
    fn the_full_model_cannot_beat_the_paper_model_on_its_parameters() {
        let b = calibration_bound(&sim(0.33, 0.001, 1e-4, TWO_AXES));
        for k in 0..3 {
            assert!(b.full_alignment_sigma_arcsec[k] >= b.alignment_sigma_arcsec[k] * (1.0 - 1e-9));
        }
    }
}
