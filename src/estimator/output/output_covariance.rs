//! The attitude error variance of an output, at the output's own time of
//! validity and through the output filter — not the filter's variance at the
//! integration front.
//!
//! Why: an output leaves the core (D + n)·T_q = 156.25 ms after its time of
//! validity t_c, and it is the triangular FIR h_j of [`super::output_filter`]
//! over the estimates at t_c + j·T_q, j = −(D−1)…D−1. A star-tracker update
//! made at the front since t_c lowers the covariance at once, but the
//! estimates in the output's window were formed before it: reporting the
//! front's σ with them makes the first outputs after a maneuver look 2–3×
//! more certain than they are (mean NEES 7 over the first 0.25 s of astro
//! correction on the paper scenario, against 2–3 elsewhere).
//!
//! What: per main interval [t_k, t_k+1] the covariance is known at its ends
//! — the posterior P⁺_k (after every update made at the front t_k) and the
//! prior P⁻_k+1 (propagated over T_o, before the updates at t_k+1). Between
//! them the variance grows as σ_v²τ plus the bias and calibration terms,
//! which over T_o = 62.5 ms is linear to well within 1 %; a dense point at
//! t ∈ (t_k, t_k+1] gets P⁺_k + (P⁻_k+1 − P⁺_k)(t − t_k)/T_o (the point at
//! t_k+1 itself is formed before that front's updates, hence P⁻). The
//! filtered output's error is Σ h_j e_j with Σ h_j = 1, and by Minkowski's and
//! then Jensen's inequality var(Σ h_j e_j) ≤ (Σ h_j σ_j)² ≤ Σ h_j σ_j²: the
//! h-weighted variance is an upper bound, tight when the errors in the
//! 0.24-s window are fully correlated, as they are here (the attitude error's
//! correlation time is ≈ 25 s; the white part σ_v²·T_q per sample is
//! (0.001″)², 10⁻⁴ of the variance).
//!
//! Only the attitude block is handled this way: the output's bias estimate
//! is the one at the front (the compensation in use), so its σ is the
//! front's. Fixed capacity, no allocation.

use nalgebra::Vector3;

/// Fronts kept: the output window (2D − 1 samples, ending at most at the
/// front) spans 4 main intervals of 8 samples with the defaults and 16 with
/// D = 64; a point older than the oldest front kept gets its prior.
pub const CAPACITY: usize = 32;

/// The attitude variance per body axis (rad²) at both ends of one main
/// interval's front.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FrontVariance {
    /// The front time t_k (s).
    time: f64,
    /// P⁻_k: propagated to t_k, before the updates made there.
    prior: Vector3<f64>,
    /// P⁺_k: after every update made at t_k.
    posterior: Vector3<f64>,
}

/// The attitude variance at the last [`CAPACITY`] fronts.
#[derive(Debug, Clone)]
pub struct OutputCovariance {
    fronts: [FrontVariance; CAPACITY],
    /// Slot of the oldest entry.
    head: usize,
    len: usize,
}

impl Default for OutputCovariance {
    fn default() -> Self {
        Self::new()
    }
}

impl OutputCovariance {
    /// Empty.
    pub fn new() -> OutputCovariance {
        OutputCovariance {
            fronts: [FrontVariance {
                time: 0.0,
                prior: Vector3::zeros(),
                posterior: Vector3::zeros(),
            }; CAPACITY],
            head: 0,
            len: 0,
        }
    }

    /// Forget everything (the time base or the chain restarted).
    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
    }

    fn slot(&self, i: usize) -> usize {
        (self.head + i) % CAPACITY
    }

    /// The newest front's updates are all in: its posterior is `variance`.
    pub fn settle_newest(&mut self, variance: &Vector3<f64>) {
        if self.len > 0 {
            let newest = self.slot(self.len - 1);
            self.fronts[newest].posterior = *variance;
        }
    }

    /// A new front at `time` with the propagated (prior) variance; until
    /// [`settle_newest`](Self::settle_newest) its posterior is the prior. A
    /// time that does not follow the newest one starts afresh.
    pub fn push_front(&mut self, time: f64, prior: &Vector3<f64>) {
        if self.len > 0 && time <= self.fronts[self.slot(self.len - 1)].time {
            self.clear();
        }
        if self.len == CAPACITY {
            self.head = (self.head + 1) % CAPACITY;
            self.len -= 1;
        }
        let slot = self.slot(self.len);
        self.fronts[slot] = FrontVariance {
            time,
            prior: *prior,
            posterior: *prior,
        };
        self.len += 1;
    }

    /// The variance of a dense point at `time`: interpolated from the
    /// posterior of the front before it to the prior of the front at or
    /// after it; clamped to the oldest prior / newest posterior outside.
    pub fn variance_at(&self, time: f64) -> Option<Vector3<f64>> {
        if self.len == 0 {
            return None;
        }
        let oldest = &self.fronts[self.head];
        if time <= oldest.time {
            return Some(oldest.prior);
        }
        for i in 1..self.len {
            let later = &self.fronts[self.slot(i)];
            if time <= later.time {
                let earlier = &self.fronts[self.slot(i - 1)];
                let span = later.time - earlier.time;
                let f = if span > 0.0 {
                    (time - earlier.time) / span
                } else {
                    1.0
                };
                return Some(earlier.posterior + (later.prior - earlier.posterior) * f);
            }
        }
        Some(self.fronts[self.slot(self.len - 1)].posterior)
    }

    /// Σ h_j σ²(t_c + (j − (D−1))·T_q): the variance bound of an output
    /// centred on `centre_time`, filtered with `taps` (2D − 1 of them).
    pub fn filtered_variance(
        &self,
        centre_time: f64,
        imu_period: f64,
        taps: &[f64],
    ) -> Option<Vector3<f64>> {
        let half = (taps.len() / 2) as f64;
        let mut sum = Vector3::zeros();
        for (j, h) in taps.iter().enumerate() {
            let time = centre_time + (j as f64 - half) * imu_period;
            sum += self.variance_at(time)? * *h;
        }
        Some(sum)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;

    fn v(x: f64) -> Vector3<f64> {
        Vector3::repeat(x)
    }

    #[test]
    fn points_between_fronts_interpolate_posterior_to_prior() {
        let mut cov = OutputCovariance::new();
        cov.push_front(1.0, &v(4.0));
        cov.settle_newest(&v(1.0));
        cov.push_front(2.0, &v(3.0));
        assert_eq!(cov.variance_at(0.5).unwrap(), v(4.0));
        assert_eq!(cov.variance_at(1.0).unwrap(), v(4.0));
        assert_eq!(cov.variance_at(1.5).unwrap(), v(2.0));
        // The point at a front is formed before the update made there.
        assert_eq!(cov.variance_at(2.0).unwrap(), v(3.0));
        cov.settle_newest(&v(0.5));
        assert_eq!(cov.variance_at(2.0).unwrap(), v(3.0));
        assert_eq!(cov.variance_at(2.5).unwrap(), v(0.5));
    }

    #[test]
    fn an_update_after_the_centre_does_not_lower_the_output_variance() {
        // Fronts every 8 samples; an update at t = 16 T_q cuts 9 to 1. An
        // output centred at 8 T_q (31-tap triangle, window to 23 T_q) keeps
        // the prior over most of its window.
        let t_q = 1.0 / 128.0;
        let mut cov = OutputCovariance::new();
        for k in 0..4 {
            let t = 8.0 * k as f64 * t_q;
            cov.push_front(t, &v(9.0));
            if k == 2 {
                cov.settle_newest(&v(1.0));
            }
        }
        let d = 16usize;
        let taps: Vec<f64> = (0..2 * d - 1)
            .map(|j| (d as f64 - (j as f64 - (d - 1) as f64).abs()) / (d * d) as f64)
            .collect();
        let centre = cov.filtered_variance(8.0 * t_q, t_q, &taps).unwrap();
        let after = cov.filtered_variance(24.0 * t_q, t_q, &taps).unwrap();
        // Only the tail j = 9..15 lies after the update, on the posterior-
        // to-prior ramp 1 + (t − 16 T_q)/T_q: Σ (16 − j)²/256 = 140/256 off.
        assert!((centre.x - (9.0 - 140.0 / 256.0)).abs() < 1e-12, "{centre}");
        assert!(after.x < 9.0 && after.x > 1.0, "{after}");
        // A constant variance passes unchanged (Σh = 1).
        let mut flat = OutputCovariance::new();
        for k in 0..8 {
            flat.push_front(8.0 * k as f64 * t_q, &v(2.0));
        }
        let x = flat.filtered_variance(32.0 * t_q, t_q, &taps).unwrap().x;
        assert!((x - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_time_step_back_starts_afresh_and_capacity_drops_the_oldest() {
        let mut cov = OutputCovariance::new();
        cov.push_front(5.0, &v(1.0));
        cov.push_front(4.0, &v(2.0));
        assert_eq!(cov.variance_at(3.0).unwrap(), v(2.0));
        for k in 0..(CAPACITY + 3) {
            cov.push_front(10.0 + k as f64, &v(k as f64));
        }
        assert_eq!(cov.variance_at(0.0).unwrap(), v(3.0));
        assert!(OutputCovariance::new().variance_at(1.0).is_none());
    }
}
