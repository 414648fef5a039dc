//! Star-tracker fusion: checks, the pending queue of measurements ahead of
//! the integration front, the Luenberger correction at the measurement's own
//! time of validity (paper §3), and (re)initialisation of the attitude.

use super::attitude_blend::AttitudeBlend;
use super::health::ChainState;
use super::interval::Front;
use super::Estimator;
use crate::estimator::attitude::estimate_history::HistoryPoint;
use crate::estimator::attitude::fusion_gate::{StarChecks, StarRejection};
use crate::estimator::attitude::mounting_correction::MountingCorrections;
use crate::estimator::attitude::observer::{
    corrected_front, correction, correction_with_gain_matrices, inertial_rotation, Correction,
};
use crate::estimator::attitude::observer_error_covariance::{ObserverErrorCovariance, RampLag};
use crate::estimator::attitude::observer_gains::{
    ObserverGains, SingleAxisCovariance, SingleAxisNoise, SteadyStateGains,
};
use crate::estimator::attitude::rotation::{
    error_angle, error_quaternion_body, rotation_vector_from_quaternion,
};
use crate::estimator::attitude::star_head::{BodyAxisCovariances, StarHeadModel};
use crate::estimator::config::{GainSchedule, MAX_REINITIALISE_AFTER_REJECTIONS};
use crate::estimator::mekf::Mekf;
use crate::estimator::types::StarMeasurement;
use nalgebra::Vector3;

/// Star-tracker measurements waiting for the IMU to catch up.
pub(super) const PENDING_STARS: usize = 8;

/// The observer's uncertainty model and the rate its bias estimate refers to.
#[derive(Debug, Clone)]
pub(super) struct Observer {
    pub(super) noise: SingleAxisNoise,
    pub(super) steady: SteadyStateGains,
    pub(super) covariance: Option<SingleAxisCovariance>,
    /// One covariance per body axis, kept when a head is anisotropic (then
    /// it, not `covariance`, gives the gains, the gate and the σ out).
    pub(super) axis_covariances: Option<BodyAxisCovariances>,
    /// Some head's noise differs between axes.
    pub(super) per_axis: bool,
    /// The error covariance of the observer as it runs (its σ out), with
    /// the noise of the errors that exist and the ramp lag of its loop
    /// ([`crate::estimator::attitude::observer_error_covariance`]).
    pub(super) error_covariance: Option<ObserverErrorCovariance>,
    pub(super) error_noise: SingleAxisNoise,
    pub(super) ramp_lag: RampLag,
    /// ω̂ at the last update (the rate whose calibration error the bias
    /// estimate has absorbed) and ∫(ω̂ − ω_ref)dτ since then.
    pub(super) omega_at_update: Vector3<f64>,
    pub(super) turned_since_update: Vector3<f64>,
    /// The MEKF, when `kind = "mekf"`: it then fuses the star tracker, its
    /// gains on the same uncertainty model (ω_ref, angle turned) as the
    /// observer.
    pub(super) mekf: Option<Mekf>,
    /// The calibration filter's attitude blended into the MEKF's outputs
    /// (`mekf.calibration_filter_attitude_weight`, off by default).
    pub(super) blend: AttitudeBlend,
}

impl Observer {
    /// Carries every covariance the observer keeps over `dt`: the gain
    /// design with `extra` attitude variance on every axis, the error
    /// covariances (its σ out, the MEKF at `omega_body`) with
    /// `extra_per_axis`; `forecast`: b̂ follows the bias forecast.
    pub(super) fn propagate_covariances(
        &mut self,
        dt: f64,
        omega_body: &Vector3<f64>,
        (extra, extra_per_axis): (f64, &Vector3<f64>),
        forecast: bool,
    ) {
        if let Some(errors) = self.error_covariance.as_mut() {
            errors.propagate(dt, &self.error_noise, extra_per_axis);
        }
        if let Some(cov) = self.covariance.as_mut() {
            cov.propagate(dt, &self.noise, extra);
        }
        if let Some(covs) = self.axis_covariances.as_mut() {
            covs.propagate(dt, &self.noise, extra);
        }
        if let Some(mekf) = self.mekf.as_mut() {
            mekf.propagate(omega_body, dt, extra_per_axis, forecast);
        }
    }

    /// After a re-initialisation: attitude σ `attitude_sigma`, bias σ
    /// `bias_sigma` (rad, rad/s) in every covariance (the MEKF's attitude
    /// reset, its bias variance raised by σ²).
    pub(super) fn reset_covariances(&mut self, attitude_sigma: f64, bias_sigma: f64) {
        if let Some(cov) = self.covariance.as_mut() {
            cov.reset_attitude(attitude_sigma);
            cov.reset_bias(bias_sigma);
        }
        if let Some(covs) = self.axis_covariances.as_mut() {
            covs.reset_attitude(attitude_sigma);
            covs.reset_bias(bias_sigma);
        }
        if let Some(errors) = self.error_covariance.as_mut() {
            errors.reset_attitude(attitude_sigma);
            errors.reset_bias(bias_sigma);
        }
        if let Some(mekf) = self.mekf.as_mut() {
            mekf.reset_attitude();
            mekf.add_bias_variance(&Vector3::repeat(bias_sigma * bias_sigma));
        }
    }

    /// Bias variance: `jump` (rad²/s²) on every axis in the gain design,
    /// `jump_per_axis` in the error covariances. `apparent`: a jump of the
    /// apparent bias by the calibration error times a rate change, which
    /// the MEKF's error covariance carries itself (its consider parameters,
    /// [`crate::estimator::mekf::consider_covariance`]).
    pub(super) fn add_bias_variance(
        &mut self,
        jump: f64,
        jump_per_axis: &Vector3<f64>,
        apparent: bool,
    ) {
        if let Some(cov) = self.covariance.as_mut() {
            cov.add_bias_variance(jump);
        }
        if let Some(covs) = self.axis_covariances.as_mut() {
            covs.add_bias_variance(jump);
        }
        if let Some(errors) = self.error_covariance.as_mut() {
            errors.add_bias_variance(jump_per_axis);
        }
        match self.mekf.as_mut() {
            Some(mekf) if apparent => mekf.add_apparent_bias_jump(jump_per_axis),
            Some(mekf) => mekf.add_bias_variance(jump_per_axis),
            None => {}
        }
    }
}

/// Star-tracker input: checks, the pending queue, what was used last.
#[derive(Debug, Clone)]
pub(super) struct StarInput {
    pub(super) checks: StarChecks,
    pub(super) pending: [Option<StarMeasurement>; PENDING_STARS],
    pub(super) last_used_tov: Option<f64>,
    /// The head of that measurement: another head's measurement valid at the
    /// same instant (synchronised heads) is not stale.
    pub(super) last_used_head: usize,
    pub(super) last_fused_tov: Option<f64>,
    pub(super) consecutive_rejections: u32,
    /// The measurements rejected in a row by the gate: (t_a, estimate minus
    /// measurement in B), for the re-initialisation's bias re-estimate.
    pub(super) rejected: RejectedSet,
    /// Each head's mounting and noise, head 1 first.
    pub(super) heads: Vec<StarHeadModel>,
    /// The mounting errors of heads 2 and 3 the calibration in use carries,
    /// taken off each measurement the attitude estimators fuse.
    pub(super) mounting: MountingCorrections,
}

/// Consecutive gate rejections kept for the bias re-estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct RejectedSet {
    items: [(f64, Vector3<f64>); MAX_REINITIALISE_AFTER_REJECTIONS as usize],
    len: usize,
}

impl RejectedSet {
    pub(super) fn new() -> RejectedSet {
        RejectedSet {
            items: [(0.0, Vector3::zeros()); MAX_REINITIALISE_AFTER_REJECTIONS as usize],
            len: 0,
        }
    }

    fn clear(&mut self) {
        self.len = 0;
    }

    /// Keep the newest `capacity` (≤ the array) rejections.
    pub(super) fn push(&mut self, t_a: f64, error_body: Vector3<f64>, capacity: usize) {
        let capacity = capacity.clamp(1, self.items.len());
        if self.len == capacity {
            self.items.copy_within(1..capacity, 0);
            self.len -= 1;
        }
        self.items[self.len] = (t_a, error_body);
        self.len += 1;
    }

    /// The straight line e(t) = e̅ + ṡ(t − t̄) through the rejected
    /// innovations by least squares; `Some(ṡ, σ_ṡ/σ_n)` when every residual
    /// is within `tolerance` (the set is one consistent attitude, not a mix
    /// of outliers), else the oldest is dropped.
    pub(super) fn consistent_drift(&mut self, tolerance: f64) -> Option<(Vector3<f64>, f64)> {
        let items = &self.items[..self.len];
        let n = items.len() as f64;
        let t_mean = items.iter().map(|i| i.0).sum::<f64>() / n;
        let e_mean = items.iter().map(|i| i.1).sum::<Vector3<f64>>() / n;
        let stt: f64 = items.iter().map(|i| (i.0 - t_mean).powi(2)).sum();
        if stt <= 0.0 {
            return None;
        }
        let slope = items
            .iter()
            .map(|i| (i.1 - e_mean) * (i.0 - t_mean))
            .sum::<Vector3<f64>>()
            / stt;
        let consistent = items
            .iter()
            .all(|i| (i.1 - e_mean - slope * (i.0 - t_mean)).norm() <= tolerance);
        if consistent {
            Some((slope, 1.0 / stt.sqrt()))
        } else {
            self.items.copy_within(1..self.len, 0);
            self.len -= 1;
            None
        }
    }
}

impl StarInput {
    /// Forget every time of validity (after a clock step).
    pub(super) fn reset_times(&mut self) {
        self.pending = [None; PENDING_STARS];
        self.last_used_tov = None;
        self.last_fused_tov = None;
        self.consecutive_rejections = 0;
        self.rejected.clear();
    }

    /// The time of validity a measurement must be later than: the last one
    /// used, unless that was another head's at the very same instant.
    // Exact on purpose: both times come from the same whole-µs counter.
    #[allow(clippy::float_cmp)]
    fn used_before(&self, measurement: &StarMeasurement) -> Option<f64> {
        self.last_used_tov
            .filter(|&t| !(t == measurement.tov && self.last_used_head != measurement.head))
    }

    /// Put a measurement into the pending queue; when it is full the oldest
    /// makes way (returns true then).
    fn enqueue(&mut self, measurement: StarMeasurement) -> bool {
        if let Some(slot) = self.pending.iter_mut().find(|s| s.is_none()) {
            *slot = Some(measurement);
            return false;
        }
        match self.oldest_pending(f64::INFINITY) {
            Some(i) => {
                self.pending[i] = Some(measurement);
                true
            }
            None => false,
        }
    }

    /// The slot of the oldest pending measurement valid at or before `until`.
    fn oldest_pending(&self, until: f64) -> Option<usize> {
        self.pending
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.filter(|m| m.tov <= until).map(|m| (i, m.tov)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }
}

impl Estimator {
    /// Feed one star-tracker measurement. It is checked at once; if its time
    /// of validity is behind the integration front it is fused now, else it
    /// waits until the IMU reaches it.
    pub fn handle_star(&mut self, measurement: StarMeasurement) {
        self.stats.star_received += 1;
        let newest = self.imu.newest_tov();
        if let Err(reason) =
            self.stars
                .checks
                .precheck(&measurement, newest, self.stars.used_before(&measurement))
        {
            self.reject_star(reason);
            return;
        }
        let Some(head) = self.stars.heads.get(measurement.head) else {
            // A head the configuration does not have.
            self.reject_star(StarRejection::Invalid);
            return;
        };
        // From here on the measured attitude is the body's as configured:
        // the head's configured mounting is taken off (exactly nothing for
        // the identity); its estimated mounting error comes off at fusion.
        let measurement = StarMeasurement {
            q_inertial_to_sensor: head.q_inertial_to_body(&measurement.q_inertial_to_sensor),
            ..measurement
        };
        match self.chain.front {
            Some(front) if measurement.tov <= front.tov => self.fuse_star(&measurement),
            _ => {
                if self.stars.enqueue(measurement) {
                    self.reject_star(StarRejection::Overflow);
                }
            }
        }
    }

    fn reject_star(&mut self, reason: StarRejection) {
        self.stats.count_rejection(reason);
        if reason != StarRejection::Maneuver {
            self.output.health.star_rejected = true;
        }
    }

    /// Fuse, in time order, the pending measurements the front has reached.
    pub(super) fn process_pending_stars(&mut self, t_front: f64) {
        while let Some(i) = self.stars.oldest_pending(t_front) {
            if let Some(measurement) = self.stars.pending[i].take() {
                self.fuse_star(&measurement);
            }
        }
    }

    /// Compare with the estimate at t_a and correct (the observer).
    /// `configured`: the measurement with the head's configured mounting
    /// off, what the calibration filter takes (it estimates the mounting
    /// error itself); the attitude estimators take it with the mounting
    /// error of the calibration in use off as well.
    fn fuse_star(&mut self, configured: &StarMeasurement) {
        let (Some(front), Some(at)) = (self.chain.front, self.chain.history.at(configured.tov))
        else {
            self.reject_star(StarRejection::Stale);
            return;
        };
        if self
            .stars
            .used_before(configured)
            .is_some_and(|t| configured.tov <= t)
        {
            self.reject_star(StarRejection::Stale);
            return;
        }
        let measurement = &StarMeasurement {
            q_inertial_to_sensor: self
                .stars
                .mounting
                .q_inertial_to_body(configured.head, &configured.q_inertial_to_sensor),
            ..*configured
        };
        if self.chain.state != ChainState::Tracking {
            self.feed_calibration_star(configured);
            self.initialise_from(measurement, &at, &front);
            return;
        }
        if let Err(reason) = self.stars.checks.rate_check(&at.omega_body) {
            self.feed_calibration_star(configured);
            self.reject_star(reason);
            return;
        }
        if self.observer.mekf.is_some() {
            self.fuse_star_mekf((configured, measurement), &at, &front);
            return;
        }
        let Some(covariance) = self.observer.covariance else {
            return;
        };
        let head = self.head_model(measurement.head);
        let (angle, innovation_sigma) = match &self.observer.axis_covariances {
            None => {
                let sigma_n = head.cross_boresight_sigma();
                let angle = error_angle(&measurement.q_inertial_to_sensor, &at.q_inertial_to_body);
                (angle, covariance.innovation_sigma(sigma_n))
            }
            Some(covs) => {
                let q_error = error_quaternion_body(
                    &measurement.q_inertial_to_sensor,
                    &at.q_inertial_to_body,
                );
                head.gate_angle(&rotation_vector_from_quaternion(&q_error), covs)
            }
        };
        if let Err(reason) = self.stars.checks.innovation_check(angle, innovation_sigma) {
            self.reject_star(reason);
            self.stats.star_outliers_rejected += 1;
            self.on_gate_rejection(measurement, &at, &front);
            return;
        }
        self.feed_calibration_star(configured);
        self.rebase_calibration_error(&at.omega_body);
        let c = self.observer_correction(measurement, &at, &head);
        self.apply_correction(&c, (measurement.tov, measurement.head), &at, &front);
        self.stars.consecutive_rejections = 0;
        self.stars.rejected.clear();
        self.stats.star_fused += 1;
    }

    /// The MEKF's χ² gate and Joseph update in place of the observer's; the
    /// same rejection counting and re-initialisation after repeated refusals.
    /// (configured, corrected) as in [`Self::fuse_star`].
    fn fuse_star_mekf(
        &mut self,
        (configured, measurement): (&StarMeasurement, &StarMeasurement),
        at: &HistoryPoint,
        front: &Front,
    ) {
        let (q_m, q_at) = (&measurement.q_inertial_to_sensor, &at.q_inertial_to_body);
        // R in B: C diag(σ_c², σ_c², σ_b²) Cᵀ (σ_n² I for the paper's head).
        let r_body = self.head_model(measurement.head).noise_covariance_body();
        let gate = self
            .observer
            .mekf
            .as_ref()
            .map(|m| m.gate_with_noise(q_m, q_at, &r_body));
        if let Some(Err(_)) = gate {
            self.reject_star(StarRejection::Innovation);
            self.stats.star_outliers_rejected += 1;
            self.on_gate_rejection(measurement, at, front);
            return;
        }
        self.feed_calibration_star(configured);
        // The apparent-bias jump enters the covariance before the update.
        self.rebase_calibration_error(&at.omega_body);
        let Some(Ok(c)) = self
            .observer
            .mekf
            .as_mut()
            .map(|m| m.fuse_with_noise(q_m, q_at, &r_body))
        else {
            return;
        };
        self.apply_correction(&c, (measurement.tov, measurement.head), at, front);
        self.update_blend(measurement.tov);
        self.stars.consecutive_rejections = 0;
        self.stars.rejected.clear();
        self.stats.star_fused += 1;
    }

    /// The blend's offset from the MEKF's corrected attitude at t_a and the
    /// calibration filter's there ([`super::attitude_blend`]).
    fn update_blend(&mut self, t_a: f64) {
        if !self.observer.blend.is_on() {
            return;
        }
        let (Some(at), Some((sigma_mekf, _))) = (
            self.chain.history.at(t_a),
            self.observer.mekf.as_ref().and_then(Mekf::uncertainty),
        ) else {
            self.observer.blend.clear();
            return;
        };
        let calibration_filter = self
            .calibration
            .filter
            .as_ref()
            .and_then(|driver| driver.input.attitude_updated_at(t_a));
        self.observer
            .blend
            .update((&at.q_inertial_to_body, &sigma_mekf), calibration_filter);
    }

    /// The measurement model of `head`; the observer's own σ_n for a head
    /// the configuration does not have (refused before it gets here).
    fn head_model(&self, head: usize) -> StarHeadModel {
        self.stars
            .heads
            .get(head)
            .copied()
            .unwrap_or_else(|| StarHeadModel::isotropic(self.observer.noise.star_tracker_sigma))
    }

    /// The observer's correction for one head's measurement: the scalar
    /// gains of the shared covariance (the paper's isotropic head), or, with
    /// the per-axis model, each body axis's own gains for the head's σ about
    /// it ([`crate::estimator::attitude::star_head`]); the shared covariance
    /// is then updated with the head's isotropic-equivalent σ.
    fn observer_correction(
        &mut self,
        measurement: &StarMeasurement,
        at: &HistoryPoint,
        head: &StarHeadModel,
    ) -> Correction {
        let (q_m, q_at) = (&measurement.q_inertial_to_sensor, &at.q_inertial_to_body);
        let Some(covs) = self.observer.axis_covariances.as_mut() else {
            let gains = self.fusion_gains(head.cross_boresight_sigma());
            if let Some(errors) = self.observer.error_covariance.as_mut() {
                errors.update_isotropic(&gains, &head.body_axis_sigmas());
            }
            return correction(q_m, q_at, &gains);
        };
        let kalman = covs.update(head);
        let steady = self.fusion_gains(head.isotropic_equivalent_sigma());
        // `steady` is already scaled by `observer.gain_scale`
        // (`fusion_gains`); the per-axis Kalman gains are scaled here.
        let (g1, g2) = match self.config.observer.gain_schedule {
            GainSchedule::Covariance => {
                let scale = self.config.observer.gain_scale;
                (kalman.0.map(|g| (g * scale).min(1.0)), kalman.1 * scale)
            }
            GainSchedule::SteadyState => (
                nalgebra::Matrix3::identity() * steady.g1,
                nalgebra::Matrix3::identity() * steady.g2,
            ),
        };
        if let Some(errors) = self.observer.error_covariance.as_mut() {
            errors.update_with_matrices(&g1, &g2, &head.body_axis_sigmas());
        }
        correction_with_gain_matrices(q_m, q_at, &g1, &g2)
    }

    /// Gains per the configured schedule (times `observer.gain_scale`) for
    /// a measurement of σ_n (rad); the covariance is updated either way.
    fn fusion_gains(&mut self, sigma_n: f64) -> ObserverGains {
        let kalman = match self.observer.covariance.as_mut() {
            Some(cov) => cov.update(sigma_n),
            None => self.observer.steady.observer_gains(),
        };
        let scheduled = match self.config.observer.gain_schedule {
            GainSchedule::Covariance => kalman,
            GainSchedule::SteadyState => self.observer.steady.observer_gains(),
        };
        self.config.observer.scaled(scheduled)
    }

    /// At an update: the apparent bias has moved by M(ω̂ − ω_ref) since the
    /// last one (variance σ_c²|ω̂ − ω_ref|² in the gain design, per axis
    /// from the calibration's own σ in the error covariances); the new rate
    /// becomes the reference.
    fn rebase_calibration_error(&mut self, omega_body: &Vector3<f64>) {
        let sigma_c = self.calibration.error_sigma;
        let rate_change = omega_body - self.observer.omega_at_update;
        let jump_per_axis = self.calibration.error_model.variance_per_axis(&rate_change);
        let observer = &mut self.observer;
        let jump = rate_change.norm_squared() * sigma_c * sigma_c;
        observer.add_bias_variance(jump, &jump_per_axis, true);
        observer.omega_at_update = *omega_body;
        observer.turned_since_update = Vector3::zeros();
    }

    /// Rotate the history and the front by the correction made at t_a, and
    /// move the bias estimate.
    fn apply_correction(
        &mut self,
        c: &Correction,
        (t_a, head): (f64, usize),
        at: &HistoryPoint,
        front: &Front,
    ) {
        let q_front = corrected_front(
            &front.q_inertial_to_body,
            &at.q_inertial_to_body,
            c,
            front.tov - t_a,
        );
        self.chain
            .history
            .rotate_inertial(&inertial_rotation(&at.q_inertial_to_body, c));
        self.compensation.bias_g += self.compensation.bias_change_g(&c.rate_excess_body);
        self.chain.front = Some(Front {
            q_inertial_to_body: q_front,
            ..*front
        });
        self.stars.last_used_tov = Some(t_a);
        self.stars.last_used_head = head;
        self.stars.last_fused_tov = Some(t_a);
    }

    /// The attitude correction that makes the estimate at t_a equal the
    /// measurement (g1 = 1, bias untouched).
    fn take_measurement(
        &mut self,
        measurement: &StarMeasurement,
        at: &HistoryPoint,
        front: &Front,
    ) {
        let c = correction(
            &measurement.q_inertial_to_sensor,
            &at.q_inertial_to_body,
            &ObserverGains { g1: 1.0, g2: 0.0 },
        );
        self.apply_correction(&c, (measurement.tov, measurement.head), at, front);
    }

    /// A gate rejection: remember it; after
    /// `star_tracker.reinitialise_after_rejections` in a row that agree with
    /// each other the estimate, not the tracker, is presumed wrong.
    fn on_gate_rejection(
        &mut self,
        measurement: &StarMeasurement,
        at: &HistoryPoint,
        front: &Front,
    ) {
        let c = correction(
            &measurement.q_inertial_to_sensor,
            &at.q_inertial_to_body,
            &ObserverGains { g1: 1.0, g2: 0.0 },
        );
        let needed = self.config.star_tracker.reinitialise_after_rejections as usize;
        self.stars.consecutive_rejections += 1;
        self.stars
            .rejected
            .push(measurement.tov, c.error_body, needed);
        if self.stars.rejected.len < needed {
            return;
        }
        let sigma_n = self.observer.noise.star_tracker_sigma;
        let tolerance = self.stars.checks.gate_width(sigma_n);
        if let Some((drift, slope_sigma_per_noise)) =
            self.stars.rejected.consistent_drift(tolerance)
        {
            self.reinitialise_from(
                &c,
                (measurement.tov, measurement.head),
                at,
                front,
                &drift,
                slope_sigma_per_noise,
            );
        }
    }

    /// Re-initialisation from a consistent set of rejected measurements:
    /// the attitude is taken from the newest (g1 = 1) and the bias is
    /// re-estimated from the drift of the innovations over the set — the
    /// estimate's rate excess — instead of being kept (a bias corrupted by an
    /// outlier fused earlier would otherwise drive the estimate off again).
    fn reinitialise_from(
        &mut self,
        c: &Correction,
        (t_a, head): (f64, usize),
        at: &HistoryPoint,
        front: &Front,
        drift_body: &Vector3<f64>,
        slope_sigma_per_noise: f64,
    ) {
        let c = Correction {
            rate_excess_body: *drift_body,
            ..*c
        };
        self.apply_correction(&c, (t_a, head), at, front);
        self.rebase_calibration_error(&at.omega_body);
        // The covariance says what the re-estimate is worth: attitude σ_n,
        // bias σ of the drift fit, so the outputs stay unconverged until
        // fusions have brought the bias σ under `health.max_bias_sigma`.
        let sigma_n = self.observer.noise.star_tracker_sigma;
        let bias_sigma = sigma_n * slope_sigma_per_noise;
        self.observer.reset_covariances(sigma_n, bias_sigma);
        self.stars.consecutive_rejections = 0;
        self.stars.rejected.clear();
        self.stats.star_reinitialisations += 1;
    }

    /// Initial condition (paper: "formed by AS signals in the time moment t_0
    /// only"): the provisional trajectory is rotated, as a whole, so that the
    /// estimate at t_a equals the measurement; the bias estimate (kept across
    /// a restart) stays.
    fn initialise_from(&mut self, measurement: &StarMeasurement, at: &HistoryPoint, front: &Front) {
        self.take_measurement(measurement, at, front);
        let sigma_n = self.observer.noise.star_tracker_sigma;
        let initial_bias_sigma = self.config.initial_bias_sigma();
        let observer = &mut self.observer;
        match observer.covariance.as_mut() {
            Some(cov) => cov.reset_attitude(sigma_n),
            None => {
                observer.covariance = Some(SingleAxisCovariance::new(sigma_n, initial_bias_sigma))
            }
        }
        match observer.error_covariance.as_mut() {
            Some(errors) => errors.reset_attitude(sigma_n),
            None => {
                observer.error_covariance =
                    Some(ObserverErrorCovariance::new(sigma_n, initial_bias_sigma))
            }
        }
        if observer.per_axis {
            match observer.axis_covariances.as_mut() {
                Some(covs) => covs.reset_attitude(sigma_n),
                None => {
                    observer.axis_covariances =
                        Some(BodyAxisCovariances::new(sigma_n, initial_bias_sigma))
                }
            }
        }
        if let Some(mekf) = observer.mekf.as_mut() {
            mekf.reset_attitude();
        }
        observer.blend.clear();
        observer.omega_at_update = at.omega_body;
        observer.turned_since_update = Vector3::zeros();
        self.stars.consecutive_rejections = 0;
        self.output.filter.reset();
        self.chain.state = ChainState::Tracking;
        self.stats.star_initialisations += 1;
    }
}
