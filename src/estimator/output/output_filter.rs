//! The output filter of the paper §3 end and Fig. 4: "the MRP vector values
//! σ_s are processed by recurrent discrete filter with period T_p" (T_p = 16 T_q),
//! giving σ̂_l ⇒ Λ̂_l at 8 Hz; Fig. 4 shows that what is filtered are the
//! *mismatches* δφ(t), δω(t) of the estimate.
//!
//! Choice and why:
//! - **Linear phase, exactly known delay.** The smoothing kernel is the
//!   triangular FIR of length 2D − 1 (D = T_p/T_q = 16),
//!   h_j = (D − |j|)/D², j = −(D−1)…D−1: two cascaded D-sample moving
//!   averages, each the recurrent running mean y_n = y_{n−1} + (x_n − x_{n−D})/D
//!   (the paper's "recurrent filter"). Its delay is (D − 1)·T_q = 15/128 s at
//!   every frequency, so the output's time of validity is the time of the
//!   centre sample. Σh = 1 (unit DC gain, exact in binary for D a power of
//!   two); its zeros at multiples of 1/T_p make it the anti-alias filter of the
//!   decimation; white noise is reduced by √Σh² = √((2D² + 1)/(3D³)) = 0.2043.
//!   An IIR filter would lag by its group delay only at DC and smear
//!   accelerations; a plain FIR on the attitude itself, even a symmetric one,
//!   has the curvature bias ½ε T_q² Σ j²h_j = 4.7 arcsec at ε = 1 deg/s².
//! - **Mismatches around a rate-propagated reference.** MRPs are not a vector
//!   space and the body moves by up to 0.6° over a window at 5 deg/s, so the
//!   attitude is never averaged directly. Around the centre sample Λ_c a
//!   reference trajectory is propagated with the body-rate samples
//!   (Λ^ref_{j+1} = Λ^ref_j ∘ exp(θ_j/2), θ_j = (ω_j + ω_{j+1})Δt_j/2 +
//!   Δt_j²/12 ω_j × ω_{j+1} with Δt_j from the samples' times of validity,
//!   exact for a rate varying linearly about a fixed axis), the small
//!   mismatches δσ_j = MRP(Λ̃^ref_j ∘ Λ_j) (shortest rotation: never near a
//!   shadow-set switch) are filtered, δσ_f = Σ h_j δσ_j, and
//!   Λ̂_l = Λ_c ∘ Λ(δσ_f). The motion itself, including angular
//!   acceleration, passes unchanged (no lag error on a rotating body); what
//!   is smoothed is what Fig. 4 smooths — the noise and the observer's
//!   correction steps.
//! - **Rate.** The body-rate samples have no independent reference, so they
//!   pass the same window with the triangle-weighted local-quadratic kernel
//!   g_j = h_j(a + b j²) (Σg = 1, Σ j²g = 0): symmetric, so cubic rate
//!   profiles (finite jerk) are reproduced exactly at the centre time;
//!   white-noise gain √Σg² (0.2889 for D = 16).
//! - Running sums cannot be re-referenced to a moving Λ_c, so the FIR is
//!   evaluated directly at each output (≈ 4 quaternion products per IMU
//!   sample) from ring buffers allocated at construction; nothing allocates
//!   afterwards.
//!
//! Outputs are produced when the centre sample's sequence number is a multiple
//! of D (so outputs fall on the T_p grid of the IMU sequence). A sequence gap
//! restarts the filter: no output until 2D − 1 consecutive samples are in.
//!
//! ```
//! use ads_gateway::estimator::output::output_filter::OutputFilter;
//! use nalgebra::{UnitQuaternion, Vector3};
//!
//! let t_q = 1.0 / 128.0;
//! let omega_body = Vector3::new(0.0, 0.0, 0.01);
//! let mut filter = OutputFilter::new(16).unwrap();
//! let mut outputs = Vec::new();
//! for seq in 0..200u64 {
//!     let tov = seq as f64 * t_q;
//!     let q_inertial_to_body = UnitQuaternion::from_scaled_axis(omega_body * tov);
//!     if let Some(out) = filter.push(seq, tov, &q_inertial_to_body, &omega_body) {
//!         outputs.push(out);
//!     }
//! }
//! // The first output is centred on seq 16, produced when seq 31 arrives.
//! let first = outputs[0];
//! assert_eq!(first.tov, 16.0 * t_q);
//! let truth = UnitQuaternion::from_scaled_axis(omega_body * first.tov);
//! assert!(first.q_inertial_to_body.angle_to(&truth) < 1e-14);
//! ```

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Largest supported decimation factor D (keeps the ring buffer small).
pub const MAX_DECIMATION: usize = 64;

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
/// An output filter that cannot be built.
pub enum OutputFilterError {
    #[error("decimation {0} must be in 1..={MAX_DECIMATION}")]
    /// Decimation outside the supported range.
    BadDecimation(usize),
}

/// One filtered output at T_p.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilteredAttitude {
    /// Sequence number of the centre sample (a multiple of D).
    pub seq: u64,
    /// Time of validity: that of the centre sample (s).
    pub tov: f64,
    /// Λ̂ at the output time (filtered).
    pub q_inertial_to_body: UnitQuaternion<f64>,
    /// Filtered body rate (rad/s, in B).
    pub omega_body: Vector3<f64>,
}

/// Triangular linear-phase FIR on small MRP deviations, decimating by D.
#[derive(Debug, Clone)]
pub struct OutputFilter {
    decimation: usize,
    taps: Box<[f64]>,
    rate_taps: Box<[f64]>,
    attitudes: Box<[UnitQuaternion<f64>]>,
    rates: Box<[Vector3<f64>]>,
    times: Box<[f64]>,
    /// Slot the next sample goes to.
    next: usize,
    filled: usize,
    last_seq: Option<u64>,
    restarts: u64,
}

impl OutputFilter {
    /// `decimation` D = T_p/T_q (the paper: 16).
    pub fn new(decimation: usize) -> Result<Self, OutputFilterError> {
        if decimation == 0 || decimation > MAX_DECIMATION {
            return Err(OutputFilterError::BadDecimation(decimation));
        }
        let length = 2 * decimation - 1;
        let d = decimation as f64;
        let taps: Box<[f64]> = (0..length)
            .map(|i| {
                let j = i as f64 - (d - 1.0);
                (d - j.abs()) / (d * d)
            })
            .collect();
        let rate_taps = local_quadratic_taps(&taps, decimation);
        Ok(Self {
            decimation,
            taps,
            rate_taps,
            attitudes: vec![UnitQuaternion::identity(); length].into_boxed_slice(),
            rates: vec![Vector3::zeros(); length].into_boxed_slice(),
            times: vec![0.0; length].into_boxed_slice(),
            next: 0,
            filled: 0,
            last_seq: None,
            restarts: 0,
        })
    }

    /// D = T_p/T_q.
    pub fn decimation(&self) -> usize {
        self.decimation
    }

    /// The filter taps h_j, j = −(D−1)…D−1.
    pub fn taps(&self) -> &[f64] {
        &self.taps
    }

    /// The rate kernel g_j = h_j(a + b j²).
    pub fn rate_taps(&self) -> &[f64] {
        &self.rate_taps
    }

    /// √Σg²: the RMS reduction of white rate noise.
    pub fn rate_white_noise_gain(&self) -> f64 {
        self.rate_taps.iter().map(|g| g * g).sum::<f64>().sqrt()
    }

    /// Delay of the output behind the newest sample, in samples: D − 1.
    pub fn delay_samples(&self) -> usize {
        self.decimation - 1
    }

    /// √Σh²: the RMS reduction of white noise.
    pub fn white_noise_gain(&self) -> f64 {
        self.taps.iter().map(|h| h * h).sum::<f64>().sqrt()
    }

    /// How many times a sequence gap restarted the filter.
    pub fn restarts(&self) -> u64 {
        self.restarts
    }

    /// Forget every sample (after a chain restart or an initialisation).
    pub fn reset(&mut self) {
        self.next = 0;
        self.filled = 0;
        self.last_seq = None;
    }

    /// Adds the estimate at IMU sample `seq` (time of validity `tov`); returns
    /// an output when the centre of the window is on the T_p grid.
    pub fn push(
        &mut self,
        seq: u64,
        tov: f64,
        q_inertial_to_body: &UnitQuaternion<f64>,
        omega_body: &Vector3<f64>,
    ) -> Option<FilteredAttitude> {
        if let Some(last) = self.last_seq {
            if seq != last.wrapping_add(1) {
                self.reset();
                self.restarts += 1;
            }
        }
        self.last_seq = Some(seq);
        let length = self.taps.len();
        self.attitudes[self.next] = *q_inertial_to_body;
        self.rates[self.next] = *omega_body;
        self.times[self.next] = tov;
        self.next = (self.next + 1) % length;
        self.filled = (self.filled + 1).min(length);

        let centre_seq = seq.checked_sub(self.delay_samples() as u64)?;
        if self.filled < length || centre_seq % self.decimation as u64 != 0 {
            return None;
        }
        Some(self.evaluate(centre_seq))
    }

    /// Same as [`Self::push`] with the attitude as the MRP σ (I → B).
    pub fn push_mrp(
        &mut self,
        seq: u64,
        tov: f64,
        sigma_inertial_to_body: &Vector3<f64>,
        omega_body: &Vector3<f64>,
    ) -> Option<FilteredAttitude> {
        let q = quaternion_from_mrp(sigma_inertial_to_body);
        self.push(seq, tov, &q, omega_body)
    }

    fn evaluate(&self, centre_seq: u64) -> FilteredAttitude {
        let length = self.taps.len();
        let half = self.decimation - 1;
        // `next` is the oldest sample; the centre is D − 1 after it.
        let slot = |j: usize| (self.next + j) % length;
        let q_centre = self.attitudes[slot(half)];
        let mut sigma_mismatch = Vector3::zeros();
        let mut omega_body = self.rates[slot(half)] * self.rate_taps[half];
        // Walk outwards from the centre, propagating the reference with the rates.
        let mut q_reference_later = q_centre;
        let mut q_reference_earlier = q_centre;
        for step in 1..=half {
            let (later, earlier) = (half + step, half - step);
            q_reference_later *= self.increment(slot(later - 1), slot(later));
            q_reference_earlier *= self.increment(slot(earlier), slot(earlier + 1)).inverse();
            for (j, q_reference) in [(later, &q_reference_later), (earlier, &q_reference_earlier)] {
                let mismatch = q_reference.inverse() * self.attitudes[slot(j)];
                sigma_mismatch += mrp_shortest(&mismatch) * self.taps[j];
                omega_body += self.rates[slot(j)] * self.rate_taps[j];
            }
        }
        // The centre's own mismatch is zero by construction.
        FilteredAttitude {
            seq: centre_seq,
            tov: self.times[slot(half)],
            q_inertial_to_body: q_centre * quaternion_from_mrp(&sigma_mismatch),
            omega_body,
        }
    }

    /// Rotation from the sample in `from` to the one in `to` implied by the
    /// rates (trapezoid plus the second-order coning term).
    fn increment(&self, from: usize, to: usize) -> UnitQuaternion<f64> {
        let dt = self.times[to] - self.times[from];
        let (w0, w1) = (self.rates[from], self.rates[to]);
        let theta = (w0 + w1) * (0.5 * dt) + w0.cross(&w1) * (dt * dt / 12.0);
        UnitQuaternion::from_scaled_axis(theta)
    }
}

/// g_j = h_j(a + b j²) with Σg = 1 and Σ j²g = 0 (triangle-weighted local
/// quadratic regression evaluated at the centre).
fn local_quadratic_taps(taps: &[f64], decimation: usize) -> Box<[f64]> {
    let half = decimation as f64 - 1.0;
    let moment = |power: i32| -> f64 {
        taps.iter()
            .enumerate()
            .map(|(i, h)| h * (i as f64 - half).powi(power))
            .sum()
    };
    let (m0, m2, m4) = (moment(0), moment(2), moment(4));
    let determinant = m0 * m4 - m2 * m2;
    if determinant.abs() < f64::EPSILON {
        // D = 1: a single tap, nothing to correct.
        return taps.into();
    }
    let (a, b) = (m4 / determinant, -m2 / determinant);
    taps.iter()
        .enumerate()
        .map(|(i, h)| {
            let j = i as f64 - half;
            h * (a + b * j * j)
        })
        .collect()
}

/// σ = λ/(1 + λ₀) of the shortest of ±Λ (so |σ| ≤ 1).
fn mrp_shortest(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (w, v) = (q.w, q.imag());
    if w >= 0.0 {
        v / (1.0 + w)
    } else {
        -v / (1.0 - w)
    }
}

/// λ = 2σ/(1 + σ²), λ₀ = (1 − σ²)/(1 + σ²).
fn quaternion_from_mrp(sigma: &Vector3<f64>) -> UnitQuaternion<f64> {
    let s2 = sigma.norm_squared();
    let scale = 1.0 / (1.0 + s2);
    UnitQuaternion::new_normalize(Quaternion::from_parts(
        (1.0 - s2) * scale,
        sigma * (2.0 * scale),
    ))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const T_Q: f64 = 1.0 / 128.0;
    use crate::units::ARCSEC;

    fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Runs the filter over `n` samples of the attitude function.
    fn run(
        n: u64,
        attitude: impl Fn(f64) -> UnitQuaternion<f64>,
        rate: impl Fn(f64) -> Vector3<f64>,
    ) -> Vec<FilteredAttitude> {
        let mut filter = OutputFilter::new(16).unwrap();
        (0..n)
            .filter_map(|seq| {
                let t = seq as f64 * T_Q;
                filter.push(seq, t, &attitude(t), &rate(t))
            })
            .collect()
    }

    #[test]
    fn taps_have_unit_dc_gain_and_linear_phase() {
        let filter = OutputFilter::new(16).unwrap();
        let taps = filter.taps();
        assert_eq!(taps.len(), 31);
        // Exact in binary: every tap is k/256.
        assert_abs_diff_eq!(taps.iter().sum::<f64>(), 1.0, epsilon = 0.0);
        let first_moment: f64 = taps
            .iter()
            .enumerate()
            .map(|(i, h)| (i as f64 - 15.0) * h)
            .sum();
        assert_abs_diff_eq!(first_moment, 0.0, epsilon = 1e-15);
        for i in 0..31 {
            assert_abs_diff_eq!(taps[i], taps[30 - i], epsilon = 0.0);
        }
        assert_abs_diff_eq!(
            filter.white_noise_gain(),
            (513.0f64 / 12288.0).sqrt(),
            epsilon = 1e-15
        );
        assert_eq!(filter.delay_samples(), 15);
    }

    #[test]
    fn outputs_every_16_samples_at_the_centre_time() {
        let outputs = run(1000, |_| UnitQuaternion::identity(), |_| Vector3::zeros());
        assert_eq!(outputs[0].seq, 16);
        for pair in outputs.windows(2) {
            assert_eq!(pair[1].seq - pair[0].seq, 16);
            assert_abs_diff_eq!(pair[1].tov - pair[0].tov, 16.0 * T_Q, epsilon = 1e-12);
        }
        // Last input is seq 999: last full window centred at 984 = 61·16.
        assert_eq!(outputs.last().unwrap().seq, 976);
    }

    #[test]
    fn constant_rate_rotation_is_reproduced_without_bias() {
        // 5 deg/s about a skew axis, through 180° and beyond (shadow set).
        let omega_body = Vector3::new(1.0, -2.0, 0.5).normalize() * 5f64.to_radians();
        let q0 = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, 0.2, -0.1));
        let attitude = |t: f64| q0 * UnitQuaternion::from_scaled_axis(omega_body * t);
        let outputs = run(128 * 60, attitude, |_| omega_body);
        let mut worst: f64 = 0.0;
        for out in &outputs {
            worst = worst.max(out.q_inertial_to_body.angle_to(&attitude(out.tov)));
            assert_abs_diff_eq!(out.omega_body, omega_body, epsilon = 1e-15);
        }
        assert!(worst < 1e-13, "worst error {worst:e} rad");
    }

    #[test]
    fn angular_acceleration_passes_without_curvature_bias() {
        // Rotation about a fixed skew axis with ε = 1 deg/s² from rest: φ(t) = ½εt².
        let axis = Vector3::new(0.3, -0.4, 0.8).normalize();
        let epsilon = 1f64.to_radians();
        let attitude = |t: f64| UnitQuaternion::from_scaled_axis(axis * (0.5 * epsilon * t * t));
        let outputs = run(128 * 10, attitude, |t| axis * epsilon * t);
        let mut worst: f64 = 0.0;
        for out in &outputs {
            worst = worst.max(out.q_inertial_to_body.angle_to(&attitude(out.tov)));
            assert_abs_diff_eq!(out.omega_body, axis * epsilon * out.tov, epsilon = 1e-15);
        }
        // A plain triangular FIR on the attitude would be off by ½εT²Σj²h = 4.7″.
        let plain_bias = 0.5 * epsilon * T_Q * T_Q * 42.5;
        assert!(plain_bias > 4.0 * ARCSEC);
        assert!(worst < 1e-12, "worst error {worst:e} rad");
    }

    #[test]
    fn coning_motion_is_reproduced() {
        // Rate vector turning at 0.5 rad/s in the body x-y plane, 5 deg/s.
        let rate = |t: f64| Vector3::new((0.5 * t).cos(), (0.5 * t).sin(), 0.2) * 5f64.to_radians();
        // Truth by fine RK4 integration of Λ̇ = ½Λ∘ω.
        let substeps = 64;
        let mut truth = vec![UnitQuaternion::identity()];
        let h = T_Q / substeps as f64;
        let mut q = *UnitQuaternion::<f64>::identity().quaternion();
        for seq in 0..128 * 20 {
            for k in 0..substeps {
                let t = seq as f64 * T_Q + k as f64 * h;
                let f = |t: f64, q: &Quaternion<f64>| q * Quaternion::from_imag(rate(t)) * 0.5;
                let k1 = f(t, &q);
                let k2 = f(t + h / 2.0, &(q + k1 * (h / 2.0)));
                let k3 = f(t + h / 2.0, &(q + k2 * (h / 2.0)));
                let k4 = f(t + h, &(q + k3 * h));
                q += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
            }
            truth.push(UnitQuaternion::from_quaternion(q));
        }
        let outputs = run(
            truth.len() as u64,
            |t| truth[(t / T_Q).round() as usize],
            rate,
        );
        let worst = outputs
            .iter()
            .map(|out| out.q_inertial_to_body.angle_to(&truth[out.seq as usize]))
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-4 * ARCSEC,
            "worst error {:e} arcsec",
            worst / ARCSEC
        );
    }

    #[test]
    fn rate_kernel_reproduces_cubic_rate_profiles() {
        let filter = OutputFilter::new(16).unwrap();
        let g = filter.rate_taps();
        assert_abs_diff_eq!(g.iter().sum::<f64>(), 1.0, epsilon = 1e-14);
        let m2: f64 = g
            .iter()
            .enumerate()
            .map(|(i, g)| (i as f64 - 15.0).powi(2) * g)
            .sum();
        assert_abs_diff_eq!(m2, 0.0, epsilon = 1e-12);
        let profile = |t: f64| Vector3::new(0.01 + 0.02 * t, -0.03 * t * t, 0.004 * t * t * t);
        let outputs = run(128 * 4, |_| UnitQuaternion::identity(), profile);
        for out in &outputs {
            assert_abs_diff_eq!(out.omega_body, profile(out.tov), epsilon = 1e-14);
        }
        // √Σg² computed independently for D = 16.
        assert_abs_diff_eq!(
            filter.rate_white_noise_gain(),
            0.288_896_239,
            epsilon = 1e-9
        );
    }

    #[test]
    fn an_attitude_step_is_spread_symmetrically_over_the_window() {
        // An observer correction of 1″ about x at seq 400 on a body at rest.
        let step = UnitQuaternion::from_scaled_axis(Vector3::x() * ARCSEC);
        let attitude = |t: f64| {
            if t >= 400.0 * T_Q {
                step
            } else {
                UnitQuaternion::identity()
            }
        };
        let outputs = run(800, attitude, |_| Vector3::zeros());
        for out in &outputs {
            let seen = out.q_inertial_to_body.scaled_axis().x / ARCSEC;
            // Fraction of the taps at or after the step.
            let expected: f64 = OutputFilter::new(16)
                .unwrap()
                .taps()
                .iter()
                .enumerate()
                .filter(|(i, _)| out.seq as i64 + *i as i64 - 15 >= 400)
                .map(|(_, h)| h)
                .sum();
            assert_abs_diff_eq!(seen, expected, epsilon = 1e-9);
        }
        let at_step = outputs.iter().find(|o| o.seq == 400).unwrap();
        assert_abs_diff_eq!(
            at_step.q_inertial_to_body.scaled_axis().x / ARCSEC,
            0.5 + 1.0 / 32.0,
            epsilon = 1e-9
        );
    }

    #[test]
    fn white_noise_is_reduced_by_the_tap_norm() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let sigma = 1.0 * ARCSEC;
        let omega_body = Vector3::new(0.0, 1.0, 0.0) * 1f64.to_radians();
        let attitude = |t: f64| UnitQuaternion::from_scaled_axis(omega_body * t);
        let mut filter = OutputFilter::new(16).unwrap();
        let (mut sum_sq, mut count) = (0.0, 0usize);
        for seq in 0..128 * 2000u64 {
            let t = seq as f64 * T_Q;
            let noise =
                Vector3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng)) * sigma;
            let noisy = attitude(t) * UnitQuaternion::from_scaled_axis(noise);
            if let Some(out) = filter.push(seq, t, &noisy, &omega_body) {
                let error = (attitude(out.tov).inverse() * out.q_inertial_to_body).scaled_axis();
                sum_sq += error.norm_squared() / 3.0;
                count += 1;
            }
        }
        let reduction = (sum_sq / count as f64).sqrt() / sigma;
        // Theory 0.2043; 16000 outputs × 3 axes: ±1.5 % statistical.
        assert_abs_diff_eq!(reduction, filter.white_noise_gain(), epsilon = 0.01);
    }

    #[test]
    fn a_sequence_gap_restarts_the_window() {
        let mut filter = OutputFilter::new(16).unwrap();
        let q = UnitQuaternion::identity();
        let w = Vector3::zeros();
        let mut outputs = Vec::new();
        for seq in (0..40u64).chain(50..100) {
            if let Some(out) = filter.push(seq, seq as f64 * T_Q, &q, &w) {
                outputs.push(out.seq);
            }
        }
        // Before the gap: centre 16 (needs 31). After: first full window 50..80,
        // centres from 65; the first multiple of 16 is 80 (needs input 95).
        assert_eq!(outputs, vec![16, 80]);
        assert_eq!(filter.restarts(), 1);
    }

    #[test]
    fn mrp_input_matches_quaternion_input() {
        let omega_body = Vector3::new(0.02, 0.01, -0.03);
        let mut by_q = OutputFilter::new(16).unwrap();
        let mut by_mrp = OutputFilter::new(16).unwrap();
        for seq in 0..200u64 {
            let t = seq as f64 * T_Q;
            let q = UnitQuaternion::from_scaled_axis(omega_body * t);
            let sigma = mrp_shortest(&q);
            let a = by_q.push(seq, t, &q, &omega_body);
            let b = by_mrp.push_mrp(seq, t, &sigma, &omega_body);
            match (a, b) {
                (Some(a), Some(b)) => {
                    assert!(a.q_inertial_to_body.angle_to(&b.q_inertial_to_body) < 1e-15)
                }
                (None, None) => {}
                _ => panic!("outputs out of step at {seq}"),
            }
        }
    }

    #[test]
    fn bad_decimation_is_a_typed_error() {
        assert_eq!(
            OutputFilter::new(0).err(),
            Some(OutputFilterError::BadDecimation(0))
        );
        assert_eq!(
            OutputFilter::new(65).err(),
            Some(OutputFilterError::BadDecimation(65))
        );
    }
}
