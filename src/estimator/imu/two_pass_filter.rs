//! Two-pass filtering of the IMU increments (paper §3, Fig. 3).
//!
//! 1. The increments i^ω_m,s are summed into the quasi-coordinate
//!    I(t_s) = Σ i^ω_m,s (the integral of the measured rate).
//! 2. Around every window centre t_k = k·T_o, T_o = 2n·T_q (n = 4 in the
//!    paper: 9 samples, T_o = 8·T_q), a cubic is fitted by least squares to
//!    the 2n + 1 values of I; it gives I, İ = ω and Ï = ε at t_k. The fit uses
//!    a pseudo-inverse computed once. Adjacent windows share one end sample,
//!    so their centres are exactly T_o apart.
//! 3. On [t_k, t_k+1] the quintic Hermite spline that matches value, first and
//!    second derivative of the two fits at both ends is the "smoothly
//!    conjugate" C² spline ĩ_k(τ), τ = t − t_k ∈ [0, T_o]; ω̂(τ) is its analytic
//!    derivative.
//!
//! Numerical conditioning: I grows without bound, so it is never stored.
//! Each window is fitted to I(t_c+j) − I(t_c) (sums of a few increments) on
//! the normalised abscissa u = j/n ∈ [−1, 1], and each spline segment is
//! expressed relative to its own start, ĩ_k(0) = 0. The segment's end value
//! is the sum of the increments between the two centres plus the difference
//! of the two fit offsets, so over many segments the spline increments
//! telescope to exactly the summed raw increments plus one bounded fit
//! residual: the filter adds no drift, however long the run.
//!
//! Delay: the segment on [t_k, t_k+1] is complete when the sample at
//! t_k+1 + n·T_q arrives, so its points lag the newest sample by n·T_q (at
//! t_k+1) to 3n·T_q (at t_k).

use crate::estimator::imu::coning;
use nalgebra::{Matrix4, Vector3, Vector4};
use thiserror::Error;

/// Largest supported half-window n (window 2n + 1 samples).
pub const MAX_HALF_WINDOW: usize = 8;
const MAX_WINDOW: usize = 2 * MAX_HALF_WINDOW + 1;
/// Increments kept: a window needs the last 2n, the segment sum the 2n
/// before the newest centre, i.e. 3n ≤ 24 in all.
const RING: usize = 32;

#[derive(Debug, Clone, Copy, PartialEq, Error)]
/// Why the filter could not be built or fed.
pub enum TwoPassFilterError {
    #[error("half window {0} outside 2..={MAX_HALF_WINDOW}")]
    /// Half-window outside the supported range.
    HalfWindowOutOfRange(usize),
    #[error("IMU period {0} s is not positive and finite")]
    /// IMU period not finite or not positive (s).
    BadPeriod(f64),
    #[error("sample {got} does not follow sample {last}; reset the filter across gaps")]
    /// A sample does not follow the last one.
    NotContiguous {
        /// Last sequence number.
        last: u64,
        /// The one offered.
        got: u64,
    },
}

/// The least-squares cubic at a window centre, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowFit {
    /// Fitted I(t_c) minus the raw sum I(t_c) (rad): the smoothing correction.
    pub offset: Vector3<f64>,
    /// İ(t_c) = measured rate (rad/s).
    pub rate: Vector3<f64>,
    /// Ï(t_c) = measured angular acceleration (rad/s²).
    pub accel: Vector3<f64>,
}

/// A vector quintic polynomial on [0, duration], stored as coefficients in the
/// normalised time u = τ/duration for conditioning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuinticSegment {
    /// p(u) = Σ coeffs\[i\]·uⁱ.
    pub coeffs: [Vector3<f64>; 6],
    /// Segment length (s).
    pub duration: f64,
}

impl QuinticSegment {
    /// The C² quintic Hermite interpolant of value, derivative and second
    /// derivative (SI, with respect to τ) at both ends of [0, h].
    pub fn hermite(
        start: [Vector3<f64>; 3],
        end: [Vector3<f64>; 3],
        duration: f64,
    ) -> QuinticSegment {
        let h = duration;
        let (p0, v0, a0) = (start[0], start[1] * h, start[2] * (h * h));
        let (p1, v1, a1) = (end[0], end[1] * h, end[2] * (h * h));
        let dp = p1 - p0;
        QuinticSegment {
            coeffs: [
                p0,
                v0,
                a0 * 0.5,
                dp * 10.0 - v0 * 6.0 - v1 * 4.0 - (a0 * 3.0 - a1) * 0.5,
                dp * -15.0 + v0 * 8.0 + v1 * 7.0 + (a0 * 3.0 - a1 * 2.0) * 0.5,
                dp * 6.0 - v0 * 3.0 - v1 * 3.0 - (a0 - a1) * 0.5,
            ],
            duration,
        }
    }

    /// ĩ(τ) (rad).
    pub fn value(&self, tau: f64) -> Vector3<f64> {
        let u = tau / self.duration;
        let c = &self.coeffs;
        ((((c[5] * u + c[4]) * u + c[3]) * u + c[2]) * u + c[1]) * u + c[0]
    }

    /// dĩ/dτ (rad/s).
    pub fn rate(&self, tau: f64) -> Vector3<f64> {
        let u = tau / self.duration;
        let c = &self.coeffs;
        ((((c[5] * 5.0 * u + c[4] * 4.0) * u + c[3] * 3.0) * u + c[2] * 2.0) * u + c[1])
            / self.duration
    }

    /// d²ĩ/dτ² (rad/s²).
    pub fn accel(&self, tau: f64) -> Vector3<f64> {
        let u = tau / self.duration;
        let c = &self.coeffs;
        (((c[5] * 20.0 * u + c[4] * 12.0) * u + c[3] * 6.0) * u + c[2] * 2.0)
            / (self.duration * self.duration)
    }
}

/// One finished spline segment on [t_k, t_k+1] in the IMU basis G.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawSegment {
    /// Sequence number of the sample at t_k (the left window centre).
    pub start_seq: u64,
    /// ĩ_k(τ), with ĩ_k(0) = 0.
    pub spline: QuinticSegment,
    /// δβ = β_raw − β̂ (rad, basis G): the coning rotation the raw increments
    /// hold and the spline does not ([`crate::estimator::imu::coning`]).
    pub coning_correction: Vector3<f64>,
}

/// The 4 × (2n + 1) least-squares pseudo-inverse of the cubic Vandermonde
/// matrix on u_j = j/n, j = −n..n.
#[derive(Debug, Clone, Copy)]
pub struct CubicWindowFit {
    half: usize,
    pinv: [[f64; MAX_WINDOW]; 4],
}

impl CubicWindowFit {
    /// The least-squares fit for windows of 2n + 1 samples.
    pub fn new(half: usize) -> Result<CubicWindowFit, TwoPassFilterError> {
        if !(2..=MAX_HALF_WINDOW).contains(&half) {
            return Err(TwoPassFilterError::HalfWindowOutOfRange(half));
        }
        let abscissa = |j: usize| (j as f64 - half as f64) / half as f64;
        let mut normal = Matrix4::<f64>::zeros();
        for j in 0..=2 * half {
            let row = powers(abscissa(j));
            normal += row * row.transpose();
        }
        // The normal matrix of distinct abscissae is positive definite; the
        // fallback is unreachable but keeps this free of panics.
        let inverse = normal
            .cholesky()
            .map(|c| c.inverse())
            .ok_or(TwoPassFilterError::HalfWindowOutOfRange(half))?;
        let mut pinv = [[0.0; MAX_WINDOW]; 4];
        for j in 0..=2 * half {
            let column = inverse * powers(abscissa(j));
            for i in 0..4 {
                pinv[i][j] = column[i];
            }
        }
        Ok(CubicWindowFit { half, pinv })
    }

    /// n.
    pub fn half_window(&self) -> usize {
        self.half
    }

    /// Weight of sample j (0..=2n) in polynomial coefficient i (of uⁱ).
    pub fn weight(&self, coefficient: usize, sample: usize) -> f64 {
        self.pinv[coefficient][sample]
    }

    /// Fit values y_j = I(t_c + (j − n)T_q) − I(t_c) and return the cubic's
    /// offset, first and second derivative at the centre (SI).
    pub fn fit(&self, values: &[Vector3<f64>], imu_period: f64) -> WindowFit {
        let mut c = [Vector3::zeros(); 4];
        for (j, y) in values.iter().enumerate().take(2 * self.half + 1) {
            for (i, ci) in c.iter_mut().enumerate() {
                *ci += y * self.pinv[i][j];
            }
        }
        let unit = self.half as f64 * imu_period; // seconds per unit of u
        WindowFit {
            offset: c[0],
            rate: c[1] / unit,
            accel: c[2] * (2.0 / (unit * unit)),
        }
    }
}

fn powers(u: f64) -> Vector4<f64> {
    Vector4::new(1.0, u, u * u, u * u * u)
}

/// The streaming two-pass filter. Feed contiguous samples; it returns a
/// segment each time a window centre's fit completes a pair.
#[derive(Debug, Clone)]
pub struct TwoPassFilter {
    fit: CubicWindowFit,
    imu_period: f64,
    ring: [Vector3<f64>; RING],
    last_seq: Option<u64>,
    contiguous: usize,
    previous_fit: Option<(u64, WindowFit)>,
}

impl TwoPassFilter {
    /// `half` = n (4 for the paper's 9-sample windows), `imu_period` = T_q (s).
    pub fn new(half: usize, imu_period: f64) -> Result<TwoPassFilter, TwoPassFilterError> {
        if !(imu_period.is_finite() && imu_period > 0.0) {
            return Err(TwoPassFilterError::BadPeriod(imu_period));
        }
        Ok(TwoPassFilter {
            fit: CubicWindowFit::new(half)?,
            imu_period,
            ring: [Vector3::zeros(); RING],
            last_seq: None,
            contiguous: 0,
            previous_fit: None,
        })
    }

    /// Samples per main period, T_o/T_q = 2n.
    pub fn samples_per_segment(&self) -> u64 {
        2 * self.fit.half as u64
    }

    /// Segment length T_o (s).
    pub fn segment_duration(&self) -> f64 {
        self.samples_per_segment() as f64 * self.imu_period
    }

    /// The window fit in use.
    pub fn window_fit(&self) -> &CubicWindowFit {
        &self.fit
    }

    /// Forget all samples (after a gap that cannot be bridged).
    pub fn reset(&mut self) {
        self.last_seq = None;
        self.contiguous = 0;
        self.previous_fit = None;
    }

    /// The sequence number of the last sample accepted.
    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }

    /// The most recent window fit (centre sequence number, fit), if any.
    pub fn latest_fit(&self) -> Option<(u64, WindowFit)> {
        self.previous_fit
    }

    /// Push the increment of sample `seq` (rad, basis G). Window centres are
    /// the samples with seq ≡ 0 (mod 2n).
    pub fn push(
        &mut self,
        seq: u64,
        dtheta_g: Vector3<f64>,
    ) -> Result<Option<RawSegment>, TwoPassFilterError> {
        if let Some(last) = self.last_seq {
            if seq != last.wrapping_add(1) {
                return Err(TwoPassFilterError::NotContiguous { last, got: seq });
            }
        }
        self.last_seq = Some(seq);
        self.ring[(seq % RING as u64) as usize] = dtheta_g;
        self.contiguous = (self.contiguous + 1).min(RING);

        let n = self.fit.half as u64;
        if self.contiguous < 2 * n as usize || seq % (2 * n) != n || seq < n {
            return Ok(None);
        }
        let centre = seq - n;
        let fit = self.fit.fit(&self.window_values(centre), self.imu_period);
        let segment = match self.previous_fit {
            Some((previous_centre, previous)) if previous_centre + 2 * n == centre => {
                Some(self.segment_between(previous_centre, &previous, centre, &fit))
            }
            _ => None,
        };
        self.previous_fit = Some((centre, fit));
        Ok(segment)
    }

    fn increment(&self, seq: u64) -> Vector3<f64> {
        self.ring[(seq % RING as u64) as usize]
    }

    /// y_j = I(c + j − n) − I(c), j = 0..=2n, from the stored increments.
    fn window_values(&self, centre: u64) -> [Vector3<f64>; MAX_WINDOW] {
        let n = self.fit.half as u64;
        let mut values = [Vector3::zeros(); MAX_WINDOW];
        let mut sum = Vector3::zeros();
        for j in 1..=n {
            sum += self.increment(centre + j);
            values[(n + j) as usize] = sum;
        }
        sum = Vector3::zeros();
        for j in 1..=n {
            // I(c − j) = I(c) − (i_c + … + i_{c−j+1})
            sum -= self.increment(centre + 1 - j);
            values[(n - j) as usize] = sum;
        }
        values
    }

    fn segment_between(
        &self,
        start_centre: u64,
        start: &WindowFit,
        end_centre: u64,
        end: &WindowFit,
    ) -> RawSegment {
        // The raw increments of the interval, read once: their sum makes the
        // spline's end value, their products the coning term.
        let mut increments = [Vector3::zeros(); 2 * MAX_HALF_WINDOW];
        let samples = (end_centre - start_centre) as usize;
        for (slot, s) in increments.iter_mut().zip(start_centre + 1..=end_centre) {
            *slot = self.increment(s);
        }
        let mut raw_sum = Vector3::zeros();
        for increment in &increments[..samples] {
            raw_sum += increment;
        }
        let end_value = raw_sum + end.offset - start.offset;
        let spline = QuinticSegment::hermite(
            [Vector3::zeros(), start.rate, start.accel],
            [end_value, end.rate, end.accel],
            self.segment_duration(),
        );
        let raw = coning::raw_coning_term(&self.increment(start_centre), &increments[..samples]);
        RawSegment {
            start_seq: start_centre,
            spline,
            coning_correction: raw
                - coning::spline_coning_term(&spline)
                - coning::offset_coning_term(&start.offset, &end.offset, &raw_sum),
        }
    }
}

#[cfg(test)]
// Exact float comparisons in the tests are of exactly representable values.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const T_Q: f64 = 1.0 / 128.0;

    /// A cubic quasi-coordinate I(t) per axis, t in seconds.
    fn cubic(t: f64) -> Vector3<f64> {
        Vector3::new(
            1e-3 * t + 2e-4 * t * t - 3e-5 * t * t * t,
            -2e-3 * t + 1e-5 * t * t * t,
            5e-4 * t - 1e-4 * t * t,
        )
    }
    fn cubic_rate(t: f64) -> Vector3<f64> {
        Vector3::new(
            1e-3 + 4e-4 * t - 9e-5 * t * t,
            -2e-3 + 3e-5 * t * t,
            5e-4 - 2e-4 * t,
        )
    }

    #[test]
    fn pseudo_inverse_reproduces_cubic_coefficients() {
        let fit = CubicWindowFit::new(4).unwrap();
        // Exact on any cubic in u: Σ_j w_ij u_j^p = δ_ip.
        for i in 0..4 {
            for p in 0..4 {
                let sum: f64 = (0..9)
                    .map(|j| fit.weight(i, j) * ((j as f64 - 4.0) / 4.0).powi(p as i32))
                    .sum();
                let expected = if i == p { 1.0 } else { 0.0 };
                assert_abs_diff_eq!(sum, expected, epsilon = 1e-13);
            }
        }
        // Known closed form of the centre value weight of a 9-point cubic
        // (= quadratic) Savitzky–Golay smoother: (59, 54, 39, 14, −21)/231.
        assert_abs_diff_eq!(fit.weight(0, 4), 59.0 / 231.0, epsilon = 1e-14);
        assert_abs_diff_eq!(fit.weight(0, 0), -21.0 / 231.0, epsilon = 1e-14);
        assert_abs_diff_eq!(fit.weight(0, 1), 14.0 / 231.0, epsilon = 1e-14);
    }

    #[test]
    fn quintic_hermite_matches_end_conditions() {
        let start = [
            Vector3::new(0.1, 0.0, -0.2),
            Vector3::new(1.0, 2.0, 3.0),
            Vector3::new(-4.0, 0.5, 9.0),
        ];
        let end = [
            Vector3::new(0.3, 0.1, 0.0),
            Vector3::new(-1.0, 0.0, 2.5),
            Vector3::new(2.0, -3.0, 1.0),
        ];
        let h = 0.0625;
        let s = QuinticSegment::hermite(start, end, h);
        assert_abs_diff_eq!(s.value(0.0), start[0], epsilon = 1e-15);
        assert_abs_diff_eq!(s.rate(0.0), start[1], epsilon = 1e-13);
        assert_abs_diff_eq!(s.accel(0.0), start[2], epsilon = 1e-11);
        assert_abs_diff_eq!(s.value(h), end[0], epsilon = 1e-15);
        assert_abs_diff_eq!(s.rate(h), end[1], epsilon = 1e-13);
        assert_abs_diff_eq!(s.accel(h), end[2], epsilon = 1e-10);
        // The rate is the derivative of the value (central difference).
        let tau = 0.37 * h;
        let d = 1e-6;
        let fd = (s.value(tau + d) - s.value(tau - d)) / (2.0 * d);
        assert_abs_diff_eq!(fd, s.rate(tau), epsilon = 1e-7);
    }

    /// Feed exact increments of a cubic I(t) from sample `first` on.
    fn run_exact(first: u64, count: u64) -> Vec<RawSegment> {
        let mut filter = TwoPassFilter::new(4, T_Q).unwrap();
        let mut out = Vec::new();
        for seq in first..first + count {
            let t = seq as f64 * T_Q;
            let inc = cubic(t) - cubic(t - T_Q);
            if let Some(seg) = filter.push(seq, inc).unwrap() {
                out.push(seg);
            }
        }
        out
    }

    #[test]
    fn exact_on_cubic_data() {
        let segments = run_exact(3, 200);
        assert!(segments.len() >= 20);
        for seg in &segments {
            assert_eq!(seg.start_seq % 8, 0);
            let t0 = seg.start_seq as f64 * T_Q;
            for j in 0..=16 {
                let tau = j as f64 / 16.0 * seg.spline.duration;
                let increment = cubic(t0 + tau) - cubic(t0);
                assert_abs_diff_eq!(seg.spline.value(tau), increment, epsilon = 1e-17);
                // ω̂ exact to rounding: |ω| ~ 2e-3 rad/s, and the increments of
                // I(t) ~ 1e-3 carry a relative rounding error ~1e-14.
                assert_abs_diff_eq!(seg.spline.rate(tau), cubic_rate(t0 + tau), epsilon = 1e-16);
            }
        }
    }

    #[test]
    fn first_segment_needs_two_complete_windows() {
        // Samples 1..=12: window at 8 completes at 12, the one at 0 would
        // need sample −3, so no segment yet; the next completes at 20.
        let segments = run_exact(1, 20);
        assert_eq!(segments.len(), 1);
        assert_eq!(segments[0].start_seq, 8);
    }

    #[test]
    fn rejects_non_contiguous_samples_until_reset() {
        let mut filter = TwoPassFilter::new(4, T_Q).unwrap();
        filter.push(10, Vector3::zeros()).unwrap();
        assert_eq!(
            filter.push(12, Vector3::zeros()),
            Err(TwoPassFilterError::NotContiguous { last: 10, got: 12 })
        );
        filter.reset();
        assert_eq!(filter.push(12, Vector3::zeros()), Ok(None));
    }

    #[test]
    fn segments_telescope_to_raw_sum_without_drift() {
        // Long run of a large constant rate plus noise: the sum of segment
        // increments equals the raw sum up to one bounded fit correction.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut filter = TwoPassFilter::new(4, T_Q).unwrap();
        let rate = Vector3::new(0.08, -0.05, 0.02);
        let mut raw_sum = Vector3::zeros();
        let mut spline_sum = Vector3::zeros();
        let mut first_start = None;
        let mut last_end = 0;
        let count = 128 * 600;
        let mut increments = Vec::with_capacity(count);
        for seq in 0..count as u64 {
            let noise = Vector3::new(rng.random::<f64>(), rng.random::<f64>(), rng.random())
                - Vector3::repeat(0.5);
            let inc = rate * T_Q + noise * 1e-8;
            increments.push(inc);
            if let Some(seg) = filter.push(seq, inc).unwrap() {
                first_start.get_or_insert(seg.start_seq);
                last_end = seg.start_seq + 8;
                spline_sum += seg.spline.value(seg.spline.duration);
            }
        }
        let first = first_start.unwrap();
        for s in first + 1..=last_end {
            raw_sum += increments[s as usize];
        }
        assert_abs_diff_eq!(spline_sum, raw_sum, epsilon = 3e-8);
    }

    fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
        // Box–Muller; enough for a test.
        let u1: f64 = rng.random::<f64>().max(1e-300);
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Noise reduction: white increment noise σ per sample (1 mrad here, any
    /// scale works since the filter is linear). The raw rate i_s/T_q has the
    /// standard deviation σ/T_q; the knot rate ω̂(t_k) of the cubic fit has an
    /// analytic one computed below from the pseudo-inverse weights, and the
    /// Monte-Carlo figure must agree with it.
    #[test]
    fn noise_reduction_figure() {
        let sigma = 1e-3;
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let mut filter = TwoPassFilter::new(4, T_Q).unwrap();
        let mut knot_sq = 0.0;
        let mut mid_sq = 0.0;
        let mut n = 0.0;
        for seq in 0..400_000u64 {
            let inc =
                Vector3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng)) * sigma;
            if let Some(seg) = filter.push(seq, inc).unwrap() {
                knot_sq += seg.spline.rate(0.0).norm_squared() / 3.0;
                mid_sq += seg.spline.rate(0.5 * seg.spline.duration).norm_squared() / 3.0;
                n += 1.0;
            }
        }
        let knot_std = (knot_sq / n).sqrt();
        let mid_std = (mid_sq / n).sqrt();
        let raw_std = sigma / T_Q;

        // Analytic knot-rate std: ω̂(t_c) = Σ_j w_1j y_j/(nT_q); y_j is a signed
        // sum of the increments between c and c+j−4, so each increment i_m
        // (m = c−3..c+4) enters with the summed weight of the samples that
        // contain it.
        let fit = filter.window_fit();
        let mut var = 0.0;
        for m in 1..=8usize {
            // Increment m is that of sample c + m − 4. Right of the centre
            // (m ≥ 5) it is in y_j = I(c+j−4) − I(c) for every j ≥ m with +1;
            // left of it (m ≤ 4) in every y_j, j < m, with −1.
            let coefficient: f64 = if m >= 5 {
                (m..=8).map(|j| fit.weight(1, j)).sum()
            } else {
                -(0..m).map(|j| fit.weight(1, j)).sum::<f64>()
            };
            var += coefficient * coefficient;
        }
        let analytic = sigma * var.sqrt() / (4.0 * T_Q);
        println!(
            "raw rate std {raw_std:.4}, knot {knot_std:.4} (analytic {analytic:.4}), mid-segment {mid_std:.4}: reduction {:.2}x at knots, {:.2}x mid-segment",
            raw_std / knot_std,
            raw_std / mid_std
        );
        assert_abs_diff_eq!(knot_std / analytic, 1.0, epsilon = 0.01);
        assert!(raw_std / knot_std > 1.8);
        assert!(mid_std < knot_std);
    }
}
