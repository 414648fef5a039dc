//! Star-tracker fusion: checks, the pending queue of measurements ahead of
//! the integration front, the Luenberger correction at the measurement's own
//! time of validity (paper §3), and (re)initialisation of the attitude.

use super::health::ChainState;
use super::interval::Front;
use super::Estimator;
use crate::estimator::attitude::estimate_history::HistoryPoint;
use crate::estimator::attitude::fusion_gate::{StarChecks, StarRejection};
use crate::estimator::attitude::observer::{
    corrected_front, correction, inertial_rotation, Correction,
};
use crate::estimator::attitude::observer_gains::{
    ObserverGains, SingleAxisCovariance, SingleAxisNoise, SteadyStateGains,
};
use crate::estimator::attitude::rotation::error_angle;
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
    /// ω̂ at the last update (the rate whose calibration error the bias
    /// estimate has absorbed) and ∫(ω̂ − ω_ref)dτ since then.
    pub(super) omega_at_update: Vector3<f64>,
    pub(super) turned_since_update: Vector3<f64>,
    /// The MEKF, when `kind = "mekf"`: it then fuses the star tracker, on the
    /// same uncertainty model (ω_ref, angle turned) as the observer.
    pub(super) mekf: Option<Mekf>,
}

/// Star-tracker input: checks, the pending queue, what was used last.
#[derive(Debug, Clone)]
pub(super) struct StarInput {
    pub(super) checks: StarChecks,
    pub(super) pending: [Option<StarMeasurement>; PENDING_STARS],
    pub(super) last_used_tov: Option<f64>,
    pub(super) last_fused_tov: Option<f64>,
    pub(super) consecutive_rejections: u32,
    /// The measurements rejected in a row by the gate: (t_a, estimate minus
    /// measurement in B), for the re-initialisation's bias re-estimate.
    pub(super) rejected: RejectedSet,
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
                .precheck(&measurement, newest, self.stars.last_used_tov)
        {
            self.reject_star(reason);
            return;
        }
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
    fn fuse_star(&mut self, measurement: &StarMeasurement) {
        let (Some(front), Some(at)) = (self.chain.front, self.chain.history.at(measurement.tov))
        else {
            self.reject_star(StarRejection::Stale);
            return;
        };
        if self
            .stars
            .last_used_tov
            .is_some_and(|t| measurement.tov <= t)
        {
            self.reject_star(StarRejection::Stale);
            return;
        }
        if self.chain.state != ChainState::Tracking {
            self.feed_calibration_star(measurement);
            self.initialise_from(measurement, &at, &front);
            return;
        }
        if let Err(reason) = self.stars.checks.rate_check(&at.omega_body) {
            self.feed_calibration_star(measurement);
            self.reject_star(reason);
            return;
        }
        if self.observer.mekf.is_some() {
            self.fuse_star_mekf(measurement, &at, &front);
            return;
        }
        let Some(covariance) = self.observer.covariance else {
            return;
        };
        let sigma_n = self.observer.noise.star_tracker_sigma;
        let angle = error_angle(&measurement.q_inertial_to_sensor, &at.q_inertial_to_body);
        if let Err(reason) = self
            .stars
            .checks
            .innovation_check(angle, covariance.innovation_sigma(sigma_n))
        {
            self.reject_star(reason);
            self.stats.star_outliers_rejected += 1;
            self.on_gate_rejection(measurement, &at, &front);
            return;
        }
        self.feed_calibration_star(measurement);
        self.rebase_calibration_error(&at.omega_body);
        let gains = self.fusion_gains();
        let c = correction(
            &measurement.q_inertial_to_sensor,
            &at.q_inertial_to_body,
            &gains,
        );
        self.apply_correction(&c, measurement.tov, &at, &front);
        self.stars.consecutive_rejections = 0;
        self.stars.rejected.clear();
        self.stats.star_fused += 1;
    }

    /// The MEKF's χ² gate and Joseph update in place of the observer's; the
    /// same rejection counting and re-initialisation after repeated refusals.
    fn fuse_star_mekf(&mut self, measurement: &StarMeasurement, at: &HistoryPoint, front: &Front) {
        let (q_m, q_at) = (&measurement.q_inertial_to_sensor, &at.q_inertial_to_body);
        let gate = self.observer.mekf.as_ref().map(|m| m.gate(q_m, q_at));
        if let Some(Err(_)) = gate {
            self.reject_star(StarRejection::Innovation);
            self.stats.star_outliers_rejected += 1;
            self.on_gate_rejection(measurement, at, front);
            return;
        }
        self.feed_calibration_star(measurement);
        // The apparent-bias jump enters the covariance before the update.
        self.rebase_calibration_error(&at.omega_body);
        let Some(Ok(c)) = self.observer.mekf.as_mut().map(|m| m.fuse(q_m, q_at)) else {
            return;
        };
        self.apply_correction(&c, measurement.tov, at, front);
        self.stars.consecutive_rejections = 0;
        self.stars.rejected.clear();
        self.stats.star_fused += 1;
    }

    /// Gains per the configured schedule; the covariance is updated either way.
    fn fusion_gains(&mut self) -> ObserverGains {
        let sigma_n = self.observer.noise.star_tracker_sigma;
        let kalman = match self.observer.covariance.as_mut() {
            Some(cov) => cov.update(sigma_n),
            None => self.observer.steady.observer_gains(),
        };
        match self.config.observer.gain_schedule {
            GainSchedule::Covariance => kalman,
            GainSchedule::SteadyState => self.observer.steady.observer_gains(),
        }
    }

    /// At an update: the apparent bias has moved by M(ω̂ − ω_ref) since the
    /// last one (variance σ_c²|ω̂ − ω_ref|²); the new rate becomes the reference.
    fn rebase_calibration_error(&mut self, omega_body: &Vector3<f64>) {
        let sigma_c = self.calibration.error_sigma;
        let observer = &mut self.observer;
        let jump = (omega_body - observer.omega_at_update).norm_squared() * sigma_c * sigma_c;
        if let Some(cov) = observer.covariance.as_mut() {
            cov.add_bias_variance(jump);
        }
        if let Some(mekf) = observer.mekf.as_mut() {
            mekf.add_bias_variance(jump);
        }
        observer.omega_at_update = *omega_body;
        observer.turned_since_update = Vector3::zeros();
    }

    /// Rotate the history and the front by the correction made at t_a, and
    /// move the bias estimate.
    fn apply_correction(&mut self, c: &Correction, t_a: f64, at: &HistoryPoint, front: &Front) {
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
        self.apply_correction(&c, measurement.tov, at, front);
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
                measurement.tov,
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
        t_a: f64,
        at: &HistoryPoint,
        front: &Front,
        drift_body: &Vector3<f64>,
        slope_sigma_per_noise: f64,
    ) {
        let c = Correction {
            rate_excess_body: *drift_body,
            ..*c
        };
        self.apply_correction(&c, t_a, at, front);
        self.rebase_calibration_error(&at.omega_body);
        // The covariance says what the re-estimate is worth: attitude σ_n,
        // bias σ of the drift fit, so the outputs stay unconverged until
        // fusions have brought the bias σ under `health.max_bias_sigma`.
        let sigma_n = self.observer.noise.star_tracker_sigma;
        let bias_sigma = sigma_n * slope_sigma_per_noise;
        if let Some(cov) = self.observer.covariance.as_mut() {
            cov.reset_attitude(sigma_n);
            cov.reset_bias(bias_sigma);
        }
        if let Some(mekf) = self.observer.mekf.as_mut() {
            mekf.reset_attitude();
            mekf.add_bias_variance(bias_sigma * bias_sigma);
        }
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
        if let Some(mekf) = observer.mekf.as_mut() {
            mekf.reset_attitude();
        }
        observer.omega_at_update = at.omega_body;
        observer.turned_since_update = Vector3::zeros();
        self.stars.consecutive_rejections = 0;
        self.output.filter.reset();
        self.chain.state = ChainState::Tracking;
        self.stats.star_initialisations += 1;
    }
}
