//! Coning correction: the part of the rotation over one main interval that
//! the two-pass spline cannot carry (an addition to the paper; see the
//! departures table in [`crate::estimator`]).
//!
//! Over [t_k, t_k+1] the rotation vector is, to second order,
//!
//!   φ = α(T_o) + β,   β = ½ ∫₀^T_o α(τ) × ω(τ) dτ,
//!
//! with α(τ) = ∫₀^τ ω the increment since t_k (Bortz's equation). β is the
//! non-commutativity ("coning") term: it rectifies a vibration whose rate
//! axis turns, e.g. the rotating x-y rate of a cone, into a steady rotation
//! about the cone axis. The ODE of the core integrates the spline rate
//! ω̂(τ) exactly, so it carries β of the spline, β̂. The cubic fit over the
//! 9-sample window (62.5 ms) smooths vibration above a few Hz away, and β̂
//! with it: at 10 Hz coning of 0.01° the core lost most of the −0.197″/s
//! rectified rate (`tests/coning_drift.rs`). The raw 128-Hz increments still
//! hold it, so the correction added at the end of each interval is
//!
//!   δβ = β_raw − β̂,
//!
//! β_raw from the classical two-sample algorithm of the increments inside
//! the interval (Savage 1998, "Strapdown inertial navigation integration
//! algorithm design, part 1", eq. 26 with one previous minor interval),
//!
//!   β_raw = Σ_l ½ (A_{l−1} + Δα_{l−1}/6) × Δα_l,   A_{l−1} = Σ_{i<l} Δα_i,
//!
//! and β̂ by 5-point Gauss–Legendre (exact: the integrand is a polynomial of
//! degree 9 in τ). Both are in the IMU basis G; the difference is mapped to
//! the body like the rate (its bias and fit terms cancel in the difference
//! to first order).

use crate::estimator::imu::two_pass_filter::QuinticSegment;
use nalgebra::Vector3;

/// Nodes and weights of 5-point Gauss–Legendre on [−1, 1].
const GAUSS_LEGENDRE_5: [(f64, f64); 5] = [
    (0.0, 0.568_888_888_888_888_9),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_08),
    (0.906_179_845_938_664, 0.236_926_885_056_189_08),
];

/// β_raw of the increments `increments` (oldest first, rad) that make up the
/// interval, `previous` the increment just before them.
pub fn raw_coning_term(previous: &Vector3<f64>, increments: &[Vector3<f64>]) -> Vector3<f64> {
    let mut accumulated = Vector3::zeros();
    let mut last = *previous;
    let mut beta = Vector3::zeros();
    for increment in increments {
        beta += (accumulated + last / 6.0).cross(increment) * 0.5;
        accumulated += increment;
        last = *increment;
    }
    beta
}

/// The coning the spline path gains between intervals by running beside the
/// raw path: ĩ(t_k) = I(t_k) + o_k at the window centres, so composing the
/// intervals adds ½ Σ (o_k × ΔI_k + I_k × Δo_k) that the raw increments do
/// not have; summed by parts this is ½ Σ (o_k + o_k+1) × ΔI_k plus a bounded
/// end term. `raw_sum` is ΔI_k, the raw increments of the interval.
pub fn offset_coning_term(
    start_offset: &Vector3<f64>,
    end_offset: &Vector3<f64>,
    raw_sum: &Vector3<f64>,
) -> Vector3<f64> {
    (start_offset + end_offset).cross(raw_sum) * 0.5
}

/// β̂ = ½ ∫ ĩ(τ) × ω̂(τ) dτ over the segment, with ĩ(0) = 0.
pub fn spline_coning_term(spline: &QuinticSegment) -> Vector3<f64> {
    let half = spline.duration / 2.0;
    GAUSS_LEGENDRE_5
        .iter()
        .map(|&(node, weight)| {
            let tau = half * (node + 1.0);
            spline.value(tau).cross(&spline.rate(tau)) * (0.5 * weight * half)
        })
        .sum()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// A rate of constant direction has no coning term, however it varies.
    #[test]
    fn a_fixed_axis_rotation_has_no_coning_term() {
        let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
        let increments: Vec<_> = (0..8).map(|l| axis * (1e-4 * (1.0 + l as f64))).collect();
        // Zero up to rounding (products of up to 3e-6 rad² here).
        assert!(raw_coning_term(&(axis * 1e-4), &increments).norm() < 1e-20);
        let spline = QuinticSegment::hermite(
            [Vector3::zeros(), axis * 0.01, axis * 0.1],
            [axis * 7e-4, axis * 0.012, axis * -0.05],
            1.0 / 16.0,
        );
        assert!(
            spline_coning_term(&spline).norm() < 1e-19,
            "{}",
            spline_coning_term(&spline).norm()
        );
    }

    /// The rotating x-y rate of a cone, ω = θW(−sin Wt, cos Wt, 0), has
    /// α × ω = θ²W(1 − cos Wt) ẑ, so over [0, T] β = ½θ²(WT − sin WT) ẑ.
    /// Both terms reproduce it for a slow (1 Hz) cone.
    #[test]
    fn slow_coning_is_reproduced_by_both_terms() {
        let (w, theta, t_q) = (2.0 * std::f64::consts::PI, 1e-3_f64, 1.0 / 128.0);
        let alpha =
            |t: f64| Vector3::new(theta * ((w * t).cos() - 1.0), theta * (w * t).sin(), 0.0);
        let increments: Vec<_> = (1..=8)
            .map(|l| alpha(l as f64 * t_q) - alpha((l - 1) as f64 * t_q))
            .collect();
        let previous = alpha(0.0) - alpha(-t_q);
        let t = 8.0 * t_q;
        let exact = 0.5 * theta * theta * (w * t - (w * t).sin());
        let raw = raw_coning_term(&previous, &increments);
        assert_relative_eq!(raw.z, exact, max_relative = 1e-4);
        let spline = QuinticSegment::hermite(
            [
                Vector3::zeros(),
                Vector3::new(0.0, theta * w, 0.0),
                Vector3::new(-theta * w * w, 0.0, 0.0),
            ],
            [
                alpha(t),
                Vector3::new(-theta * w * (w * t).sin(), theta * w * (w * t).cos(), 0.0),
                Vector3::new(
                    -theta * w * w * (w * t).cos(),
                    -theta * w * w * (w * t).sin(),
                    0.0,
                ),
            ],
            t,
        );
        assert_relative_eq!(spline_coning_term(&spline).z, exact, max_relative = 1e-4);
    }
}
