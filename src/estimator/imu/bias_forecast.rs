//! Forecast of the gyro bias while the astronomical correction is disabled
//! (paper §3 end and §5: "the IMU astronomical correction is temporarily
//! disabled when ω(t) ≥ 1 deg/s … estimation continues using the forecast of
//! the b̂ variation"; "the forecast … in the last sliding window with duration
//! of 20 seconds").
//!
//! The observer's bias estimates b̂_k (one per T_o while astro-corrected) are
//! kept in a fixed-capacity ring buffer covering the last `window` seconds
//! of informed time (below; capacity ⌊window/T_o⌉ + 1, allocated once).
//! When a maneuver starts the caller fits the straight line
//! b̂(t) = b̄ + ḃ(t − t̄) by least squares,
//! per axis, with the reference time t̄ at the mean sample time (so the two
//! coefficients are uncorrelated and well conditioned), and evaluates it at
//! any time during the maneuver.
//!
//! The window's length is measured in *informed* time: time without
//! estimates that the caller declares uninformed
//! ([`BiasForecaster::extend_over_gap`]) does not count. Two kinds are: an
//! IMU outage that restarted the attitude chain, and a star-tracker dropout
//! in a quiet phase (b̂ frozen, no fix to inform it). Each sample keeps its
//! informed time τ = t − (uninformed time declared before it); the window
//! holds the samples within `window` of the newest in τ, so it reaches back
//! over such gaps until 20 s of estimates are behind the forecast (the bias
//! does not change in a few seconds; the estimates before the gap are as good
//! as they were). The line is fitted in t. A maneuver is not such a gap
//! (the caller does not declare it): b̂ followed the forecast, not fixes,
//! and the slew may have moved the apparent bias, so the estimates before it
//! age out in t.
//!
//! With fewer samples than the window the fit uses what is there; when the
//! samples span less than `min_span_for_slope` (default: half the window) the
//! slope is too noisy to extrapolate over a maneuver and the forecast is the
//! mean (slope 0); with no samples there is no forecast. Across a gap the
//! span that counts is that of the samples after it: a line through
//! estimates on both sides of a gap is set by the offset between the two
//! groups, and right after a star dropout or an IMU outage b̂ is in its
//! re-convergence transient (the fixes after the gap teach it the attitude
//! error the gap left), so that offset is the transient, not a drift; with
//! less than `min_span_for_slope` after the gap the forecast is the mean of
//! the whole window, before the gap included.
//!
//! ```
//! use ads_gateway::estimator::imu::bias_forecast::BiasForecaster;
//! use nalgebra::Vector3;
//!
//! let mut forecaster = BiasForecaster::new(20.0, 1.0 / 16.0).unwrap();
//! for k in 0..400 {
//!     let t = k as f64 / 16.0;
//!     forecaster.push(t, Vector3::new(1e-6, 0.0, 0.0) + Vector3::new(1e-8, 0.0, 0.0) * t).unwrap();
//! }
//! let line = forecaster.fit().unwrap();
//! assert!((line.at(60.0).x - (1e-6 + 60.0 * 1e-8)).abs() < 1e-15);
//! ```

use nalgebra::Vector3;

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
/// Why a forecaster could not be built or fed.
pub enum BiasForecastError {
    #[error("forecast window {0} s must be positive and finite")]
    /// Window not finite or not positive (s).
    BadWindow(f64),
    #[error("sample period {0} s must be positive, finite and not longer than the window")]
    /// Sample period not finite or not positive (s).
    BadSamplePeriod(f64),
    #[error("bias sample is not finite")]
    /// A non-finite time or bias.
    NonFinite,
    #[error("bias sample at {time} s is not after the previous one at {previous} s")]
    /// Times must increase.
    NotIncreasing {
        /// The time offered.
        time: f64,
        /// The newest time stored.
        previous: f64,
    },
}

/// The fitted straight line b̂(t) = b̄ + ḃ(t − t̄).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BiasLine {
    /// t̄: mean time of the samples (s).
    pub reference_time: f64,
    /// b̄: the line's value at t̄ (rad/s, in G).
    pub bias_at_reference: Vector3<f64>,
    /// ḃ (rad/s²); zero when the samples after the latest gap in the window
    /// (all of them without one) span less than `min_span_for_slope`.
    pub slope: Vector3<f64>,
    /// Samples behind the fit.
    pub sample_count: usize,
    /// Time between the oldest and the newest sample (s).
    pub span: f64,
}

impl BiasLine {
    /// The forecast b̂(t).
    pub fn at(&self, t: f64) -> Vector3<f64> {
        self.bias_at_reference + self.slope * (t - self.reference_time)
    }
}

/// Sliding window of bias estimates with a straight-line least-squares fit.
#[derive(Debug, Clone)]
pub struct BiasForecaster {
    window: f64,
    min_span_for_slope: f64,
    times: Box<[f64]>,
    biases: Box<[Vector3<f64>]>,
    /// Uninformed time declared before each sample (s): its informed time
    /// is τ = t − this; equal values mean no gap between two samples.
    uninformed_before: Box<[f64]>,
    /// Index of the oldest sample.
    head: usize,
    len: usize,
    /// Uninformed time declared since the last clear (s).
    uninformed: f64,
}

impl BiasForecaster {
    /// `window` (s, the paper's 20 s) and the estimate period `sample_period`
    /// (s, T_o); the slope needs samples spanning at least `window / 2`.
    pub fn new(window: f64, sample_period: f64) -> Result<Self, BiasForecastError> {
        if !(window.is_finite() && window > 0.0) {
            return Err(BiasForecastError::BadWindow(window));
        }
        if !(sample_period.is_finite() && sample_period > 0.0 && sample_period <= window) {
            return Err(BiasForecastError::BadSamplePeriod(sample_period));
        }
        let capacity = (window / sample_period).round() as usize + 1;
        Ok(Self {
            window,
            min_span_for_slope: window / 2.0,
            times: vec![0.0; capacity].into_boxed_slice(),
            biases: vec![Vector3::zeros(); capacity].into_boxed_slice(),
            uninformed_before: vec![0.0; capacity].into_boxed_slice(),
            head: 0,
            len: 0,
            uninformed: 0.0,
        })
    }

    /// Overrides the minimum time span the samples must cover before a slope
    /// is fitted (s); 0 fits a slope from any two samples.
    pub fn with_min_span_for_slope(mut self, min_span: f64) -> Self {
        self.min_span_for_slope = min_span.max(0.0);
        self
    }

    /// Samples the window holds at most.
    pub fn capacity(&self) -> usize {
        self.times.len()
    }

    /// Samples stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// No sample stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The window length (s).
    pub fn window(&self) -> f64 {
        self.window
    }

    /// Forgets every sample (e.g. after an IMU failure or a re-initialisation).
    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
        self.uninformed = 0.0;
    }

    /// `gap_s` (s) after the newest sample without informed estimates (an
    /// IMU outage, or a stretch of a star dropout): it does not count toward
    /// the window, which reaches back over it (see the module doc) until
    /// every sample from before it has aged out. May be called once per gap
    /// or in pieces. Ignored when empty or not positive and finite.
    pub fn extend_over_gap(&mut self, gap_s: f64) {
        if !self.is_empty() && gap_s.is_finite() && gap_s > 0.0 {
            self.uninformed += gap_s;
        }
    }

    /// Adds the estimate `bias_g` (rad/s, in G) valid at `t` (s); samples
    /// more than `window` of informed time older are dropped. Times must
    /// increase.
    pub fn push(&mut self, t: f64, bias_g: Vector3<f64>) -> Result<(), BiasForecastError> {
        if !(t.is_finite() && bias_g.iter().all(|c| c.is_finite())) {
            return Err(BiasForecastError::NonFinite);
        }
        if let Some(previous) = self.newest_time() {
            if t <= previous {
                return Err(BiasForecastError::NotIncreasing { time: t, previous });
            }
        }
        let capacity = self.capacity();
        if self.len == capacity {
            self.head = (self.head + 1) % capacity;
            self.len -= 1;
        }
        let slot = (self.head + self.len) % capacity;
        self.times[slot] = t;
        self.biases[slot] = bias_g;
        self.uninformed_before[slot] = self.uninformed;
        self.len += 1;
        self.drop_older_than(t - self.uninformed - self.window * (1.0 + 1e-9));
        Ok(())
    }

    /// Least-squares straight line through the samples in the window.
    pub fn fit(&self) -> Option<BiasLine> {
        if self.len == 0 {
            return None;
        }
        let n = self.len as f64;
        let mut time_sum = 0.0;
        let mut bias_sum = Vector3::zeros();
        for (t, b) in self.samples() {
            time_sum += t;
            bias_sum += b;
        }
        let reference_time = time_sum / n;
        let bias_at_reference = bias_sum / n;
        let (oldest, newest) = (self.oldest_time()?, self.newest_time()?);
        let span = newest - oldest;
        let mut slope = Vector3::zeros();
        if self.len >= 2
            && newest - self.newest_run_start()? >= self.min_span_for_slope
            && span > 0.0
        {
            let mut time_moment = 0.0;
            let mut cross_moment = Vector3::zeros();
            for (t, b) in self.samples() {
                let dt = t - reference_time;
                time_moment += dt * dt;
                cross_moment += (b - bias_at_reference) * dt;
            }
            slope = cross_moment / time_moment;
        }
        Some(BiasLine {
            reference_time,
            bias_at_reference,
            slope,
            sample_count: self.len,
            span,
        })
    }

    fn samples(&self) -> impl Iterator<Item = (f64, Vector3<f64>)> + '_ {
        (0..self.len).map(move |i| {
            let slot = (self.head + i) % self.capacity();
            (self.times[slot], self.biases[slot])
        })
    }

    /// Time of the oldest sample after the latest gap declared inside the
    /// window (the oldest sample when there is none).
    #[allow(clippy::float_cmp)] // copies of one accumulator: equal iff no gap between
    fn newest_run_start(&self) -> Option<f64> {
        let newest_slot = (self.head + self.len.checked_sub(1)?) % self.capacity();
        let newest_offset = self.uninformed_before[newest_slot];
        (0..self.len)
            .map(|i| (self.head + i) % self.capacity())
            .find(|&slot| self.uninformed_before[slot] == newest_offset)
            .map(|slot| self.times[slot])
    }

    fn oldest_time(&self) -> Option<f64> {
        (self.len > 0).then(|| self.times[self.head])
    }

    fn newest_time(&self) -> Option<f64> {
        (self.len > 0).then(|| self.times[(self.head + self.len - 1) % self.capacity()])
    }

    /// Drops the samples whose informed time τ is before `limit`.
    fn drop_older_than(&mut self, limit: f64) {
        while self.len > 0 && self.times[self.head] - self.uninformed_before[self.head] < limit {
            self.head = (self.head + 1) % self.capacity();
            self.len -= 1;
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Standard normal deviate (Box–Muller).
    fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    const T_O: f64 = 1.0 / 16.0;
    use crate::units::ARCSEC;

    fn line(t: f64) -> Vector3<f64> {
        Vector3::new(0.5, -0.8, 0.2) * ARCSEC + Vector3::new(1e-3, 2e-3, -5e-4) * ARCSEC * t
    }

    #[test]
    fn capacity_is_window_over_period_plus_one() {
        let forecaster = BiasForecaster::new(20.0, T_O).unwrap();
        assert_eq!(forecaster.capacity(), 321);
    }

    #[test]
    fn exact_line_is_recovered() {
        let mut forecaster = BiasForecaster::new(20.0, T_O).unwrap();
        for k in 0..1000 {
            let t = 100.0 + k as f64 * T_O;
            forecaster.push(t, line(t)).unwrap();
        }
        assert_eq!(forecaster.len(), 321);
        let fit = forecaster.fit().unwrap();
        assert_abs_diff_eq!(fit.span, 20.0, epsilon = 1e-9);
        assert_abs_diff_eq!(fit.slope, line(1.0) - line(0.0), epsilon = 1e-18);
        for t in [150.0, 162.4375, 170.0] {
            assert_abs_diff_eq!(fit.at(t), line(t), epsilon = 1e-17);
        }
    }

    #[test]
    fn forecast_of_a_noisy_linear_drift() {
        // Observer-like noise of 0.01 arcsec/s on each estimate; the forecast
        // 60 s beyond the window's end, compared with the LS theory.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let sigma = 0.01 * ARCSEC;
        let (horizon, trials) = (60.0, 400);
        let mut squared_error = 0.0;
        for _ in 0..trials {
            let mut forecaster = BiasForecaster::new(20.0, T_O).unwrap();
            for k in 0..=320 {
                let t = k as f64 * T_O;
                let b = line(t)
                    + Vector3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng))
                        * sigma;
                forecaster.push(t, b).unwrap();
            }
            let error = forecaster.fit().unwrap().at(20.0 + horizon) - line(20.0 + horizon);
            squared_error += error.x * error.x;
        }
        let rms = (squared_error / trials as f64).sqrt();
        // σ²(t) = σ²(1/N + (t − t̄)²/Σ(tᵢ − t̄)²), N = 321, Σ = N(N²−1)T_o²/12.
        let n = 321.0;
        let sum_dt2 = n * (n * n - 1.0) * T_O * T_O / 12.0;
        let theory = 0.01 * ARCSEC * (1.0 / n + (70.0f64).powi(2) / sum_dt2).sqrt();
        assert!(
            (rms / theory - 1.0).abs() < 0.15,
            "rms {rms:e} theory {theory:e}"
        );
    }

    #[test]
    fn fewer_samples_than_the_window() {
        let mut forecaster = BiasForecaster::new(20.0, T_O).unwrap();
        assert!(forecaster.fit().is_none());
        forecaster.push(3.0, line(3.0)).unwrap();
        let single = forecaster.fit().unwrap();
        assert_eq!(single.sample_count, 1);
        assert_eq!(single.slope, Vector3::zeros());
        assert_abs_diff_eq!(single.at(50.0), line(3.0), epsilon = 1e-20);

        // 5 s of samples: less than half the window, mean only.
        for k in 1..=80 {
            let t = 3.0 + k as f64 * T_O;
            forecaster.push(t, line(t)).unwrap();
        }
        let short = forecaster.fit().unwrap();
        assert_eq!(short.slope, Vector3::zeros());
        assert_abs_diff_eq!(short.at(0.0), line(5.5), epsilon = 1e-17);

        // 12 s of samples: the line is fitted on what is there.
        for k in 81..=192 {
            let t = 3.0 + k as f64 * T_O;
            forecaster.push(t, line(t)).unwrap();
        }
        let partial = forecaster.fit().unwrap();
        assert_eq!(partial.sample_count, 193);
        assert_abs_diff_eq!(partial.at(40.0), line(40.0), epsilon = 1e-17);

        // The threshold can be lowered to fit from any two samples.
        let mut eager = BiasForecaster::new(20.0, T_O)
            .unwrap()
            .with_min_span_for_slope(0.0);
        eager.push(0.0, line(0.0)).unwrap();
        eager.push(T_O, line(T_O)).unwrap();
        assert_abs_diff_eq!(eager.fit().unwrap().at(10.0), line(10.0), epsilon = 1e-17);
    }

    #[test]
    fn samples_older_than_the_window_are_dropped_after_a_gap() {
        let mut forecaster = BiasForecaster::new(20.0, T_O).unwrap();
        for k in 0..100 {
            forecaster
                .push(k as f64 * T_O, Vector3::new(1.0, 0.0, 0.0))
                .unwrap();
        }
        // After a 60-s maneuver the old estimates no longer count.
        forecaster.push(70.0, Vector3::new(2.0, 0.0, 0.0)).unwrap();
        assert_eq!(forecaster.len(), 1);
        assert_abs_diff_eq!(forecaster.fit().unwrap().at(80.0).x, 2.0);
    }

    #[test]
    fn the_window_reaches_over_an_imu_outage_until_its_samples_age_out() {
        let mut forecaster = BiasForecaster::new(20.0, T_O).unwrap();
        // 0 s to 30 s, a 5-s outage, then on from 35 s.
        let mut t = 0.0;
        while t < 30.0 {
            forecaster.push(t, line(t)).unwrap();
            t += T_O;
        }
        forecaster.extend_over_gap(5.0);
        t = 35.0;
        while t < 45.0 + T_O / 2.0 {
            forecaster.push(t, line(t)).unwrap();
            t += T_O;
        }
        // 25 s back from the newest sample: 10 s from before the outage
        // (a plain window would keep 5 s), 10 s after it (enough for a slope).
        let fit = forecaster.fit().unwrap();
        assert_abs_diff_eq!(fit.span, 25.0, epsilon = 1e-9);
        assert_abs_diff_eq!(fit.at(60.0), line(60.0), epsilon = 1e-15);
        // Once the last sample from before the outage is out, the plain
        // 20-s window again.
        while t < 55.0 + T_O {
            forecaster.push(t, line(t)).unwrap();
            t += T_O;
        }
        assert_abs_diff_eq!(forecaster.fit().unwrap().span, 20.0, epsilon = 1e-9);
        while t < 70.0 {
            forecaster.push(t, line(t)).unwrap();
            t += T_O;
        }
        assert_eq!(forecaster.len(), 321);
    }

    /// quick.toml's 20-s star dropout (25–45 s, stale from 28.5 s) in the
    /// scan, then 6 s of fixes before the slew (51–74 s), with b̂ displaced
    /// by a re-convergence step of 0.1″/s after the dropout. `declare`: the
    /// stale intervals are declared uninformed, one by one as the estimator
    /// does; `min_span`: the span the slope needs.
    fn across_a_dropout(declare: bool, min_span: f64, until: f64) -> BiasLine {
        let mut forecaster = BiasForecaster::new(20.0, T_O)
            .unwrap()
            .with_min_span_for_slope(min_span);
        let step = Vector3::new(0.1, 0.0, 0.0) * ARCSEC;
        let mut t = 0.0;
        while t <= until {
            if t <= 28.5 {
                forecaster.push(t, line(0.0)).unwrap();
            } else if t >= 45.0 {
                forecaster.push(t, line(0.0) + step).unwrap();
            } else if declare {
                forecaster.extend_over_gap(T_O);
            }
            t += T_O;
        }
        forecaster.fit().unwrap()
    }

    #[test]
    fn a_star_dropout_in_the_window_is_reached_over_without_a_slope_across_it() {
        // today: `cargo test -p ads-gateway --lib bias_forecast -- --nocapture`
        // prints the forecast's error at the slew's end (74 s) on x: 0.100″/s
        // with the dropout in the window (the mean of the 6 s after it),
        // 0.185″/s with a line across the gap (the step read as a drift),
        // 0.030″/s with the mean of the 20 s of informed estimates.
        let slew_end = 74.0;
        let error = |fit: BiasLine| (fit.at(slew_end) - line(0.0)).x / ARCSEC;
        let in_the_window = across_a_dropout(false, 10.0, 51.0);
        assert_abs_diff_eq!(in_the_window.span, 6.0, epsilon = 1e-9);
        assert_eq!(in_the_window.sample_count, 97);
        let across = across_a_dropout(true, 0.0, 51.0);
        let reached_over = across_a_dropout(true, 10.0, 51.0);
        // 20 s of informed time: 14.5625–28.5 s and 45–51 s.
        assert_eq!(reached_over.sample_count, 321);
        assert_abs_diff_eq!(reached_over.span, 51.0 - 14.5625, epsilon = 1e-9);
        assert_eq!(reached_over.slope, Vector3::zeros());
        let (e_window, e_across, e_over) =
            (error(in_the_window), error(across), error(reached_over));
        println!("error at {slew_end} s: {e_window:.3}, {e_across:.3}, {e_over:.3} arcsec/s");
        assert_abs_diff_eq!(e_window, 0.100, epsilon = 1e-9);
        assert_abs_diff_eq!(e_across, 0.185, epsilon = 1e-3);
        assert_abs_diff_eq!(e_over, 0.1 * 97.0 / 321.0, epsilon = 1e-9);
    }

    #[test]
    fn ten_seconds_after_a_dropout_the_slope_is_fitted_over_the_whole_window() {
        let mut forecaster = BiasForecaster::new(20.0, T_O).unwrap();
        let mut t = 0.0;
        while t <= 55.0 {
            if !(t > 28.5 && t < 45.0) {
                forecaster.push(t, line(t)).unwrap();
            } else {
                forecaster.extend_over_gap(T_O);
            }
            t += T_O;
        }
        // 10 s after the dropout, 10 s before it (18.5625–28.5 s).
        let fit = forecaster.fit().unwrap();
        assert_eq!(fit.sample_count, 321);
        assert_abs_diff_eq!(fit.span, 55.0 - 18.5625, epsilon = 1e-9);
        assert_abs_diff_eq!(fit.slope, line(1.0) - line(0.0), epsilon = 1e-18);
        assert_abs_diff_eq!(fit.at(80.0), line(80.0), epsilon = 1e-15);
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        assert_eq!(
            BiasForecaster::new(0.0, T_O).err(),
            Some(BiasForecastError::BadWindow(0.0))
        );
        assert_eq!(
            BiasForecaster::new(20.0, 30.0).err(),
            Some(BiasForecastError::BadSamplePeriod(30.0))
        );
        let mut forecaster = BiasForecaster::new(20.0, T_O).unwrap();
        forecaster.push(1.0, Vector3::zeros()).unwrap();
        assert_eq!(
            forecaster.push(1.0, Vector3::zeros()),
            Err(BiasForecastError::NotIncreasing {
                time: 1.0,
                previous: 1.0
            })
        );
        assert_eq!(
            forecaster.push(2.0, Vector3::new(f64::NAN, 0.0, 0.0)),
            Err(BiasForecastError::NonFinite)
        );
        assert_eq!(forecaster.len(), 1);
        forecaster.clear();
        assert!(forecaster.is_empty());
    }
}
