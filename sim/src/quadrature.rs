//! Gauss–Legendre quadrature, the integrator of the measured rate over each
//! IMU period (the paper's Int(t_s, T_q, ω^g_m) in eq. (1)).
//!
//! An n-point rule is exact for polynomials of degree 2n − 1 and converges
//! exponentially for analytic integrands. The truth rate is analytic between
//! breakpoints (segment joins and profile knots, where the jerk jumps), so the
//! caller splits intervals at breakpoints and applies the rule to each piece.
//! Nodes are the roots of P_n found by Newton's method from the Chebyshev
//! estimate (Press et al., "gauleg"), accurate to a few ulps.

use std::f64::consts::PI;

/// An n-point Gauss–Legendre rule on [−1, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct GaussLegendre {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

/// P_n(x) and P_n'(x) by the three-term recurrence.
fn legendre_and_derivative(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    for k in 2..=n {
        let k = k as f64;
        let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
    }
    let n = n as f64;
    let derivative = n * (x * p1 - p0) / (x * x - 1.0);
    (p1, derivative)
}

impl GaussLegendre {
    /// The rule with `n` ≥ 2 points.
    pub fn new(n: usize) -> Self {
        let n = n.max(2);
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        for i in 0..n.div_ceil(2) {
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut derivative = 1.0;
            for _ in 0..100 {
                let (p, dp) = legendre_and_derivative(n, x);
                derivative = dp;
                let step = p / dp;
                x -= step;
                if step.abs() < 1e-16 {
                    break;
                }
            }
            let (_, dp) = legendre_and_derivative(n, x);
            derivative = if dp.is_finite() { dp } else { derivative };
            let w = 2.0 / ((1.0 - x * x) * derivative * derivative);
            nodes[i] = -x;
            nodes[n - 1 - i] = x;
            weights[i] = w;
            weights[n - 1 - i] = w;
        }
        Self { nodes, weights }
    }

    pub fn points(&self) -> usize {
        self.nodes.len()
    }

    /// ∫_a^b f(t) dt for a vector-valued f, accumulated in `N` components.
    pub fn integrate<const N: usize>(
        &self,
        a: f64,
        b: f64,
        mut f: impl FnMut(f64) -> [f64; N],
    ) -> [f64; N] {
        let half = 0.5 * (b - a);
        let mid = 0.5 * (a + b);
        let mut sum = [0.0; N];
        for (x, w) in self.nodes.iter().zip(&self.weights) {
            let v = f(mid + half * x);
            for k in 0..N {
                sum[k] += w * v[k];
            }
        }
        sum.map(|s| s * half)
    }

    /// ∫_a^b f, split at the sorted `breakpoints` inside (a, b).
    pub fn integrate_piecewise<const N: usize>(
        &self,
        a: f64,
        b: f64,
        breakpoints: &[f64],
        mut f: impl FnMut(f64) -> [f64; N],
    ) -> [f64; N] {
        let mut total = [0.0; N];
        let mut left = a;
        for &right in breakpoints
            .iter()
            .filter(|&&x| x > a && x < b)
            .chain(std::iter::once(&b))
        {
            let piece = self.integrate(left, right, &mut f);
            for k in 0..N {
                total[k] += piece[k];
            }
            left = right;
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn weights_sum_to_two_and_nodes_are_symmetric() {
        for n in [2, 3, 8, 11, 16] {
            let rule = GaussLegendre::new(n);
            assert_abs_diff_eq!(rule.weights.iter().sum::<f64>(), 2.0, epsilon = 1e-14);
            for i in 0..n {
                assert_abs_diff_eq!(rule.nodes[i], -rule.nodes[n - 1 - i], epsilon = 1e-15);
            }
        }
    }

    #[test]
    fn known_three_point_rule() {
        let rule = GaussLegendre::new(3);
        assert_abs_diff_eq!(rule.nodes[2], (0.6f64).sqrt(), epsilon = 1e-15);
        assert_abs_diff_eq!(rule.weights[1], 8.0 / 9.0, epsilon = 1e-15);
        assert_abs_diff_eq!(rule.weights[0], 5.0 / 9.0, epsilon = 1e-15);
    }

    #[test]
    fn exact_for_polynomials_up_to_degree_2n_minus_1() {
        let n = 8;
        let rule = GaussLegendre::new(n);
        for degree in 0..(2 * n) as i32 {
            let [got] = rule.integrate(-0.3, 1.7, |t| [t.powi(degree)]);
            let d = f64::from(degree + 1);
            let exact = (1.7f64.powf(d) - (-0.3f64).powf(d)) / d;
            assert_abs_diff_eq!(got, exact, epsilon = 1e-13 * exact.abs().max(1.0));
        }
    }

    #[test]
    fn piecewise_integration_of_a_kinked_function_is_exact() {
        let rule = GaussLegendre::new(4);
        let f = |t: f64| [if t < 0.4 { t * t } else { 0.16 + (t - 0.4) }];
        let [got] = rule.integrate_piecewise(0.0, 1.0, &[0.4], f);
        let exact = 0.4f64.powi(3) / 3.0 + 0.16 * 0.6 + 0.18;
        assert_abs_diff_eq!(got, exact, epsilon = 1e-15);
    }
}
