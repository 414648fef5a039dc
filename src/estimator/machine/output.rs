//! The output side: the fixed-capacity queues of attitude outputs, how the
//! delayed output is formed from the filtered estimate and the current-time
//! one from the predictor ([`crate::estimator::output::output_predictor`]),
//! and the `poll_*` methods.

use super::health::ChainState;
use super::Estimator;
use crate::estimator::output::euler312::roll_yaw_pitch_orbital;
use crate::estimator::output::orbit::CircularOrbit;
use crate::estimator::output::output_covariance::OutputCovariance;
use crate::estimator::output::output_filter::{FilteredAttitude, OutputFilter};
use crate::estimator::output::output_predictor::{Anchor, CurrentAttitude, OutputPredictor};
use crate::estimator::types::{AttitudeOutput, Calibration};
use crate::fixed_queue::FixedQueue;
use nalgebra::Vector3;

/// Outputs waiting to be polled.
pub(super) const OUTPUT_QUEUE: usize = 64;

/// A fixed-capacity FIFO of outputs.
pub(super) type OutputQueue<T = AttitudeOutput> = FixedQueue<T, OUTPUT_QUEUE>;

/// Everything between the dense estimate and the caller: output filter,
/// orbit (for roll/yaw/pitch), pending health conditions, the queue.
#[derive(Debug, Clone)]
pub(super) struct OutputStage {
    pub(super) filter: OutputFilter,
    pub(super) orbit: CircularOrbit,
    pub(super) health: super::health::PendingHealth,
    pub(super) queue: OutputQueue,
    /// The current-time output: predictor and its queue.
    pub(super) predictor: OutputPredictor,
    pub(super) current_queue: OutputQueue<CurrentAttitude>,
    /// A calibration accepted and not yet polled.
    pub(super) calibration: Option<Calibration>,
    /// The attitude variance at the recent fronts, for the outputs' σ.
    pub(super) covariance: OutputCovariance,
}

impl Estimator {
    /// The oldest attitude output not yet polled. Outputs come in time of
    /// validity order, one per output period T_p; at most 64 wait, older
    /// ones are dropped (counted in `outputs_dropped`).
    pub fn poll_output(&mut self) -> Option<AttitudeOutput> {
        self.output.queue.pop()
    }

    /// The oldest current-time output not yet polled: the estimate carried
    /// forward to the newest IMU sample (time of validity = that sample's),
    /// one per T_p on the same sample grid as [`poll_output`](Self::poll_output)'s,
    /// formed as soon as the sample arrives instead of (D + n)·T_q later. At
    /// most 64 wait; older ones are dropped (counted in
    /// `current_outputs_dropped`).
    pub fn poll_current_output(&mut self) -> Option<CurrentAttitude> {
        self.output.current_queue.pop()
    }

    /// A calibration accepted since the last poll (at most one: a newer one
    /// replaces it). Poll it before [`poll_output`](Self::poll_output): the
    /// outputs queued by the same input were produced with it in use.
    pub fn poll_calibration(&mut self) -> Option<Calibration> {
        self.output.calibration.take()
    }

    /// After IMU sample `seq` went through the chain: follow the front if it
    /// moved, and queue a current-time output on the T_p grid.
    pub(super) fn emit_current(&mut self, seq: u64) {
        if self.chain.state != ChainState::Tracking {
            return;
        }
        let Some(front) = self.chain.front else {
            return;
        };
        let anchor = Anchor {
            seq: front.seq,
            q_inertial_to_body: front.q_inertial_to_body,
        };
        if self.output.predictor.anchor() != Some(anchor) {
            self.output.predictor.rebase(anchor, &self.compensation);
        }
        if !seq.is_multiple_of(self.grid.output_decimation) {
            return;
        }
        let mode = self.mode();
        if let Some(mut current) = self.output.predictor.current(mode) {
            current.q_inertial_to_body =
                self.observer.blend.apply(&current.q_inertial_to_body, mode);
            self.stats.current_outputs += 1;
            if self.output.current_queue.push(current) {
                self.stats.current_outputs_dropped += 1;
            }
        }
    }

    /// The covariance now at the front is the newest front's posterior.
    pub(super) fn settle_output_variance(&mut self) {
        if let Some((attitude, _)) = self.uncertainty_per_axis() {
            self.output
                .covariance
                .settle_newest(&attitude.component_mul(&attitude));
        }
    }

    /// A new front at `time`, with the covariance just propagated to it.
    pub(super) fn push_output_variance(&mut self, time: f64) {
        if let Some((attitude, _)) = self.uncertainty_per_axis() {
            self.output
                .covariance
                .push_front(time, &attitude.component_mul(&attitude));
        }
    }

    /// σ of the output's attitude (through the output filter, at its time
    /// of validity) and of its bias (the front's: b̂ is the front's).
    ///
    /// The filters' bias covariance is that of the *apparent* bias, which
    /// includes the residual scale/misalignment error M times the rate ω_ref
    /// of the last update (b̂ absorbs it; `machine/mod.rs`, observer
    /// uncertainty model). The output reports the physical bias
    /// (1 + m)S^Δ b^g, so that absorbed part, the calibration error model's
    /// variance of Mω_ref per axis, is added: before the first calibration
    /// it is most of the error. The MEKF's σ is already that of the
    /// physical bias (its consider parameters carry what b̂ absorbed,
    /// [`crate::estimator::mekf::consider_covariance`]).
    fn output_sigma(&self, filtered: &FilteredAttitude) -> (Vector3<f64>, Vector3<f64>) {
        // Outputs follow the initialisation, which creates the covariance.
        let Some((front_attitude, apparent_bias)) = self.uncertainty_per_axis() else {
            return (Vector3::zeros(), Vector3::zeros());
        };
        let attitude = self
            .output
            .covariance
            .filtered_variance(
                filtered.tov,
                self.grid.imu_period,
                self.output.filter.taps(),
            )
            .map_or(front_attitude, |variance| variance.map(f64::sqrt));
        if self.observer.mekf.is_some() {
            return (attitude, apparent_bias);
        }
        let absorbed = self
            .calibration
            .error_model
            .variance_per_axis(&self.observer.omega_at_update)
            .map(f64::sqrt);
        let bias = apparent_bias.zip_map(&absorbed, f64::hypot);
        (attitude, bias)
    }

    pub(super) fn emit(&mut self, filtered: &FilteredAttitude) {
        let mode = self.mode();
        let (attitude_sigma, bias_sigma_body) = self.output_sigma(filtered);
        let q_inertial_to_body = self
            .observer
            .blend
            .apply(&filtered.q_inertial_to_body, mode);
        let output = AttitudeOutput {
            tov: filtered.tov,
            q_inertial_to_body,
            omega_body: filtered.omega_body,
            bias_g: self.compensation.bias_g,
            attitude_sigma_body: self.observer.blend.apply_sigma(&attitude_sigma, mode),
            bias_sigma_body,
            roll_yaw_pitch_orbital: roll_yaw_pitch_orbital(
                &self.output.orbit.q_inertial_to_orbital(filtered.tov),
                &q_inertial_to_body,
            )
            .to_array(),
            mode,
            health: self.take_health(filtered.seq),
        };
        self.stats.outputs += 1;
        if self.output.queue.push(output) {
            self.stats.outputs_dropped += 1;
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::estimator::types::{HealthFlags, Mode};
    use nalgebra::{UnitQuaternion, Vector3};

    fn output(tov: f64) -> AttitudeOutput {
        AttitudeOutput {
            tov,
            q_inertial_to_body: UnitQuaternion::identity(),
            omega_body: Vector3::zeros(),
            bias_g: Vector3::zeros(),
            attitude_sigma_body: Vector3::zeros(),
            bias_sigma_body: Vector3::zeros(),
            roll_yaw_pitch_orbital: [0.0; 3],
            mode: Mode::AstroCorrected,
            health: HealthFlags::default(),
        }
    }

    #[test]
    fn queue_is_fifo_and_drops_the_oldest_when_full() {
        let mut queue = OutputQueue::new();
        assert!(queue.pop().is_none());
        for i in 0..OUTPUT_QUEUE {
            assert!(!queue.push(output(i as f64)));
        }
        assert!(queue.push(output(OUTPUT_QUEUE as f64)));
        // Output 0 was dropped; the rest come out in order.
        for i in 1..=OUTPUT_QUEUE {
            assert_eq!(queue.pop().unwrap().tov, i as f64);
        }
        assert!(queue.pop().is_none());
    }
}
