//! IMU input: checks on each increment, gaps (bridged or not), half
//! samples, and the restart of the attitude chain when the stream cannot be
//! trusted.
//!
//! A missing sample is never integrated as zero rate: up to
//! `imu.max_bridged_gap_samples` missing samples in a row are replaced by
//! increments of the two-pass filter's latest fitted rate and acceleration
//! (the cubic fit of the last 9-sample window, paper §3: ω̂ + ε̂·(t − t_c)
//! over each missing period; attitude cost ≈ ½ε·gap², micro-arcseconds
//! for a few samples) and flagged; a longer run restarts the chain. A half
//! sample (one of its two frames lost, [`MissingAxes`]) keeps the axes that
//! arrived and fills the others the same way: it is no gap at all.
use super::health::ChainState;
use super::Estimator;
use crate::estimator::imu::two_pass_filter::TwoPassFilter;
use crate::estimator::imu::two_pass_filter::WindowFit;
use crate::estimator::types::{ImuSample, ImuStatus, MissingAxes};
use nalgebra::Vector3;

/// Sample times kept for the two-pass filter's segments (≥ 3n + bridge).
pub(super) const TOV_RING: usize = 64;

/// Where the IMU stream is, and the two-pass filter it feeds.
#[derive(Debug, Clone)]
pub(super) struct ImuInput {
    pub(super) last_seq: Option<u64>,
    pub(super) last_tov: f64,
    tov_ring: [f64; TOV_RING],
    pub(super) filter: TwoPassFilter,
}

impl ImuInput {
    pub(super) fn new(filter: TwoPassFilter) -> ImuInput {
        ImuInput {
            last_seq: None,
            last_tov: f64::NAN,
            tov_ring: [f64::NAN; TOV_RING],
            filter,
        }
    }

    /// The time of validity of a recent sample.
    pub(super) fn tov(&self, seq: u64) -> f64 {
        self.tov_ring[(seq % TOV_RING as u64) as usize]
    }

    fn record(&mut self, seq: u64, tov: f64) {
        self.tov_ring[(seq % TOV_RING as u64) as usize] = tov;
        self.last_seq = Some(seq);
        self.last_tov = tov;
    }

    /// The newest sample's time of validity, if any.
    pub(super) fn newest_tov(&self) -> Option<f64> {
        self.last_seq.map(|_| self.last_tov)
    }
}

impl Estimator {
    /// Feed one IMU increment. Samples must come in sequence order with
    /// times of validity consistent with it (see the time rules on
    /// [`Estimator`]); outputs it completes wait in the queue.
    pub fn handle_imu(&mut self, sample: ImuSample) {
        self.stats.imu_samples += 1;
        let measured_finite =
            (0..3).all(|i| !sample.missing.is_measured(i) || sample.dtheta_g[i].is_finite());
        if !sample.tov.is_finite() || !measured_finite {
            self.stats.imu_rejected_invalid += 1;
            return;
        }
        if self.imu.last_seq.is_some_and(|last| sample.seq <= last) {
            self.stats.imu_rejected_sequence += 1;
            return;
        }
        match sample.status {
            ImuStatus::Failed | ImuStatus::Saturated => {
                // Treated as missing: the next good sample sees the gap.
                self.stats.imu_rejected_status += 1;
                return;
            }
            ImuStatus::Degraded => {
                self.stats.imu_degraded_samples += 1;
                self.output.health.imu_degraded = true;
            }
            ImuStatus::Ok => {}
        }
        if let Some(last) = self.imu.last_seq {
            let expected = self.imu.last_tov + (sample.seq - last) as f64 * self.grid.imu_period;
            let jump = sample.tov - expected;
            if jump.abs() > self.config.imu.time_tolerance_s {
                self.stats.imu_time_jumps += 1;
                self.restart_chain();
                if jump < 0.0 || jump > self.config.star_tracker.max_age_s {
                    self.reset_time_base();
                }
            } else if sample.seq > last + 1 {
                self.handle_gap(last, sample.seq);
            }
        }
        let Some(dtheta_g) = self.completed_increment(&sample) else {
            // Half a sample before any fit exists: the next sample sees it
            // as missing.
            return;
        };
        self.feed(sample.seq, sample.tov, dtheta_g);
    }

    /// The sample's increment, its missing axes (if any) filled from the
    /// latest fit; `None` when axes are missing and there is no fit yet.
    fn completed_increment(&mut self, sample: &ImuSample) -> Option<Vector3<f64>> {
        if sample.missing == MissingAxes::None {
            return Some(sample.dtheta_g);
        }
        let (centre, fit) = self.imu.filter.latest_fit()?;
        let fitted = self.fitted_increment(self.imu.tov(centre), &fit, sample.tov);
        let mut dtheta_g = sample.dtheta_g;
        for i in (0..3).filter(|&i| !sample.missing.is_measured(i)) {
            dtheta_g[i] = fitted[i];
        }
        self.stats.imu_half_samples += 1;
        self.mark_bridged(sample.seq, sample.seq);
        Some(dtheta_g)
    }

    /// ∫ over (tov − T_q, tov] of ω_c + ε_c (t − t_c): the increment the
    /// window fit centred at `t_centre` predicts for the period ending at `tov`.
    fn fitted_increment(&self, t_centre: f64, fit: &WindowFit, tov: f64) -> Vector3<f64> {
        let imu_period = self.grid.imu_period;
        let t_mid = tov - 0.5 * imu_period - t_centre;
        (fit.rate + fit.accel * t_mid) * imu_period
    }

    /// Missing samples between `last` and `next`.
    fn handle_gap(&mut self, last: u64, next: u64) {
        let missing = next - last - 1;
        self.stats.imu_missing_samples += missing;
        self.stats.imu_gap_events += 1;
        let imu_period = self.grid.imu_period;
        match self.imu.filter.latest_fit() {
            Some((centre, fit)) if missing <= self.config.imu.max_bridged_gap_samples as u64 => {
                let t_centre = self.imu.tov(centre);
                for seq in last + 1..next {
                    let tov = self.imu.last_tov + imu_period;
                    let increment = self.fitted_increment(t_centre, &fit, tov);
                    self.stats.imu_bridged_samples += 1;
                    self.feed(seq, tov, increment);
                }
                self.mark_bridged(last + 1, next - 1);
            }
            _ => {
                let gap_s = missing as f64 * imu_period;
                self.propagate_covariance_over_gap(gap_s);
                self.gating.forecaster.extend_over_gap(gap_s);
                self.restart_chain();
            }
        }
    }

    /// Outputs whose windows (two-pass: ±3n, output filter: ±D) touch the
    /// bridged samples carry the gap flags.
    fn mark_bridged(&mut self, first: u64, last: u64) {
        let reach = 3 * self.grid.half + self.grid.output_decimation;
        self.output
            .health
            .mark_bridged(first.saturating_sub(reach), last + reach);
    }

    /// Break the attitude chain: everything downstream of the IMU restarts.
    /// The bias estimate, its covariance and the calibration are kept (the
    /// bias does not change because samples were lost; after a gap its
    /// covariance has first been aged over the gap,
    /// [`Self::propagate_covariance_over_gap`]).
    pub(super) fn restart_chain(&mut self) {
        self.imu.filter.reset();
        self.imu.last_seq = None;
        self.output.filter.reset();
        self.output.predictor.reset();
        self.output.covariance.clear();
        self.chain.history.clear();
        self.chain.front = None;
        self.gating.detector.reset();
        self.gating.forecast = None;
        self.calibration.pairs.reset();
        if self.chain.state == ChainState::Tracking {
            self.chain.state = ChainState::Lost;
            self.stats.imu_restarts += 1;
            self.output.health.after_restart = true;
        }
    }

    /// The vehicle clock stepped (backwards, or forwards beyond any
    /// star-tracker latency): every time kept from the old time base is
    /// forgotten, so that measurements on the new one are not compared with
    /// it. What is physics, not time — b̂, its covariance, the calibration
    /// and the accumulated rate pairs — is kept.
    fn reset_time_base(&mut self) {
        self.stats.clock_steps += 1;
        self.stars.reset_times();
        self.gating.forecaster.clear();
        self.calibration.reset_times();
    }

    fn feed(&mut self, seq: u64, tov: f64, dtheta_g: Vector3<f64>) {
        self.feed_calibration_imu(tov, &dtheta_g);
        self.imu.record(seq, tov);
        self.output
            .predictor
            .push(seq, tov, &dtheta_g, &self.compensation);
        match self.imu.filter.push(seq, dtheta_g) {
            Ok(Some(segment)) => self.process_segment(&segment),
            Ok(None) => {}
            Err(_) => {
                // Contiguity is guaranteed above; a failure here means the
                // chain must restart rather than integrate a hole.
                self.restart_chain();
                return;
            }
        }
        self.emit_current(seq);
    }
}
