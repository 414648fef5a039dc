//! Smooth scalar rate profiles: the building block of the truth trajectory.
//!
//! A profile is a list of knots (τ_i, r_i). Between two knots the rate moves
//! from r_i to r_{i+1} along the quintic "smoothstep"
//! h(u) = 10u³ − 15u⁴ + 6u⁵, u = (τ − τ_i)/(τ_{i+1} − τ_i), whose first and
//! second derivatives vanish at both ends. The rate is therefore C² in time
//! (the angle C³), the angular acceleration is bounded by
//! |Δr|·h'max/Δτ with h'max = 15/8, and every quantity has a closed form:
//!
//! - angle    α(τ) = A_i + Δτ·[r_i u + (r_{i+1} − r_i) H(u)], H(u) = ∫₀ᵘ h = 5u⁴/2 − 3u⁵ + u⁶;
//! - rate     α̇(τ) = r_i + (r_{i+1} − r_i) h(u);
//! - accel    α̈(τ) = (r_{i+1} − r_i) h'(u)/Δτ;
//! - jerk     α⃛(τ) = (r_{i+1} − r_i) h''(u)/Δτ².
//!
//! These piecewise polynomials are the "vector spline" attitude guidance of the
//! paper's Fig. 5 in scalar form; `trajectory` composes two of them per segment.
//! The knot times are the profile's breakpoints: quadrature splits its
//! intervals there, because the third derivative of the rate jumps at knots.

/// Peak of h'(u) = 30u²(1−u)², reached at u = ½.
pub const SMOOTHSTEP_PEAK_SLOPE: f64 = 15.0 / 8.0;

/// Angle, rate, acceleration and jerk of a profile at one instant (rad, rad/s, …).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProfileState {
    pub angle: f64,
    pub rate: f64,
    pub accel: f64,
    pub jerk: f64,
}

/// A C² rate profile over [0, duration] made of smoothstep transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct RateProfile {
    /// Knot times from the profile start (s), strictly increasing, first = 0.
    times: Vec<f64>,
    /// Rate at each knot (rad/s).
    rates: Vec<f64>,
    /// Angle accumulated at each knot (rad), first = 0.
    angles: Vec<f64>,
}

fn smoothstep(u: f64) -> f64 {
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

fn smoothstep_slope(u: f64) -> f64 {
    let v = u * (1.0 - u);
    30.0 * v * v
}

fn smoothstep_curvature(u: f64) -> f64 {
    60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
}

/// ∫₀ᵘ h(v) dv.
fn smoothstep_integral(u: f64) -> f64 {
    let u2 = u * u;
    u2 * u2 * (2.5 + u * (-3.0 + u))
}

/// Why a list of knots does not make a profile.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProfileError {
    #[error("needs at least two knots")]
    TooFewKnots,
    #[error("the first knot must be at time 0")]
    FirstKnotNotAtZero,
    #[error("knot times must be finite and strictly increasing (knot {index})")]
    NotIncreasing { index: usize },
    #[error("knot rate {index} is not finite")]
    NonFiniteRate { index: usize },
}

impl RateProfile {
    /// A profile through the knots `(time_s, rate_rad_s)`.
    pub fn from_knots(knots: &[(f64, f64)]) -> Result<Self, ProfileError> {
        if knots.len() < 2 {
            return Err(ProfileError::TooFewKnots);
        }
        if knots[0].0 != 0.0 {
            return Err(ProfileError::FirstKnotNotAtZero);
        }
        for (index, pair) in knots.windows(2).enumerate() {
            if !(pair[1].0.is_finite() && pair[1].0 > pair[0].0) {
                return Err(ProfileError::NotIncreasing { index: index + 1 });
            }
        }
        if let Some(index) = knots.iter().position(|k| !k.1.is_finite()) {
            return Err(ProfileError::NonFiniteRate { index });
        }
        let times: Vec<f64> = knots.iter().map(|k| k.0).collect();
        let rates: Vec<f64> = knots.iter().map(|k| k.1).collect();
        let mut angles = Vec::with_capacity(knots.len());
        angles.push(0.0);
        for i in 0..knots.len() - 1 {
            // ∫ over a whole transition: Δτ·(r_i + (r_{i+1} − r_i)·H(1)), H(1) = ½.
            let dt = times[i + 1] - times[i];
            angles.push(angles[i] + dt * 0.5 * (rates[i] + rates[i + 1]));
        }
        Ok(Self {
            times,
            rates,
            angles,
        })
    }

    /// A constant rate over `duration`.
    pub fn constant(rate: f64, duration: f64) -> Result<Self, ProfileError> {
        Self::from_knots(&[(0.0, rate), (duration, rate)])
    }

    /// Rest → `rate` over `ramp`, hold, → rest over `ramp`, ending at `duration`.
    /// With `ramp == duration / 2` there is no hold phase.
    pub fn ramp_hold_ramp(rate: f64, ramp: f64, duration: f64) -> Result<Self, ProfileError> {
        let hold = duration - 2.0 * ramp;
        if hold > 0.0 {
            Self::from_knots(&[
                (0.0, 0.0),
                (ramp, rate),
                (ramp + hold, rate),
                (duration, 0.0),
            ])
        } else {
            Self::from_knots(&[(0.0, 0.0), (ramp, rate), (2.0 * ramp, 0.0)])
        }
    }

    pub fn duration(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    /// Knot times (s from the profile start): where the jerk is discontinuous.
    pub fn knot_times(&self) -> &[f64] {
        &self.times
    }

    /// Total angle swept over the whole profile (rad).
    pub fn total_angle(&self) -> f64 {
        self.angles[self.angles.len() - 1]
    }

    /// Largest |rate| (rad/s): reached at knots, since transitions are monotone.
    pub fn peak_rate(&self) -> f64 {
        self.rates.iter().fold(0.0, |m, r| m.max(r.abs()))
    }

    /// Largest |acceleration| (rad/s²).
    pub fn peak_accel(&self) -> f64 {
        (0..self.times.len() - 1)
            .map(|i| {
                (self.rates[i + 1] - self.rates[i]).abs() * SMOOTHSTEP_PEAK_SLOPE
                    / (self.times[i + 1] - self.times[i])
            })
            .fold(0.0, f64::max)
    }

    /// Index of the transition containing τ (clamped to the profile).
    fn piece(&self, tau: f64) -> usize {
        let last = self.times.len() - 2;
        // partition_point gives the first knot strictly after τ.
        let after = self.times.partition_point(|&t| t <= tau);
        after.saturating_sub(1).min(last)
    }

    /// State at τ seconds from the profile start. Outside [0, duration] the
    /// profile is extended with its end rates (constant rate, zero accel).
    pub fn state(&self, tau: f64) -> ProfileState {
        let end = self.duration();
        if tau <= 0.0 {
            return ProfileState {
                angle: self.rates[0] * tau,
                rate: self.rates[0],
                accel: 0.0,
                jerk: 0.0,
            };
        }
        if tau >= end {
            let r = self.rates[self.rates.len() - 1];
            return ProfileState {
                angle: self.total_angle() + r * (tau - end),
                rate: r,
                accel: 0.0,
                jerk: 0.0,
            };
        }
        let i = self.piece(tau);
        let dt = self.times[i + 1] - self.times[i];
        let u = (tau - self.times[i]) / dt;
        let r0 = self.rates[i];
        let dr = self.rates[i + 1] - r0;
        ProfileState {
            angle: self.angles[i] + dt * (r0 * u + dr * smoothstep_integral(u)),
            rate: r0 + dr * smoothstep(u),
            accel: dr * smoothstep_slope(u) / dt,
            jerk: dr * smoothstep_curvature(u) / (dt * dt),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn example() -> RateProfile {
        RateProfile::from_knots(&[(0.0, 0.0), (3.0, 0.2), (7.0, 0.2), (9.0, -0.1)]).unwrap()
    }

    #[test]
    fn smoothstep_ends_are_flat_to_second_order() {
        assert_abs_diff_eq!(smoothstep(0.0), 0.0);
        assert_abs_diff_eq!(smoothstep(1.0), 1.0, epsilon = 1e-15);
        for u in [0.0, 1.0] {
            assert_abs_diff_eq!(smoothstep_slope(u), 0.0);
            assert_abs_diff_eq!(smoothstep_curvature(u), 0.0);
        }
        assert_abs_diff_eq!(smoothstep_integral(1.0), 0.5, epsilon = 1e-15);
        assert_abs_diff_eq!(
            smoothstep_slope(0.5),
            SMOOTHSTEP_PEAK_SLOPE,
            epsilon = 1e-15
        );
    }

    #[test]
    fn derivatives_match_central_differences() {
        let p = example();
        let h = 1e-5;
        for &tau in &[0.4, 1.5, 2.9, 3.1, 5.0, 7.5, 8.9] {
            let s = p.state(tau);
            let (a, b) = (p.state(tau - h), p.state(tau + h));
            assert_abs_diff_eq!((b.angle - a.angle) / (2.0 * h), s.rate, epsilon = 1e-9);
            assert_abs_diff_eq!((b.rate - a.rate) / (2.0 * h), s.accel, epsilon = 1e-8);
            assert_abs_diff_eq!((b.accel - a.accel) / (2.0 * h), s.jerk, epsilon = 1e-7);
        }
    }

    #[test]
    fn angle_rate_and_accel_are_continuous_at_knots() {
        let p = example();
        for &knot in &p.knot_times()[1..3] {
            let (a, b) = (p.state(knot - 1e-12), p.state(knot + 1e-12));
            assert_abs_diff_eq!(a.angle, b.angle, epsilon = 1e-12);
            assert_abs_diff_eq!(a.rate, b.rate, epsilon = 1e-11);
            assert_abs_diff_eq!(a.accel, b.accel, epsilon = 1e-10);
        }
    }

    #[test]
    fn total_angle_is_the_trapezoid_of_the_knot_rates() {
        let p = example();
        // 3·0.1 + 4·0.2 + 2·0.05 = 1.2
        assert_abs_diff_eq!(p.total_angle(), 1.2, epsilon = 1e-15);
        assert_abs_diff_eq!(p.state(9.0).angle, 1.2, epsilon = 1e-15);
        assert_abs_diff_eq!(p.peak_rate(), 0.2);
        assert_abs_diff_eq!(
            p.peak_accel(),
            0.3 * SMOOTHSTEP_PEAK_SLOPE / 2.0,
            epsilon = 1e-15
        );
    }

    #[test]
    fn extension_beyond_the_ends_keeps_the_end_rate() {
        let p = example();
        let s = p.state(10.0);
        assert_abs_diff_eq!(s.rate, -0.1);
        assert_abs_diff_eq!(s.angle, 1.2 - 0.1, epsilon = 1e-15);
    }

    #[test]
    fn bad_knots_are_rejected() {
        assert_eq!(
            RateProfile::from_knots(&[(0.0, 1.0)]),
            Err(ProfileError::TooFewKnots)
        );
        assert_eq!(
            RateProfile::from_knots(&[(1.0, 1.0), (2.0, 1.0)]),
            Err(ProfileError::FirstKnotNotAtZero)
        );
        assert_eq!(
            RateProfile::from_knots(&[(0.0, 1.0), (2.0, 1.0), (2.0, 0.0)]),
            Err(ProfileError::NotIncreasing { index: 2 })
        );
    }
}
