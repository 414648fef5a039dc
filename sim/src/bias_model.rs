//! The gyro bias b^g(t) of the paper's eq. (1), ω^g_m = (1 + m)·S^Δ·(ω + b^g),
//! and its exact integral over any interval.
//!
//! b^g(t) = c + w(t) + a ⊙ sin(Ω_b t + φ), per axis (rad/s, run time t):
//! - c: constant (the paper's components in [−1, 1] arcsec/s);
//! - w(t): rate random walk with density σ_u, realised at knots every Δ_k
//!   (w(0) = 0, w(t_{j+1}) − w(t_j) ~ N(0, σ_u² Δ_k)) joined by straight
//!   lines, so that its integral is exactly the trapezoid of each piece;
//! - a slow sinusoid (e.g. thermal, once per orbit), integrated in the
//!   cancellation-free form ∫_a^b sin(Ω t + φ) dt = (2/Ω)·sin(Ω m + φ)·sin(Ω h/2),
//!   m = (a + b)/2, h = b − a.
//!
//! After the last knot the random walk stays at its last value.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::StandardNormal;

use crate::scenario::BiasConfig;
use crate::units::{arcsec_to_rad, DEG};

/// b^g(t) with everything needed to evaluate and integrate it exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct BiasModel {
    constant: Vector3<f64>,
    knot_spacing: f64,
    /// Random-walk values at t = j·knot_spacing (rad/s); `knots[0]` = 0.
    knots: Vec<Vector3<f64>>,
    amplitude: Vector3<f64>,
    angular_frequency: f64,
    phase: Vector3<f64>,
}

fn arcsec3(v: &[f64; 3]) -> Vector3<f64> {
    Vector3::from(*v).map(arcsec_to_rad)
}

impl BiasModel {
    /// Draw the random walk for a run of `duration` seconds from `rng`.
    pub fn new(config: &BiasConfig, duration: f64, rng: &mut impl Rng) -> Self {
        let spacing = config.random_walk_knot_s;
        let count = (duration / spacing).ceil() as usize + 2;
        let step_sigma = arcsec_to_rad(config.random_walk_arcsec_s_per_sqrt_s) * spacing.sqrt();
        let mut knots = Vec::with_capacity(count);
        let mut walk = Vector3::zeros();
        knots.push(walk);
        for _ in 1..count {
            let step = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
            walk += step * step_sigma;
            knots.push(walk);
        }
        Self {
            constant: arcsec3(&config.constant_arcsec_s),
            knot_spacing: spacing,
            knots,
            amplitude: arcsec3(&config.sinusoid_amplitude_arcsec_s),
            angular_frequency: 2.0 * std::f64::consts::PI / config.sinusoid_period_s,
            phase: Vector3::from(config.sinusoid_phase_deg) * DEG,
        }
    }

    /// Knot interval index j with t ∈ [t_j, t_{j+1}), clamped to the table.
    fn knot_index(&self, t: f64) -> usize {
        let j = (t / self.knot_spacing).floor();
        if j <= 0.0 {
            0
        } else {
            (j as usize).min(self.knots.len() - 1)
        }
    }

    fn random_walk(&self, t: f64) -> Vector3<f64> {
        let last = self.knots.len() - 1;
        let j = self.knot_index(t);
        if j >= last || t <= 0.0 {
            return self.knots[j.min(last)];
        }
        let u = (t - j as f64 * self.knot_spacing) / self.knot_spacing;
        self.knots[j] * (1.0 - u) + self.knots[j + 1] * u
    }

    /// b^g(t) (rad/s).
    pub fn value(&self, t: f64) -> Vector3<f64> {
        let sinusoid = Vector3::from_fn(|i, _| {
            self.amplitude[i] * (self.angular_frequency * t + self.phase[i]).sin()
        });
        self.constant + self.random_walk(t) + sinusoid
    }

    /// ∫_a^b b^g(t) dt (rad), exact.
    pub fn integral(&self, a: f64, b: f64) -> Vector3<f64> {
        let h = b - a;
        let m = 0.5 * (a + b);
        let sinusoid = Vector3::from_fn(|i, _| {
            2.0 * self.amplitude[i] / self.angular_frequency
                * (self.angular_frequency * m + self.phase[i]).sin()
                * (0.5 * self.angular_frequency * h).sin()
        });
        self.constant * h + self.random_walk_integral(a, b) + sinusoid
    }

    /// Trapezoids of the straight pieces between knots.
    fn random_walk_integral(&self, a: f64, b: f64) -> Vector3<f64> {
        let mut total = Vector3::zeros();
        let mut left = a;
        let table_end = (self.knots.len() - 1) as f64 * self.knot_spacing;
        while left < b {
            let j = self.knot_index(left);
            // Rounding in left/spacing can put `left` just below a knot it sits on.
            let next_knot = [j + 1, j + 2]
                .map(|k| k as f64 * self.knot_spacing)
                .into_iter()
                .find(|&k| k > left)
                .filter(|&k| k <= table_end)
                .unwrap_or(b);
            let right = next_knot.min(b);
            total += (self.random_walk(left) + self.random_walk(right)) * (0.5 * (right - left));
            left = right;
        }
        total
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::quadrature::GaussLegendre;
    use approx::assert_abs_diff_eq;
    use rand::SeedableRng;
    use rand_chacha::ChaCha20Rng;

    fn model() -> BiasModel {
        let config = BiasConfig {
            constant_arcsec_s: [0.5, -0.3, 0.8],
            random_walk_arcsec_s_per_sqrt_s: 0.01,
            random_walk_knot_s: 0.5,
            sinusoid_amplitude_arcsec_s: [0.05, 0.1, 0.02],
            sinusoid_period_s: 7.0,
            sinusoid_phase_deg: [0.0, 90.0, 200.0],
        };
        BiasModel::new(&config, 20.0, &mut ChaCha20Rng::seed_from_u64(3))
    }

    #[test]
    fn integral_matches_fine_quadrature_across_knots() {
        let bias = model();
        let rule = GaussLegendre::new(10);
        let knots: Vec<f64> = (0..=60).map(|j| f64::from(j) * 0.5).collect();
        for &(a, b) in &[
            (0.0, 0.0078125),
            (0.3, 1.7),
            (4.99, 5.01),
            (19.0, 25.0),
            (3.2, 3.2000001),
        ] {
            let exact = bias.integral(a, b);
            let numeric = rule.integrate_piecewise(a, b, &knots, |t| {
                let v = bias.value(t);
                [v.x, v.y, v.z]
            });
            for k in 0..3 {
                assert_abs_diff_eq!(
                    exact[k],
                    numeric[k],
                    epsilon = 1e-18_f64.max(1e-13 * exact[k].abs())
                );
            }
        }
    }

    #[test]
    fn value_is_continuous_at_knots_and_starts_at_the_constant_plus_sinusoid() {
        let bias = model();
        let a = bias.value(2.5 - 1e-12);
        let b = bias.value(2.5 + 1e-12);
        assert_abs_diff_eq!((a - b).norm(), 0.0, epsilon = 1e-15);
        let at0 = bias.value(0.0);
        assert_abs_diff_eq!(at0.y, arcsec_to_rad(-0.3 + 0.1), epsilon = 1e-18);
    }

    #[test]
    fn random_walk_steps_have_the_configured_density() {
        let config = BiasConfig {
            random_walk_arcsec_s_per_sqrt_s: 0.02,
            random_walk_knot_s: 4.0,
            ..BiasConfig::default()
        };
        let bias = BiasModel::new(&config, 4.0 * 30000.0, &mut ChaCha20Rng::seed_from_u64(9));
        let steps: Vec<f64> = bias
            .knots
            .windows(2)
            .flat_map(|w| {
                let d = w[1] - w[0];
                [d.x, d.y, d.z]
            })
            .collect();
        let n = steps.len() as f64;
        let sigma = (steps.iter().map(|s| s * s).sum::<f64>() / n).sqrt();
        let expected = arcsec_to_rad(0.02) * 2.0;
        // The sample σ of n normals has relative standard error 1/sqrt(2n) (0.24 % here).
        assert_abs_diff_eq!(sigma / expected, 1.0, epsilon = 5.0 / (2.0 * n).sqrt());
    }
}
