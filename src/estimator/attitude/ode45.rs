//! Adaptive Dormand–Prince 5(4) integrator, "ODE45" (paper §3: Shampine 1986;
//! Mathews & Fink 1999), used to integrate σ̇ = F^σ(σ, ω̂(τ)) on each main
//! interval.
//!
//! - Coefficients: Dormand & Prince (1980), as used by Shampine (1986) and
//!   MATLAB's `ode45`: 7 stages, first same as last (FSAL), so an accepted step
//!   costs 6 evaluations of the right-hand side.
//! - Error control: the 5th-order solution is propagated (local
//!   extrapolation); the embedded 4th-order one gives the error estimate, in
//!   the RMS norm of e_i/(atol + rtol·max(|y_i|, |y_new,i|)) (Hairer, Nørsett &
//!   Wanner). A step is accepted when that norm is ≤ 1; the next step is
//!   h·clamp(safety·err^(−1/5), min_factor, max_factor), without growth right
//!   after a rejection.
//! - Dense output: Shampine's (1986) continuous extension of 4th order, the one
//!   in MATLAB's `ntrp45`: y(t0 + θh) = y0 + h Σ_i k_i b_i(θ), b_i a quartic in θ.
//!
//! The state is a fixed-size `SVector<f64, N>` and every buffer lives on the
//! stack: no heap allocation.

use nalgebra::SVector;
use thiserror::Error;

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;

const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
/// 5th-order weights (= the last row of A, hence FSAL).
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
/// 5th minus embedded 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// Continuous extension: b_i(θ) = Σ_p DENSE[i][p]·θ^(p+1) (Shampine 1986;
/// MATLAB `ntrp45`). Stage 2 has zero weight.
const DENSE: [[f64; 4]; 7] = [
    [1.0, -183.0 / 64.0, 37.0 / 12.0, -145.0 / 128.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 1500.0 / 371.0, -1000.0 / 159.0, 1000.0 / 371.0],
    [0.0, -125.0 / 32.0, 125.0 / 12.0, -375.0 / 64.0],
    [0.0, 9477.0 / 3392.0, -729.0 / 106.0, 25515.0 / 6784.0],
    [0.0, -11.0 / 7.0, 11.0 / 3.0, -55.0 / 28.0],
    [0.0, 3.0 / 2.0, -4.0, 5.0 / 2.0],
];

/// Tolerances and step-size controller settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ode45Options {
    /// Relative tolerance of the local error.
    pub rtol: f64,
    /// Absolute tolerance of the local error.
    pub atol: f64,
    /// First step; `None` = the Hairer–Wanner starting-step heuristic.
    pub initial_step: Option<f64>,
    /// Largest step.
    pub max_step: f64,
    /// Smallest step before giving up.
    pub min_step: f64,
    /// Safety factor of the step-size controller.
    pub safety: f64,
    /// Smallest step shrink factor.
    pub min_factor: f64,
    /// Largest step growth factor.
    pub max_factor: f64,
    /// Most steps per call.
    pub max_steps: u32,
}

impl Default for Ode45Options {
    fn default() -> Self {
        Ode45Options {
            rtol: 1e-6,
            atol: 1e-9,
            initial_step: None,
            max_step: f64::INFINITY,
            min_step: 1e-12,
            safety: 0.9,
            min_factor: 0.2,
            max_factor: 5.0,
            max_steps: 100_000,
        }
    }
}

/// Work done by one call.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Ode45Stats {
    /// Accepted steps.
    pub accepted: u32,
    /// Rejected steps.
    pub rejected: u32,
    /// Right-hand-side evaluations.
    pub evaluations: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Error)]
/// Why an integration failed.
pub enum Ode45Error {
    #[error("interval end {t_end} is before its start {t_start}")]
    /// The interval runs backwards.
    BackwardInterval {
        /// Start of the interval.
        t_start: f64,
        /// Its end, before the start.
        t_end: f64,
    },
    #[error("step size {h} below the minimum at t = {t}")]
    /// The controller wanted a step below `min_step`.
    StepTooSmall {
        /// Where.
        t: f64,
        /// The step it wanted.
        h: f64,
    },
    #[error("more than the allowed number of steps before t = {t}")]
    /// `max_steps` used up.
    TooManySteps {
        /// Where.
        t: f64,
    },
    #[error("non-finite state or derivative at t = {t}")]
    /// The state or its derivative is not finite.
    NonFinite {
        /// Where.
        t: f64,
    },
}

/// One accepted step with everything needed for dense output on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DenseStep<const N: usize> {
    /// Start of the step.
    pub t_start: f64,
    /// Step length.
    pub h: f64,
    /// State at the start.
    pub y_start: SVector<f64, N>,
    k: [SVector<f64, N>; 7],
}

impl<const N: usize> DenseStep<N> {
    /// End of the step.
    pub fn t_end(&self) -> f64 {
        self.t_start + self.h
    }

    /// The 4th-order continuous extension at t ∈ [t_start, t_end].
    pub fn eval(&self, t: f64) -> SVector<f64, N> {
        let theta = (t - self.t_start) / self.h;
        let mut sum = SVector::<f64, N>::zeros();
        for (ki, row) in self.k.iter().zip(DENSE.iter()) {
            let weight = theta * (row[0] + theta * (row[1] + theta * (row[2] + theta * row[3])));
            sum += ki * weight;
        }
        self.y_start + sum * self.h
    }
}

/// The result of one Dormand–Prince step from (t, y) with k1 = f(t, y).
struct TrialStep<const N: usize> {
    y_new: SVector<f64, N>,
    k: [SVector<f64, N>; 7],
}

fn dopri_step<const N: usize, F>(
    rhs: &mut F,
    t: f64,
    y: &SVector<f64, N>,
    k1: &SVector<f64, N>,
    h: f64,
) -> TrialStep<N>
where
    F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
{
    let k2 = rhs(t + C2 * h, &(y + k1 * (h * A21)));
    let k3 = rhs(t + C3 * h, &(y + (k1 * A31 + k2 * A32) * h));
    let k4 = rhs(t + C4 * h, &(y + (k1 * A41 + k2 * A42 + k3 * A43) * h));
    let k5 = rhs(
        t + C5 * h,
        &(y + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h),
    );
    let k6 = rhs(
        t + h,
        &(y + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h),
    );
    let y_new = y + (k1 * B1 + k3 * B3 + k4 * B4 + k5 * B5 + k6 * B6) * h;
    let k7 = rhs(t + h, &y_new);
    TrialStep {
        y_new,
        k: [*k1, k2, k3, k4, k5, k6, k7],
    }
}

/// RMS norm of the error estimate scaled by the tolerances.
fn error_norm<const N: usize>(
    step: &TrialStep<N>,
    y: &SVector<f64, N>,
    h: f64,
    opts: &Ode45Options,
) -> f64 {
    let k = &step.k;
    let err = (k[0] * E1 + k[2] * E3 + k[3] * E4 + k[4] * E5 + k[5] * E6 + k[6] * E7) * h;
    let mut sum = 0.0;
    for i in 0..N {
        let scale = opts.atol + opts.rtol * y[i].abs().max(step.y_new[i].abs());
        let r = err[i] / scale;
        sum += r * r;
    }
    (sum / N.max(1) as f64).sqrt()
}

fn scaled_norm<const N: usize>(
    v: &SVector<f64, N>,
    y: &SVector<f64, N>,
    opts: &Ode45Options,
) -> f64 {
    let mut sum = 0.0;
    for i in 0..N {
        let r = v[i] / (opts.atol + opts.rtol * y[i].abs());
        sum += r * r;
    }
    (sum / N.max(1) as f64).sqrt()
}

/// Hairer, Nørsett & Wanner's starting step (Solving ODEs I, II.4).
fn starting_step<const N: usize, F>(
    rhs: &mut F,
    t: f64,
    y: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    opts: &Ode45Options,
    stats: &mut Ode45Stats,
) -> f64
where
    F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
{
    let d0 = scaled_norm(y, y, opts);
    let d1 = scaled_norm(f0, y, opts);
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let f1 = rhs(t + h0, &(y + f0 * h0));
    stats.evaluations += 1;
    let d2 = scaled_norm(&(f1 - f0), y, opts) / h0;
    let h1 = if d1.max(d2) <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(0.2)
    };
    (100.0 * h0).min(h1)
}

/// Integrate y' = f(t, y) from `t_start` to `t_end` adaptively. `on_step` is
/// called with every accepted step, in order, for dense output.
pub fn integrate<const N: usize, F, C>(
    mut rhs: F,
    t_start: f64,
    y_start: SVector<f64, N>,
    t_end: f64,
    opts: &Ode45Options,
    mut on_step: C,
) -> Result<(SVector<f64, N>, Ode45Stats), Ode45Error>
where
    F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    C: FnMut(&DenseStep<N>),
{
    let mut stats = Ode45Stats::default();
    if t_end < t_start {
        return Err(Ode45Error::BackwardInterval { t_start, t_end });
    }
    if t_end <= t_start {
        return Ok((y_start, stats));
    }
    let mut t = t_start;
    let mut y = y_start;
    let mut k1 = rhs(t, &y);
    stats.evaluations += 1;
    let mut h = match opts.initial_step {
        Some(h) => h,
        None => starting_step(&mut rhs, t, &y, &k1, opts, &mut stats),
    }
    .min(opts.max_step);
    let mut just_rejected = false;
    loop {
        if stats.accepted + stats.rejected >= opts.max_steps {
            return Err(Ode45Error::TooManySteps { t });
        }
        // Land exactly on t_end; stretch a step by up to 1 % rather than
        // leave a sliver.
        let remaining = t_end - t;
        let last = h >= remaining * 0.99;
        if last {
            h = remaining;
        }
        if h < opts.min_step && !last {
            return Err(Ode45Error::StepTooSmall { t, h });
        }
        let trial = dopri_step(&mut rhs, t, &y, &k1, h);
        stats.evaluations += 6;
        let err = error_norm(&trial, &y, h, opts);
        if !err.is_finite() || !trial.y_new.iter().all(|v| v.is_finite()) {
            return Err(Ode45Error::NonFinite { t });
        }
        if err <= 1.0 {
            stats.accepted += 1;
            on_step(&DenseStep {
                t_start: t,
                h,
                y_start: y,
                k: trial.k,
            });
            t = if last { t_end } else { t + h };
            y = trial.y_new;
            k1 = trial.k[6];
            if last {
                return Ok((y, stats));
            }
            let growth = if err == 0.0 {
                opts.max_factor
            } else {
                (opts.safety * err.powf(-0.2)).clamp(opts.min_factor, opts.max_factor)
            };
            let growth = if just_rejected {
                growth.min(1.0)
            } else {
                growth
            };
            h = (h * growth).min(opts.max_step);
            just_rejected = false;
        } else {
            stats.rejected += 1;
            let shrink = (opts.safety * err.powf(-0.2)).clamp(opts.min_factor, 1.0);
            h *= shrink;
            just_rejected = true;
        }
    }
}

/// Integrate with `steps` equal steps and no error control (for
/// order-of-accuracy checks).
pub fn integrate_fixed<const N: usize, F>(
    mut rhs: F,
    t_start: f64,
    y_start: SVector<f64, N>,
    t_end: f64,
    steps: u32,
) -> SVector<f64, N>
where
    F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
{
    let h = (t_end - t_start) / steps.max(1) as f64;
    let mut y = y_start;
    let mut k1 = rhs(t_start, &y);
    for i in 0..steps.max(1) {
        let t = t_start + i as f64 * h;
        let trial = dopri_step(&mut rhs, t, &y, &k1, h);
        y = trial.y_new;
        k1 = trial.k[6];
    }
    y
}

#[cfg(test)]
// Exact float comparisons in the tests are of exactly representable values.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::estimator::attitude::mrp_kinematics::mrp_rate;
    use approx::assert_abs_diff_eq;
    use nalgebra::{Vector1, Vector3};

    /// y' = y cos t, y(0) = 1 ⇒ y = exp(sin t).
    fn scalar_rhs(t: f64, y: &Vector1<f64>) -> Vector1<f64> {
        y * t.cos()
    }

    #[test]
    fn tableau_is_consistent() {
        // Row sums equal the nodes; both weight sets sum to one; the dense
        // extension at θ = 1 reproduces the 5th-order weights.
        assert_abs_diff_eq!(A21, C2, epsilon = 1e-16);
        assert_abs_diff_eq!(A31 + A32, C3, epsilon = 1e-16);
        assert_abs_diff_eq!(A41 + A42 + A43, C4, epsilon = 1e-15);
        assert_abs_diff_eq!(A51 + A52 + A53 + A54, C5, epsilon = 1e-14);
        assert_abs_diff_eq!(A61 + A62 + A63 + A64 + A65, 1.0, epsilon = 1e-14);
        assert_abs_diff_eq!(B1 + B3 + B4 + B5 + B6, 1.0, epsilon = 1e-15);
        assert_abs_diff_eq!(E1 + E3 + E4 + E5 + E6 + E7, 0.0, epsilon = 1e-16);
        let b = [B1, 0.0, B3, B4, B5, B6, 0.0];
        for (row, bi) in DENSE.iter().zip(b) {
            assert_abs_diff_eq!(row.iter().sum::<f64>(), bi, epsilon = 1e-14);
        }
    }

    #[test]
    fn fifth_order_convergence_at_fixed_steps() {
        let exact = 2.0f64.sin().exp();
        let err =
            |n| (integrate_fixed(scalar_rhs, 0.0, Vector1::new(1.0), 2.0, n)[0] - exact).abs();
        let (e1, e2, e3) = (err(20), err(40), err(80));
        let ratio1 = e1 / e2;
        let ratio2 = e2 / e3;
        println!("fixed-step error ratios {ratio1:.2}, {ratio2:.2} (2^5 = 32)");
        assert!((ratio1.log2() - 5.0).abs() < 0.3, "ratio {ratio1}");
        assert!((ratio2.log2() - 5.0).abs() < 0.2, "ratio {ratio2}");
    }

    #[test]
    fn fifth_order_convergence_on_harmonic_oscillator() {
        // y'' = −y as a 2-vector: y = (sin t, cos t).
        let rhs = |_t: f64, y: &nalgebra::Vector2<f64>| nalgebra::Vector2::new(y[1], -y[0]);
        let t_end = 5.0f64;
        let exact = nalgebra::Vector2::new(t_end.sin(), t_end.cos());
        let err = |n| {
            (integrate_fixed(rhs, 0.0, nalgebra::Vector2::new(0.0, 1.0), t_end, n) - exact).norm()
        };
        let ratio = err(40) / err(80);
        println!("oscillator fixed-step error ratio {ratio:.2} (2^5 = 32)");
        assert!((ratio.log2() - 5.0).abs() < 0.2, "ratio {ratio}");
    }

    #[test]
    fn at_least_fifth_order_on_mrp_kinematics() {
        // Constant rate about e: σ(t) = e·tan(|ω|t/4) exactly. The leading
        // error coefficient is small for this problem, so the observed ratio
        // approaches 2^5 from above; the assertion is "order ≥ 5".
        let e = Vector3::new(0.48, 0.6, -0.64);
        let rate = 1.5;
        let t_end = 2.0;
        let exact = e * (rate * t_end / 4.0f64).tan();
        let rhs = |_t: f64, s: &Vector3<f64>| mrp_rate(s, &(e * rate));
        let err = |n| (integrate_fixed(rhs, 0.0, Vector3::zeros(), t_end, n) - exact).norm();
        let ratio = err(16) / err(32);
        println!("MRP fixed-step error ratio {ratio:.2}");
        assert!(ratio.log2() > 4.8, "ratio {ratio}");
    }

    #[test]
    fn adaptive_error_follows_tolerance() {
        let exact = 10.0f64.sin().exp();
        let mut previous_steps = 0;
        let mut previous_error = f64::INFINITY;
        for tol in [1e-5, 1e-8, 1e-11] {
            let opts = Ode45Options {
                rtol: tol,
                atol: tol,
                ..Ode45Options::default()
            };
            let (y, stats) =
                integrate(scalar_rhs, 0.0, Vector1::new(1.0), 10.0, &opts, |_| {}).unwrap();
            let error = (y[0] - exact).abs();
            println!("tol {tol:e}: error {error:.2e}, {stats:?}");
            // Global error within a small multiple of the tolerance, and a
            // 1000× tighter tolerance buys at least 100× in error at more cost.
            assert!(error < 20.0 * tol * exact, "error {error} at tol {tol}");
            assert!(error < previous_error / 100.0);
            assert!(stats.accepted > previous_steps);
            previous_steps = stats.accepted;
            previous_error = error;
        }
    }

    #[test]
    fn step_rejection_and_fsal_accounting() {
        let opts = Ode45Options {
            rtol: 1e-9,
            atol: 1e-9,
            initial_step: Some(1.0), // far too large: must be rejected
            ..Ode45Options::default()
        };
        let (_, stats) = integrate(scalar_rhs, 0.0, Vector1::new(1.0), 3.0, &opts, |_| {}).unwrap();
        assert!(stats.rejected >= 1);
        // FSAL: 1 initial evaluation + 6 per attempted step.
        assert_eq!(stats.evaluations, 1 + 6 * (stats.accepted + stats.rejected));
    }

    #[test]
    fn dense_output_is_fourth_order_accurate_and_continuous() {
        let opts = Ode45Options {
            rtol: 1e-10,
            atol: 1e-12,
            ..Ode45Options::default()
        };
        let mut worst: f64 = 0.0;
        let mut steps = Vec::new();
        integrate(scalar_rhs, 0.0, Vector1::new(1.0), 6.0, &opts, |s| {
            steps.push(*s);
            for j in 1..10 {
                let t = s.t_start + s.h * j as f64 / 10.0;
                worst = worst.max((s.eval(t)[0] - t.sin().exp()).abs());
            }
        })
        .unwrap();
        println!(
            "dense output worst error {worst:.2e} over {} steps",
            steps.len()
        );
        assert!(worst < 1e-8);
        for pair in steps.windows(2) {
            let (a, b) = (&pair[0], &pair[1]);
            assert_abs_diff_eq!(a.t_end(), b.t_start, epsilon = 1e-15);
            assert_abs_diff_eq!(a.eval(a.t_end())[0], b.y_start[0], epsilon = 1e-15);
            assert_abs_diff_eq!(b.eval(b.t_start)[0], b.y_start[0], epsilon = 0.0);
        }
        // Fixed-step interpolation error at mid-step falls like h^5 locally
        // (4th-order interpolant ⇒ O(h^5) per step): halving h gains ≥ 16×.
        let mid_error = |h: f64| {
            let y0 = Vector1::new(1.0f64);
            let mut e = 0.0;
            integrate(
                scalar_rhs,
                0.0,
                y0,
                h,
                &Ode45Options {
                    initial_step: Some(h),
                    rtol: 1.0,
                    atol: 1.0,
                    ..opts
                },
                |s| e = (s.eval(0.5 * h)[0] - (0.5 * h).sin().exp()).abs(),
            )
            .unwrap();
            e
        };
        let ratio = mid_error(0.4) / mid_error(0.2);
        println!("dense output mid-step error ratio {ratio:.1}");
        assert!(ratio > 16.0);
    }

    #[test]
    fn zero_length_and_backward_intervals() {
        let opts = Ode45Options::default();
        let (y, stats) = integrate(scalar_rhs, 1.0, Vector1::new(2.0), 1.0, &opts, |_| {}).unwrap();
        assert_eq!(y[0], 2.0);
        assert_eq!(stats.evaluations, 0);
        assert!(matches!(
            integrate(scalar_rhs, 1.0, Vector1::new(2.0), 0.5, &opts, |_| {}),
            Err(Ode45Error::BackwardInterval { .. })
        ));
    }
}
