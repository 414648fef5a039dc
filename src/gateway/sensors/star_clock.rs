//! The star tracker's time base against the IMU's: star-tracker clock
//! steps detected, counted and resynchronised.
//!
//! A star tracker measures on its own cadence, t_k = t_0 + k·Δt (+ jitter
//! of a few ms), and stamps each measurement on its clock. When that clock
//! steps on its own — the tracker restarted and counts from another origin,
//! or it lost and regained the vehicle time — every later `ST_Time` is off
//! the IMU's time base by the step, and the core would refuse them for ever
//! as stale (or, for a step of less than `star_tracker.max_age_s`, fuse
//! them at the wrong instant).
//!
//! Detection needs no rolling counter (which a restart resets): the number
//! of tracker periods between two measurements is read from the IMU time
//! that passed between their arrivals, n = round(ΔT_imu/Δt), minus any
//! IMU clock step seen in between; a measurement more than
//! `star_clock_step_tolerance_s` off t_last + n·Δt is a step of the
//! tracker's clock (the cadence's phase is the mean of the last 8
//! measurements, so one measurement's jitter does not make a step). Resync:
//! from then on the step is taken off every star-tracker time, measured as
//! the mean offset of the first 8 measurements after it from the pre-step
//! cadence (to about jitter/√8 ≈ 0.4 ms RMS for the paper's ±2 ms).
//!
//! A vehicle clock step moves both sensors, the IMU's times and the
//! tracker's by the same s. The IMU's step (seen at an `IMU_Time`,
//! [`StarClock::on_imu_step`], measured there to the microsecond) moves the
//! correction by s, so that tracker times still on the old clock land on the
//! new IMU base; it is then pending until the tracker shows it. A later
//! measurement is judged against both clocks: off the cadence by ≈ 0 it is
//! on the old clock, by ≈ s on the new one, and the correction drops the IMU's
//! s exactly (no resync over 8 measurements, so no cadence jitter enters the
//! times). Its epoch is *ambiguous* when both fit (|s| within twice the
//! tolerance) or when it cannot be judged (the IMU silent, so the periods
//! between measurements cannot be counted): such a measurement is dropped
//! ([`StarTime::ambiguous_step_s`], counted by the assembler) rather than
//! fused up to s off its instant; after [`SETTLE`] ambiguous ones in a row
//! the mean of their deviations (the jitter averaged) decides which clock the
//! tracker is on. When the tracker's step arrives first (its measurement
//! before the `IMU_Time`), it begins a resync as for a step of its own, and
//! the IMU's step of the same size undoes it: the correction is back where
//! it was, the tracker on the new clock. Either way a vehicle step is counted
//! as a star-tracker clock step only if the tracker is still off the IMU's
//! time base at the next measurement.

/// Measurements whose phase on the cadence predicts the next one.
const REFERENCE: usize = 8;

/// Measurements after a step whose offsets are averaged into the resync;
/// they then become the reference, so as many as it holds.
const SETTLE: usize = REFERENCE;

/// Recent measurements on the IMU's time base: (time, period index).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Reference {
    items: [(f64, u64); REFERENCE],
    len: usize,
}

impl Reference {
    fn new() -> Reference {
        Reference {
            items: [(0.0, 0); REFERENCE],
            len: 0,
        }
    }

    fn push(&mut self, tov: f64, index: u64) {
        if self.len == REFERENCE {
            self.items.copy_within(1.., 0);
            self.len -= 1;
        }
        self.items[self.len] = (tov, index);
        self.len += 1;
    }

    /// The time the cadence puts period `index` at: the mean phase of the
    /// measurements kept (each one's jitter averaged out).
    fn predict(&self, index: u64, period_s: f64) -> Option<f64> {
        let items = &self.items[..self.len];
        (!items.is_empty()).then(|| {
            items
                .iter()
                .map(|&(tov, i)| tov + (index as f64 - i as f64) * period_s)
                .sum::<f64>()
                / items.len() as f64
        })
    }

    fn shift(&mut self, by_s: f64) {
        for item in &mut self.items[..self.len] {
            item.0 += by_s;
        }
    }
}

/// The measurements after a step, until the resync has averaged them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Settling {
    /// The step seen at the first of them (s).
    step_s: f64,
    /// The correction before the step (s): back to it when the IMU's step
    /// of the same size follows (a vehicle step the tracker showed first).
    correction_before_s: f64,
    /// Σ (sent time − the time the pre-step cadence predicts).
    offset_sum_s: f64,
    /// (sent time, period index) of each, uncorrected.
    taken: Reference,
}

/// Star-tracker time base supervision; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StarClock {
    /// Δt (s).
    period_s: f64,
    /// Deviation from the cadence beyond which the tracker's clock stepped (s).
    tolerance_s: f64,
    /// Added to a star-tracker time to put it on the IMU's time base (s).
    correction_s: f64,
    /// The newest IMU time of validity when the last measurement arrived.
    last_imu_s: Option<f64>,
    /// IMU clock steps since the last measurement (s).
    imu_steps_since_last_s: f64,
    /// Period index of the last measurement (counted on the IMU time).
    index: u64,
    reference: Reference,
    settling: Option<Settling>,
    /// A step was applied at the last measurement; count it at the next
    /// one if the tracker is still off the IMU's time base.
    unconfirmed: bool,
    /// A vehicle step the IMU showed and the tracker not yet.
    vehicle_step: Option<PendingVehicleStep>,
}

/// A vehicle clock step seen at the IMU, until the tracker's times show it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PendingVehicleStep {
    /// s (sum of the IMU's steps not yet shown).
    step_s: f64,
    /// Σ deviation from the cadence of the ambiguous measurements in a row.
    ambiguous_sum_s: f64,
    ambiguous_len: usize,
}

/// Which clock a measurement's time is on while a vehicle step is pending.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Clock {
    /// Not yet stepped: the correction holds.
    Old,
    /// Stepped with the IMU: the IMU's step comes off the correction.
    New,
    /// Both fit: dropped.
    Ambiguous,
}

/// What [`StarClock::place`] made of one star-tracker time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StarTime {
    /// On the IMU's time base (s).
    pub tov: f64,
    /// The tracker's clock stepped at this measurement by this much (s).
    pub step_s: Option<f64>,
    /// A star-tracker clock step of its own (not the vehicle's, which moved
    /// the IMU too) is confirmed: count it.
    pub confirmed_step: bool,
    /// The measurement's epoch is ambiguous across this pending vehicle
    /// step (s): which clock it is on cannot be told; drop it.
    pub ambiguous_step_s: Option<f64>,
}

impl StarClock {
    pub fn new(period_s: f64, tolerance_s: f64) -> StarClock {
        StarClock {
            period_s,
            tolerance_s,
            correction_s: 0.0,
            last_imu_s: None,
            imu_steps_since_last_s: 0.0,
            index: 0,
            reference: Reference::new(),
            settling: None,
            unconfirmed: false,
            vehicle_step: None,
        }
    }

    /// The IMU's time base stepped by `step_s` (a vehicle clock step seen at
    /// an `IMU_Time`): star-tracker times not yet stepped move with it.
    pub fn on_imu_step(&mut self, step_s: f64) {
        self.imu_steps_since_last_s += step_s;
        self.reference.shift(step_s);
        let shown_first = self
            .settling
            .filter(|s| self.unconfirmed && (s.step_s - step_s).abs() <= self.tolerance_s);
        if let Some(settling) = shown_first {
            // The tracker's times moved with the vehicle's a moment before
            // the IMU's did: no step of its own, nothing pending.
            self.correction_s = settling.correction_before_s;
            self.settling = None;
            self.unconfirmed = false;
            return;
        }
        self.correction_s += step_s;
        match self.settling.as_mut() {
            // A resync under way re-bases the tracker on the IMU's cadence
            // whichever clock it is on.
            Some(settling) => settling.offset_sum_s -= settling.taken.len as f64 * step_s,
            None => {
                let pending = self.vehicle_step.map_or(0.0, |p| p.step_s) + step_s;
                self.vehicle_step = Some(PendingVehicleStep {
                    step_s: pending,
                    ambiguous_sum_s: 0.0,
                    ambiguous_len: 0,
                });
            }
        }
    }

    /// Which clock a measurement `deviation_s` off the cadence is on while
    /// a vehicle step is pending (see the module docs).
    fn judge_clock(&mut self, deviation_s: f64) -> Clock {
        let Some(pending) = self.vehicle_step.as_mut() else {
            return Clock::Old;
        };
        let fits_old = deviation_s.abs() <= self.tolerance_s;
        let fits_new = (deviation_s - pending.step_s).abs() <= self.tolerance_s;
        match (fits_old, fits_new) {
            (true, true) => {
                pending.ambiguous_sum_s += deviation_s;
                pending.ambiguous_len += 1;
                if pending.ambiguous_len < SETTLE {
                    return Clock::Ambiguous;
                }
                // Decided once for good (else a tracker that never steps
                // would lose 7 measurements of each 8).
                let mean = pending.ambiguous_sum_s / pending.ambiguous_len as f64;
                let new = (mean - pending.step_s).abs() < mean.abs();
                self.vehicle_step = None;
                if new {
                    Clock::New
                } else {
                    Clock::Old
                }
            }
            (false, true) => Clock::New,
            (true, false) => {
                pending.ambiguous_len = 0;
                pending.ambiguous_sum_s = 0.0;
                Clock::Old
            }
            // Off both: a step of the tracker's own, whose resync re-bases
            // it on the IMU's cadence.
            (false, false) => {
                self.vehicle_step = None;
                Clock::Old
            }
        }
    }

    /// Place a star-tracker time `raw_s` (as sent, unwrapped) that arrived
    /// when the newest IMU time of validity was `imu_now_s`.
    pub fn place(&mut self, raw_s: f64, imu_now_s: Option<f64>) -> StarTime {
        let confirmed_step =
            std::mem::take(&mut self.unconfirmed) && self.correction_s.abs() > self.tolerance_s;
        let mut step_s = None;
        // While the IMU is silent its time does not move and cannot count
        // the tracker's periods: such measurements pass with the current
        // correction and are neither judged nor kept.
        let counted = imu_now_s
            .filter(|_| raw_s.is_finite())
            .is_some_and(|now| self.advance_index(now));
        let placed = |clock: &StarClock, step_s| StarTime {
            tov: raw_s + clock.correction_s,
            step_s,
            confirmed_step,
            ambiguous_step_s: None,
        };
        let ambiguous = |clock: &StarClock, pending: f64| StarTime {
            ambiguous_step_s: Some(pending),
            ..placed(clock, None)
        };
        if !counted {
            // Unjudged, it may be on either side of a pending vehicle step.
            return match self.vehicle_step {
                Some(pending) => ambiguous(self, pending.step_s),
                None => placed(self, None),
            };
        }
        let Some(p) = self.reference.predict(self.index, self.period_s) else {
            self.reference.push(raw_s + self.correction_s, self.index);
            return placed(self, None);
        };
        if self.settling.is_none() {
            let pending = self.vehicle_step.map_or(0.0, |v| v.step_s);
            match self.judge_clock(raw_s + self.correction_s - p) {
                Clock::Ambiguous => return ambiguous(self, pending),
                Clock::New => {
                    self.correction_s -= pending;
                    self.vehicle_step = None;
                }
                Clock::Old => {}
            }
        }
        let deviation = raw_s + self.correction_s - p;
        if deviation.abs() > self.tolerance_s {
            step_s = Some(deviation);
            self.settling = Some(Settling {
                step_s: deviation,
                correction_before_s: self.correction_s,
                offset_sum_s: 0.0,
                taken: Reference::new(),
            });
            self.unconfirmed = true;
            self.settle(raw_s, p);
        } else if self.settling.is_some() {
            self.settle(raw_s, p);
        } else {
            self.reference.push(raw_s + self.correction_s, self.index);
        }
        placed(self, step_s)
    }

    /// The period index of a measurement arriving at IMU time `now`: the
    /// periods since the last one, read from the IMU time between them.
    /// False when the IMU time has not moved a whole period since the last
    /// one (the IMU is silent, or two measurements in one period).
    fn advance_index(&mut self, now: f64) -> bool {
        if let Some(last) = self.last_imu_s {
            let elapsed = now - last - self.imu_steps_since_last_s;
            let periods = (elapsed / self.period_s).round();
            if !(periods.is_finite() && periods > 0.0) {
                return false;
            }
            self.index = self.index.saturating_add(periods as u64);
        }
        self.last_imu_s = Some(now);
        self.imu_steps_since_last_s = 0.0;
        true
    }

    /// One more measurement after a step: the correction is minus the mean
    /// offset from the pre-step cadence; after `SETTLE` of them it is kept
    /// and they become the reference.
    fn settle(&mut self, raw_s: f64, predicted_s: f64) {
        let Some(settling) = self.settling.as_mut() else {
            return;
        };
        settling.offset_sum_s += raw_s - predicted_s;
        settling.taken.push(raw_s, self.index);
        let taken = settling.taken.len;
        self.correction_s = -settling.offset_sum_s / taken as f64;
        if taken == SETTLE {
            self.reference = settling.taken;
            self.reference.shift(self.correction_s);
            self.settling = None;
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values: no arithmetic on them
mod tests {
    use super::*;

    /// Measurements at 1 Hz arriving 0.1 s after their time (IMU time at
    /// arrival = true time + 0.1), the tracker's clock `offset` off.
    fn feed(clock: &mut StarClock, k: u32, offset: f64, imu_offset: f64) -> StarTime {
        let t = f64::from(k);
        clock.place(t + offset, Some(t + 0.1 + imu_offset))
    }

    /// A 1-Hz tracker (tolerance 20 ms) after 5 measurements on time.
    fn steady_clock() -> StarClock {
        let mut clock = StarClock::new(1.0, 0.02);
        for k in 0..5 {
            feed(&mut clock, k, 0.0, 0.0);
        }
        clock
    }

    #[test]
    fn a_steady_tracker_passes_unchanged_with_jitter() {
        let mut clock = StarClock::new(1.0, 0.02);
        for k in 0..10 {
            let jitter = if k % 2 == 0 { 0.002 } else { -0.002 };
            let placed = feed(&mut clock, k, jitter, 0.0);
            assert_eq!(placed.tov, f64::from(k) + jitter);
            assert!(placed.step_s.is_none() && !placed.confirmed_step);
        }
    }

    #[test]
    fn a_tracker_clock_step_back_is_resynced_and_counted_once() {
        let mut clock = steady_clock();
        let stepped = feed(&mut clock, 5, -60.0, 0.0);
        assert_eq!(stepped.step_s, Some(-60.0));
        assert!((stepped.tov - 5.0).abs() < 1e-9);
        let next = feed(&mut clock, 6, -60.0, 0.0);
        assert!(next.confirmed_step);
        assert!((next.tov - 6.0).abs() < 1e-9);
        assert!(!feed(&mut clock, 7, -60.0, 0.0).confirmed_step);
    }

    #[test]
    fn a_vehicle_step_moves_both_and_is_not_a_tracker_step() {
        // IMU step first, then the tracker's.
        let mut clock = steady_clock();
        clock.on_imu_step(-60.0);
        let first = feed(&mut clock, 5, -60.0, -60.0);
        assert!((first.tov - (5.0 - 60.0)).abs() < 1e-9);
        let next = feed(&mut clock, 6, -60.0, -60.0);
        assert!(!next.confirmed_step && next.step_s.is_none());
        assert!((next.tov - (6.0 - 60.0)).abs() < 1e-9);
        // The tracker's step first, then the IMU's.
        let mut clock = steady_clock();
        let early = feed(&mut clock, 5, 100.0, 0.0);
        assert!((early.tov - 5.0).abs() < 1e-9);
        clock.on_imu_step(100.0);
        let next = feed(&mut clock, 6, 100.0, 100.0);
        assert!(!next.confirmed_step && next.step_s.is_none());
        assert!((next.tov - 106.0).abs() < 1e-9);
    }

    #[test]
    fn a_vehicle_step_keeps_each_measurement_s_own_time_jitter_and_all() {
        // The IMU's step is known to the microsecond: the tracker's times
        // come over exact, not placed on the cadence (was: ±2 ms off for
        // the 8 measurements of a resync).
        let jitter = |k: u32| 0.002 * (f64::from(k) * 2.399).sin();
        let mut clock = StarClock::new(1.0, 0.02);
        for k in 0..20 {
            let (offset, imu) = if k >= 10 { (60.0, 60.0) } else { (0.0, 0.0) };
            if k == 10 {
                clock.on_imu_step(60.0);
            }
            let placed = feed(&mut clock, k, offset + jitter(k), imu);
            let exact = f64::from(k) + offset + jitter(k);
            assert!((placed.tov - exact).abs() < 1e-9, "k = {k}: {placed:?}");
            assert!(placed.ambiguous_step_s.is_none() && !placed.confirmed_step);
        }
    }

    #[test]
    fn an_unjudged_measurement_across_a_pending_vehicle_step_is_ambiguous() {
        let mut clock = steady_clock();
        clock.on_imu_step(-60.0);
        // The IMU falls silent: the periods cannot be counted, and the
        // tracker may or may not have stepped.
        let placed = clock.place(5.0 - 60.0, Some(4.1 - 60.0));
        assert_eq!(placed.ambiguous_step_s, Some(-60.0));
        // Judged again once the IMU moves: on the new clock, no longer pending.
        let placed = feed(&mut clock, 6, -60.0, -60.0);
        assert!(placed.ambiguous_step_s.is_none());
        assert!((placed.tov - (6.0 - 60.0)).abs() < 1e-9);
        let placed = clock.place(7.0 - 60.0, Some(6.1 - 60.0));
        assert!(placed.ambiguous_step_s.is_none());
    }

    #[test]
    fn a_vehicle_step_within_the_tolerance_is_ambiguous_until_the_mean_decides() {
        let mut clock = steady_clock();
        // 10 ms: off the old cadence by less than the 20-ms tolerance.
        clock.on_imu_step(0.01);
        for k in 5..5 + SETTLE as u32 - 1 {
            let placed = feed(&mut clock, k, 0.01, 0.01);
            assert_eq!(placed.ambiguous_step_s, Some(0.01), "k = {k}");
        }
        let decided = feed(&mut clock, 12, 0.01, 0.01);
        assert!(decided.ambiguous_step_s.is_none());
        assert!((decided.tov - 12.01).abs() < 1e-9);
        assert!(feed(&mut clock, 13, 0.01, 0.01).ambiguous_step_s.is_none());
    }

    #[test]
    fn the_resync_averages_the_jitter_of_the_measurements_after_the_step() {
        let jitter = |k: u32| 0.002 * (f64::from(k) * 2.399).sin();
        let mut clock = StarClock::new(1.0, 0.02);
        let mut worst_single = 0.0f64;
        for k in 0..40 {
            let offset = if k >= 20 { -60.0 } else { 0.0 };
            let placed = feed(&mut clock, k, offset + jitter(k), 0.0);
            let error = placed.tov - (f64::from(k) + jitter(k));
            if (20..28).contains(&k) {
                worst_single = worst_single.max(error.abs());
            }
            if k >= 28 {
                // Settled: the error left is the mean jitter of 8 + 8
                // measurements, not the ±4 ms of one against one.
                assert!(error.abs() < 1e-3, "k = {k}: {error} s");
            }
        }
        assert!(worst_single < 4e-3);
    }

    #[test]
    fn measurements_during_an_imu_silence_are_not_steps() {
        let mut clock = steady_clock();
        // The IMU falls silent at 4.1 s for 5 s.
        for k in 5..10 {
            let placed = clock.place(f64::from(k), Some(4.1));
            assert!(placed.step_s.is_none() && placed.tov == f64::from(k));
        }
        for k in 10..14 {
            let placed = feed(&mut clock, k, 0.0, 0.0);
            assert!(placed.step_s.is_none() && !placed.confirmed_step);
        }
    }

    #[test]
    fn a_long_dropout_and_a_counter_reset_are_not_steps() {
        let mut clock = StarClock::new(1.0, 0.02);
        feed(&mut clock, 0, 0.0, 0.0);
        // 40 periods later (beyond the 4-bit counter's reach).
        let placed = feed(&mut clock, 40, 0.001, 0.0);
        assert!(placed.step_s.is_none());
        assert_eq!(placed.tov, 40.001);
    }
}
