//! One main interval [t_k, t_k+1] (paper §3): compensation of the two-pass
//! spline, ODE45 of σ̇ = F^σ(σ, ω̂_k(τ)) from σ̂_k(0) = MRP(Λ̂_k), the dense
//! points into the estimate history and the output filter, R̂_k at the new
//! front, covariance propagation, maneuver gating and the bias forecast.

use super::health::ChainState;
use super::Estimator;
use crate::estimator::attitude::estimate_history::{EstimateHistory, HistoryPoint};
use crate::estimator::attitude::fusion_gate::ManeuverEdge;
use crate::estimator::attitude::mrp_kinematics::mrp_rate;
use crate::estimator::attitude::observer_error_covariance::forecast_slope_variance;
use crate::estimator::attitude::ode45::{self, Ode45Options};
use crate::estimator::attitude::rotation::{
    mrp_from_quaternion, quaternion_from_mrp, quaternion_from_rotation_vector, rotate_in_body,
};
use crate::estimator::imu::two_pass_filter::{QuinticSegment, RawSegment, MAX_HALF_WINDOW};
use crate::estimator::types::Mode;
use nalgebra::{UnitQuaternion, Vector3};

/// Dense points per main interval, at most 2n.
const MAX_POINTS: usize = 2 * MAX_HALF_WINDOW;

/// Dense output of one main interval: the MRP at τ_j = j·T_q, j = 0..=2n.
type IntervalPoints = [Vector3<f64>; MAX_POINTS + 1];

/// The integration front: the estimate Λ̂_k at the window centre t_k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Front {
    pub(super) seq: u64,
    pub(super) tov: f64,
    pub(super) q_inertial_to_body: UnitQuaternion<f64>,
}

/// The attitude chain: its state, its front and the estimates behind it.
#[derive(Debug, Clone)]
pub(super) struct Chain {
    pub(super) state: ChainState,
    /// The integration front; before initialisation it carries a
    /// provisional attitude (identity at the first interval).
    pub(super) front: Option<Front>,
    pub(super) history: EstimateHistory,
    pub(super) ode_options: Ode45Options,
}

impl Estimator {
    pub(super) fn process_segment(&mut self, segment: &RawSegment) {
        self.stats.segments += 1;
        let start_seq = segment.start_seq;
        let end_seq = start_seq + self.grid.segment_samples;
        let t_start = self.imu.tov(start_seq);
        let t_end = self.imu.tov(end_seq);
        if self.gating.detector.is_maneuvering() {
            if let Some(line) = self.gating.forecast {
                self.compensation.bias_g = line.at(t_start);
            }
            // b̂ follows the line, but the thermal cycle the orbit-harmonic
            // model tracks goes on (with the random-walk model nothing moves).
            if let Some(mekf) = self.observer.mekf.as_mut() {
                let _ = mekf.advance_bias_body(self.grid.main_period);
            }
        } else if let Some(mekf) = self.observer.mekf.as_mut() {
            // The MEKF's bias model moves b̂ between updates.
            let drift = mekf.advance_bias_body(self.grid.main_period);
            self.compensation.bias_g += self.compensation.bias_change_g(&drift);
        }
        let compensated = self.compensation.apply(&segment.spline);
        let Some(front) = self.front_for(start_seq, t_start) else {
            self.restart_chain();
            return;
        };
        let Some(points) = self.integrate_interval(&front.q_inertial_to_body, &compensated) else {
            self.stats.ode_failures += 1;
            self.restart_chain();
            return;
        };
        // The covariance reaches t_end before the points are recorded, so
        // that every output they complete finds the variance of its window
        // (`output/output_covariance.rs`).
        self.settle_output_variance();
        self.propagate_covariance(&compensated);
        self.charge_forecast_error(t_start, t_end);
        self.push_output_variance(t_end);
        self.record_points(start_seq, &points, &compensated);
        let q_end = rotate_in_body(
            &quaternion_from_mrp(&points[self.grid.segment_samples as usize]),
            &quaternion_from_rotation_vector(&self.coning_correction_body(segment)),
        );
        self.chain.front = Some(Front {
            seq: end_seq,
            tov: t_end,
            q_inertial_to_body: q_end,
        });
        let omega_end = compensated.rate(self.grid.main_period);
        self.update_maneuver_state(t_end, &omega_end);
        self.process_pending_stars(t_end);
        self.update_calibration(t_end, &omega_end);
    }

    /// The coning rotation of the interval that the spline does not carry,
    /// in the body frame (δβ maps like a rate: a cross product of two
    /// compensated increments picks up the scale inverse twice).
    fn coning_correction_body(&self, segment: &RawSegment) -> Vector3<f64> {
        self.compensation.g_to_body()
            * segment.coning_correction
            * self.compensation.scale_inverse()
    }

    /// The front the interval starting at `start_seq` integrates from; None
    /// when the front is elsewhere (the chain must restart).
    fn front_for(&mut self, start_seq: u64, t_start: f64) -> Option<Front> {
        match self.chain.front {
            Some(front) if front.seq == start_seq => Some(front),
            Some(_) => None,
            None => {
                // A provisional attitude, so that the history exists when the
                // first star-tracker measurement arrives (usually after the
                // interval that contains its time of validity).
                self.chain.history.clear();
                Some(Front {
                    seq: start_seq,
                    tov: t_start,
                    q_inertial_to_body: UnitQuaternion::identity(),
                })
            }
        }
    }

    /// The dense points into the history and, once initialised, the output
    /// filter (which emits at T_p).
    fn record_points(
        &mut self,
        start_seq: u64,
        points: &IntervalPoints,
        compensated: &QuinticSegment,
    ) {
        let first_point = if self.chain.history.is_empty() { 0 } else { 1 };
        for j in first_point..=self.grid.segment_samples {
            let seq = start_seq + j;
            let tau = j as f64 * self.grid.imu_period;
            let point = HistoryPoint {
                time: self.imu.tov(seq),
                q_inertial_to_body: quaternion_from_mrp(&points[j as usize]),
                omega_body: compensated.rate(tau),
            };
            self.chain.history.push(point);
            if self.chain.state != ChainState::Tracking {
                continue;
            }
            if let Some(filtered) = self.output.filter.push(
                seq,
                point.time,
                &point.q_inertial_to_body,
                &point.omega_body,
            ) {
                self.emit(&filtered);
            }
        }
    }

    /// ODE45 on [0, T_o] from σ̂_k(0) = MRP(Λ̂_k); the MRP at every IMU point.
    fn integrate_interval(
        &mut self,
        q_start: &UnitQuaternion<f64>,
        compensated: &QuinticSegment,
    ) -> Option<IntervalPoints> {
        let n_points = self.grid.segment_samples as usize;
        let imu_period = self.grid.imu_period;
        let mut points: IntervalPoints = [Vector3::zeros(); MAX_POINTS + 1];
        points[0] = mrp_from_quaternion(q_start);
        let mut next = 1usize;
        let rhs = |tau: f64, sigma: &Vector3<f64>| mrp_rate(sigma, &compensated.rate(tau));
        let result = ode45::integrate(
            rhs,
            0.0,
            points[0],
            self.grid.main_period,
            &self.chain.ode_options,
            |step| {
                // Interior points from the continuous extension; the end point
                // is the step's own solution (set below).
                while next < n_points
                    && next as f64 * imu_period <= step.t_end() + 1e-12 * imu_period
                {
                    points[next] = step.eval(next as f64 * imu_period);
                    next += 1;
                }
            },
        );
        let (sigma_end, stats) = result.ok()?;
        self.stats.ode_steps += stats.accepted as u64;
        self.stats.ode_rejected_steps += stats.rejected as u64;
        self.stats.ode_evaluations += stats.evaluations as u64;
        points[n_points] = sigma_end;
        Some(points)
    }

    /// P ← ΦPΦᵀ + Q over T_o, plus the systematic calibration-error
    /// variance. The residual scale/misalignment error M (σ_c per axis) makes
    /// the compensated rate wrong by Mω̂; the part Mω_ref at the rate of the
    /// last update has been absorbed by the bias estimate, so the attitude
    /// error grows as M∫(ω̂ − ω_ref)dτ: with A that angle, each interval adds
    /// σ_c²((A + δ)² − A²) to the attitude variance. Constant-rate scanning
    /// adds nothing; a maneuver adds (σ_c·angle)².
    ///
    /// The gain design charges σ_c² on every axis; the observer's error
    /// covariance (its σ out) and the MEKF's gain covariance take the
    /// calibration's own σ per axis, `TurnErrorModel::variance_per_axis` of
    /// the angle A (the MEKF's σ out carries the calibration error as
    /// consider parameters instead, `mekf/consider_covariance.rs`).
    fn propagate_covariance(&mut self, compensated: &QuinticSegment) {
        let main_period = self.grid.main_period;
        let sigma_c = self.calibration.error_sigma;
        let model = self.calibration.error_model;
        // b̂ follows the forecast's line this interval (`process_segment`).
        let forecast = self.gating.detector.is_maneuvering() && self.gating.forecast.is_some();
        let observer = &mut self.observer;
        let before = observer.turned_since_update;
        observer.turned_since_update +=
            compensated.value(main_period) - observer.omega_at_update * main_period;
        let after = observer.turned_since_update;
        let (a, b) = (after.norm(), before.norm());
        let extra = sigma_c * sigma_c * (a * a - b * b);
        let extra_per_axis = model.variance_per_axis(&after) - model.variance_per_axis(&before);
        let omega_mean = compensated.value(main_period) / main_period;
        observer.propagate_covariances(
            main_period,
            &omega_mean,
            (extra, &extra_per_axis),
            forecast,
        );
    }

    /// The forecast's slope error (per axis, rad²/s⁴): b̂ moved by the bias
    /// steps of the updates over the forecast window.
    fn forecast_slope_variance(&self) -> Vector3<f64> {
        let Some(line) = self.gating.forecast.filter(|l| l.slope != Vector3::zeros()) else {
            return Vector3::zeros();
        };
        let sigma_n = self.observer.noise.star_tracker_sigma;
        let step = match (&self.observer.mekf, &self.observer.error_covariance) {
            (Some(mekf), _) => mekf.bias_step_variance(),
            (None, Some(errors)) => {
                let g2 = self
                    .observer
                    .covariance
                    .map_or(0.0, |c| c.gains(sigma_n).g2);
                errors.bias_step_variance(g2, &Vector3::repeat(sigma_n))
            }
            (None, None) => return Vector3::zeros(),
        };
        // `line.span` may include a star dropout the window reaches over
        // (uninformed time): fewer samples than the span implies, so this
        // slope variance is an approximation; the slope itself is only
        // fitted with 10 s of estimates after the latest gap.
        forecast_slope_variance(&step, self.config.star_tracker.period_s, line.span)
    }

    /// While b̂ follows the forecast its error grows by the slope error
    /// times (t − t̄): the bias variance gains σ_slope²[(t_end − t̄)² −
    /// (t_start − t̄)²] per axis over the interval.
    fn charge_forecast_error(&mut self, t_start: f64, t_end: f64) {
        if !self.gating.detector.is_maneuvering() {
            return;
        }
        let Some(line) = self.gating.forecast else {
            return;
        };
        let (a, b) = (t_start - line.reference_time, t_end - line.reference_time);
        let growth = self.gating.forecast_slope_variance * (b * b - a * a);
        // The gain design does not carry the forecast's error (0 there).
        self.observer.add_bias_variance(0.0, &growth, false);
    }

    /// An IMU gap too long to bridge (`gap_s` without samples) restarts the
    /// chain; the bias estimate is kept, and its covariance is carried over
    /// the gap by the same process model as between updates (P ← ΦPΦᵀ + Q
    /// over `gap_s`: the rate random walk, and in the MEKF the bias-rate
    /// and bias-acceleration terms), so the fixes after the re-initialisation
    /// weigh the kept bias by what it is still worth, not by what it was
    /// worth before the gap. Nothing is known to have turned during the gap
    /// (no calibration-error term). The attitude part is reset from the
    /// first fix anyway.
    pub(super) fn propagate_covariance_over_gap(&mut self, gap_s: f64) {
        if !(gap_s.is_finite() && gap_s > 0.0) || self.chain.state != ChainState::Tracking {
            return;
        }
        let observer = &mut self.observer;
        if let Some(mekf) = observer.mekf.as_mut() {
            // b̂ follows the MEKF's bias model over the gap, as it does
            // every interval (`process_segment`).
            let drift = mekf.advance_bias_body(gap_s);
            self.compensation.bias_g += self.compensation.bias_change_g(&drift);
        }
        let omega = observer.omega_at_update;
        observer.propagate_covariances(gap_s, &omega, (0.0, &Vector3::zeros()), false);
    }

    /// Maneuver edges start/stop the bias forecast; astro-corrected quiet
    /// intervals feed it. A quiet interval with the star tracker stale (a
    /// dropout: b̂ frozen, no fix informs it) does not count toward the
    /// forecast window, so that the next maneuver's forecast still rests on
    /// 20 s of informed estimates, those before the dropout included
    /// (`imu/bias_forecast.rs`). Not after a maneuver, before the first fix
    /// that follows it: that wait belongs to the maneuver, whose estimates
    /// before it must age out.
    fn update_maneuver_state(&mut self, t_end: f64, omega_end: &Vector3<f64>) {
        match self.gating.detector.update(omega_end) {
            Some(ManeuverEdge::Started) => {
                self.gating.forecast = self.gating.forecaster.fit();
                self.gating.forecast_slope_variance = self.forecast_slope_variance();
                self.gating.quiet_since_sample = false;
            }
            Some(ManeuverEdge::Ended) => self.gating.forecast = None,
            None => {}
        }
        if self.gating.detector.is_maneuvering() {
            return;
        }
        match self.mode() {
            Mode::AstroCorrected => {
                // Times increase by construction; a failed push only loses
                // one forecast sample.
                let _ = self.gating.forecaster.push(t_end, self.compensation.bias_g);
                self.gating.quiet_since_sample = true;
            }
            Mode::InertialOnly if self.gating.quiet_since_sample => {
                self.gating
                    .forecaster
                    .extend_over_gap(self.grid.main_period);
            }
            _ => {}
        }
    }
}
