//! The core's continuous time base across vehicle clock steps.
//!
//! The estimator integrates IMU increments on a time base that runs with
//! their sample sequence: t = t_ref + (seq − seq_ref)·T_q (the IMU's times
//! of validity, eq. (1) of the paper's increment model read on a regular
//! grid). When the vehicle's clock steps (an emulator or the on-board clock
//! restarted) while the IMU goes on sampling with a contiguous index, the
//! times on the bus jump but the motion does not. Feeding the jump to the
//! core would break its chain (a restart, a wait for the next star fix, as
//! the core must treat a time jump it cannot explain).
//!
//! So the gateway keeps the core on its own time, which does not step:
//! vehicle = core + offset. A step seen at an `IMU_Time` (its time off what
//! the sample count predicts, with the count trusted across it) adds to the
//! offset from the core time of that reference on; everything the core is
//! fed is `vehicle − offset`, and everything it sends out is stamped back on
//! the vehicle clock **as it read at the instant the output describes**
//! ([`CoreTimeBase::to_vehicle`]): an output valid after the step carries the
//! new vehicle time (what a receiver's clock now reads), one valid before it
//! — still in flight, the outputs leave a fixed delay after their time of
//! validity — carries the old time, as the sensor frames of that instant
//! did. A receiver that matches outputs to sensor frames (or to truth) by
//! time therefore finds the right ones on both sides of the step.

/// Steps remembered for stamping outputs: the outputs still in flight span
/// one output delay (156.25 ms), so only steps closer together than that
/// need more than the latest two; four is plenty.
const KEPT_STEPS: usize = 4;

/// Vehicle − core time offset over core time; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreTimeBase {
    /// Offset before the oldest kept step (s).
    base_offset_s: f64,
    /// (core time it applies from, offset from then on) of the latest
    /// steps, oldest first (s).
    steps: [(f64, f64); KEPT_STEPS],
    len: usize,
}

impl Default for CoreTimeBase {
    fn default() -> Self {
        Self::new()
    }
}

impl CoreTimeBase {
    pub fn new() -> Self {
        Self {
            base_offset_s: 0.0,
            steps: [(0.0, 0.0); KEPT_STEPS],
            len: 0,
        }
    }

    /// Vehicle − core time now (s): the sum of the steps absorbed.
    pub fn offset_s(&self) -> f64 {
        match self.len {
            0 => self.base_offset_s,
            n => self.steps[n - 1].1,
        }
    }

    /// A vehicle time on the clock as it reads now, on the core's time base.
    pub fn to_core(&self, vehicle_s: f64) -> f64 {
        vehicle_s - self.offset_s()
    }

    /// The vehicle time of core time `core_s`, on the vehicle clock as it
    /// read at that instant.
    pub fn to_vehicle(&self, core_s: f64) -> f64 {
        let offset = self.steps[..self.len]
            .iter()
            .rev()
            .find(|(from_s, _)| core_s >= *from_s)
            .map_or(self.base_offset_s, |&(_, offset)| offset);
        core_s + offset
    }

    /// The vehicle clock stepped by `step_s` at core time `from_core_s`
    /// (the first instant known to be on the new clock): the core goes on
    /// undisturbed.
    pub fn absorb_step(&mut self, step_s: f64, from_core_s: f64) {
        let offset = self.offset_s() + step_s;
        if self.len == KEPT_STEPS {
            self.base_offset_s = self.steps[0].1;
            self.steps.copy_within(1.., 0);
            self.len -= 1;
        }
        self.steps[self.len] = (from_core_s, offset);
        self.len += 1;
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values: sums of small binary fractions
mod tests {
    use super::*;

    #[test]
    fn without_a_step_core_and_vehicle_time_are_one() {
        let base = CoreTimeBase::new();
        assert_eq!(base.to_core(12.5), 12.5);
        assert_eq!(base.to_vehicle(12.5), 12.5);
    }

    #[test]
    fn a_step_moves_the_vehicle_time_from_its_instant_on() {
        let mut base = CoreTimeBase::new();
        base.absorb_step(-60.0, 100.0);
        // After the step the bus reads 60 s earlier; the core does not.
        assert_eq!(base.to_core(40.125), 100.125);
        assert_eq!(base.to_vehicle(100.125), 40.125);
        // An output valid before the step keeps the old clock's time.
        assert_eq!(base.to_vehicle(99.875), 99.875);
    }

    #[test]
    fn steps_add_up_and_old_ones_are_folded() {
        let mut base = CoreTimeBase::new();
        for k in 0..6 {
            base.absorb_step(1.0, f64::from(k) * 10.0);
        }
        assert_eq!(base.offset_s(), 6.0);
        assert_eq!(base.to_vehicle(55.0), 61.0);
        assert_eq!(base.to_vehicle(25.0), 28.0);
        // Before the oldest step kept (at 20 s): the offset before it.
        assert_eq!(base.to_vehicle(5.0), 7.0);
    }
}
