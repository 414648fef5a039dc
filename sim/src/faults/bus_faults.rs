//! Faults of the bus, applied to the scheduled frames in bus order (the
//! frames' run time is their arrival time on the vehicle time base):
//!
//! 1. bus silence: the frame is not delivered;
//! 2. frame loss: not delivered, with probability `rate`;
//! 3. CRC corruption: one random payload bit flipped (a CRC-8 detects every
//!    single-bit error, so the frame always fails its E2E check);
//! 4. duplicate: delivered twice, bit for bit, the copy 1 µs later;
//! 5. reorder: `window` consecutive matching frames are permuted among
//!    their own time slots (arrival times stay in order, contents move);
//! 6. error frames: CAN error frames (protocol violation, form error) every
//!    1/rate_hz s of the window, between the data frames.
//!
//! Each fault draws from its own random stream, once per frame it applies
//! to, so everything is reproducible from the seed.

use std::collections::VecDeque;

use ads_gateway::can::dbc::Database;
use ads_gateway::can::frame::{CanFrame, CanId};
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha20Rng;

use super::config::{FaultsConfig, SENSOR_MESSAGES};
use super::{fault_rng, within, FaultIndex, Hits};
use crate::bus_schedule::BusFrame;
use crate::units::US_PER_S;

/// Error class of the injected error frames: CAN_ERR_PROT (linux/can/error.h).
pub const ERROR_CLASS_PROTOCOL: u32 = 0x0000_0008;
/// Payload: data[2] = CAN_ERR_PROT_FORM, data[3] = CAN_ERR_PROT_LOC_SOF.
pub const ERROR_PAYLOAD: [u8; 8] = [0, 0, 0x02, 0x03, 0, 0, 0, 0];

/// Which messages a frame fault hits (None = every frame).
#[derive(Debug, Clone, PartialEq, Eq)]
struct Filter(Option<Vec<CanId>>);

impl Filter {
    fn new(names: &[String], db: &Database) -> Self {
        if names.is_empty() {
            return Filter(None);
        }
        Filter(Some(
            names
                .iter()
                .filter_map(|n| db.message_by_name(n).map(|m| m.id))
                .collect(),
        ))
    }

    fn matches(&self, id: CanId) -> bool {
        self.0.as_ref().is_none_or(|ids| ids.contains(&id))
    }
}

#[derive(Debug, Clone)]
struct RateFault {
    n: usize,
    start: f64,
    end: f64,
    rate: f64,
    filter: Filter,
}

#[derive(Debug, Clone)]
struct Reorder {
    n: usize,
    start: f64,
    end: f64,
    window: usize,
    filter: Filter,
}

#[derive(Debug, Clone)]
struct ErrorFrames {
    n: usize,
    end: f64,
    start: f64,
    period: f64,
    /// Number of the next error frame (its time is start + k·period, so
    /// no rounding error accumulates).
    k: u64,
}

impl ErrorFrames {
    fn next(&self) -> f64 {
        self.start + self.k as f64 * self.period
    }
}

/// A reorder window being filled: every frame in it, and which of them move.
#[derive(Debug, Clone, Default)]
struct Held {
    reorder: usize,
    frames: Vec<(BusFrame, bool)>,
    moving: usize,
}

/// The bus-fault stage between the scheduler and the log or socket.
#[derive(Debug, Clone)]
pub struct BusFaults {
    /// Bus time (µs since the Unix epoch) of run time 0.
    run_zero_us: u64,
    silence: Vec<(usize, f64, f64)>,
    loss: Vec<RateFault>,
    corruption: Vec<RateFault>,
    duplicate: Vec<RateFault>,
    reorder: Vec<Reorder>,
    error_frames: Vec<ErrorFrames>,
    rngs: Vec<ChaCha20Rng>,
    held: Option<Held>,
    out: VecDeque<BusFrame>,
    pub hits: Vec<Hits>,
}

impl BusFaults {
    /// `run_zero_us`: bus epoch + vehicle start, in µs since the Unix epoch.
    pub fn new(config: &FaultsConfig, seed: u64, run_zero_us: u64, db: &Database) -> Self {
        let index = FaultIndex::new(config);
        let rate = |base: usize, list: &[super::config::FrameRateFault]| -> Vec<RateFault> {
            list.iter()
                .enumerate()
                .map(|(i, f)| RateFault {
                    n: base + i,
                    start: f.start_s,
                    end: f.end_s,
                    rate: f.rate,
                    filter: Filter::new(&f.messages, db),
                })
                .collect()
        };
        debug_assert!(SENSOR_MESSAGES
            .iter()
            .all(|m| db.message_by_name(m).is_some()));
        Self {
            run_zero_us,
            silence: config
                .bus_silence
                .iter()
                .enumerate()
                .map(|(i, s)| (index.bus_silence + i, s.start_s, s.end_s))
                .collect(),
            loss: rate(index.frame_loss, &config.frame_loss),
            corruption: rate(index.crc_corruption, &config.crc_corruption),
            duplicate: rate(index.duplicate, &config.duplicate),
            reorder: config
                .reorder
                .iter()
                .enumerate()
                .map(|(i, r)| Reorder {
                    n: index.reorder + i,
                    start: r.start_s,
                    end: r.end_s,
                    window: r.window as usize,
                    filter: Filter::new(&r.messages, db),
                })
                .collect(),
            error_frames: config
                .error_frames
                .iter()
                .enumerate()
                .map(|(i, e)| ErrorFrames {
                    n: index.error_frames + i,
                    end: e.end_s,
                    start: e.start_s,
                    period: 1.0 / e.rate_hz,
                    k: 0,
                })
                .collect(),
            rngs: (0..index.total).map(|i| fault_rng(seed, i)).collect(),
            held: None,
            out: VecDeque::new(),
            hits: vec![Hits::default(); index.total],
        }
    }

    fn run_time(&self, frame: &BusFrame) -> f64 {
        (frame.arrival_us as f64 - self.run_zero_us as f64) / US_PER_S
    }

    fn bus_time_us(&self, t_run: f64) -> u64 {
        (self.run_zero_us as f64 + (t_run * US_PER_S).round()).max(0.0) as u64
    }

    /// Error frames due up to run time `t` (none while the bus is silent).
    fn error_frames_until(&mut self, t: f64) {
        for e in 0..self.error_frames.len() {
            loop {
                let at = self.error_frames[e].next();
                if at > t || at >= self.error_frames[e].end {
                    break;
                }
                let n = self.error_frames[e].n;
                self.error_frames[e].k += 1;
                if self.silence.iter().any(|&(_, s, end)| within(at, s, end)) {
                    continue;
                }
                if let Ok(frame) =
                    CanFrame::error(CanId::Extended(ERROR_CLASS_PROTOCOL), &ERROR_PAYLOAD)
                {
                    self.hits[n].record(at);
                    let arrival_us = self.bus_time_us(at);
                    self.emit(BusFrame { arrival_us, frame });
                }
            }
        }
    }

    /// Does one of `faults` hit a frame (id, t)? Draws once per applicable fault.
    fn rate_hit(
        faults: &[RateFault],
        rngs: &mut [ChaCha20Rng],
        hits: &mut [Hits],
        id: CanId,
        t: f64,
    ) -> bool {
        let mut hit = false;
        for f in faults {
            if within(t, f.start, f.end)
                && f.filter.matches(id)
                && rngs[f.n].random::<f64>() < f.rate
            {
                hits[f.n].record(t);
                hit = true;
            }
        }
        hit
    }

    /// Feed the next clean frame (in bus order).
    pub fn push(&mut self, frame: BusFrame) {
        let t = self.run_time(&frame);
        self.error_frames_until(t);
        if let Some(&(n, _, _)) = self.silence.iter().find(|&&(_, s, e)| within(t, s, e)) {
            self.hits[n].record(t);
            return;
        }
        let id = frame.frame.id();
        if Self::rate_hit(&self.loss, &mut self.rngs, &mut self.hits, id, t) {
            return;
        }
        let mut frame = frame;
        let corruption = self.corruption.clone();
        for f in &corruption {
            if within(t, f.start, f.end)
                && f.filter.matches(id)
                && self.rngs[f.n].random::<f64>() < f.rate
            {
                let bits = frame.frame.len() * 8;
                if bits > 0 {
                    let bit = self.rngs[f.n].random_range(0..bits);
                    let mut data = frame.frame.data().to_vec();
                    data[bit / 8] ^= 1 << (bit % 8);
                    if let Ok(corrupted) = CanFrame::classic(id, &data) {
                        frame.frame = corrupted;
                        self.hits[f.n].record(t);
                    }
                }
            }
        }
        let duplicated = Self::rate_hit(&self.duplicate, &mut self.rngs, &mut self.hits, id, t);
        self.reorder_stage(frame, t);
        if duplicated {
            let copy = BusFrame {
                arrival_us: frame.arrival_us + 1,
                frame: frame.frame,
            };
            self.reorder_stage(copy, t);
        }
    }

    fn reorder_stage(&mut self, frame: BusFrame, t: f64) {
        let id = frame.frame.id();
        let active = self
            .reorder
            .iter()
            .position(|r| within(t, r.start, r.end) && r.filter.matches(id));
        match (&mut self.held, active) {
            (Some(held), Some(r)) if held.reorder == r => {
                held.frames.push((frame, true));
                held.moving += 1;
                if held.moving >= self.reorder[r].window {
                    self.flush_held();
                }
            }
            (Some(held), None) if t < self.reorder[held.reorder].end => {
                held.frames.push((frame, false));
            }
            (Some(_), _) => {
                self.flush_held();
                self.reorder_stage(frame, t);
            }
            (None, Some(r)) => {
                self.held = Some(Held {
                    reorder: r,
                    frames: vec![(frame, true)],
                    moving: 1,
                });
            }
            (None, None) => self.out.push_back(frame),
        }
    }

    /// Release the held window with its moving frames permuted.
    fn flush_held(&mut self) {
        let Some(held) = self.held.take() else {
            return;
        };
        let r = &self.reorder[held.reorder];
        let mut contents: Vec<CanFrame> = held
            .frames
            .iter()
            .filter(|(_, moving)| *moving)
            .map(|(f, _)| f.frame)
            .collect();
        let before = contents.clone();
        contents.shuffle(&mut self.rngs[r.n]);
        let mut next = contents.into_iter();
        let mut moved_at = None;
        for (slot, moving) in &held.frames {
            let frame = if *moving {
                next.next().unwrap_or(slot.frame)
            } else {
                slot.frame
            };
            if frame != slot.frame {
                moved_at.get_or_insert(slot.arrival_us);
            }
            self.out.push_back(BusFrame {
                arrival_us: slot.arrival_us,
                frame,
            });
        }
        if let Some(us) = moved_at {
            if before.len() > 1 {
                self.hits[r.n].record((us as f64 - self.run_zero_us as f64) / US_PER_S);
            }
        }
    }

    fn emit(&mut self, frame: BusFrame) {
        match &mut self.held {
            Some(held) => held.frames.push((frame, false)),
            None => self.out.push_back(frame),
        }
    }

    /// The clean stream has ended: release everything held.
    pub fn finish(&mut self) {
        self.flush_held();
    }

    /// The next frame ready for the bus.
    pub fn pop(&mut self) -> Option<BusFrame> {
        self.out.pop_front()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use std::path::Path;

    const ZERO: u64 = 1_000_000_000;

    fn bus(text: &str) -> BusFaults {
        let f = FaultsConfig::parse_file(text, Path::new("f.toml")).unwrap();
        f.validate(1000.0).unwrap();
        BusFaults::new(&f, 5, ZERO, &Database::builtin_ads())
    }

    /// 1000 IMU_Increment_XY frames 10 ms apart, payload = their number.
    fn clean() -> Vec<BusFrame> {
        (0..1000u32)
            .map(|i| BusFrame {
                arrival_us: ZERO + u64::from(i) * 10_000,
                frame: CanFrame::classic(CanId::Standard(0x100), &(i as u64).to_le_bytes())
                    .unwrap(),
            })
            .collect()
    }

    fn run(b: &mut BusFaults) -> Vec<BusFrame> {
        let mut out = Vec::new();
        for f in clean() {
            b.push(f);
            while let Some(f) = b.pop() {
                out.push(f);
            }
        }
        b.finish();
        while let Some(f) = b.pop() {
            out.push(f);
        }
        out
    }

    #[test]
    fn loss_drops_about_the_rate_and_only_in_the_window() {
        let text = "[[faults.frame_loss]]\nstart_s = 2\nend_s = 8\nrate = 0.1\n";
        let out = run(&mut bus(text));
        let again = run(&mut bus(text));
        assert_eq!(out, again);
        let lost = 1000 - out.len();
        // 600 frames in the window at 10 %: 60 expected, σ ≈ 7.3.
        assert!((40..=80).contains(&lost), "{lost}");
        assert_eq!(&out[..200], &clean()[..200]);
        assert_eq!(&out[out.len() - 200..], &clean()[800..]);
    }

    #[test]
    fn a_message_filter_spares_other_messages() {
        let text =
            "[[faults.frame_loss]]\nstart_s = 0\nend_s = 10\nrate = 1\nmessages = [\"ST_Time\"]\n";
        assert_eq!(run(&mut bus(text)), clean());
    }

    #[test]
    fn corrupted_frames_fail_their_crc_check_and_keep_their_slot() {
        let text = "[[faults.crc_corruption]]\nstart_s = 0\nend_s = 10\nrate = 0.2\n";
        let mut b = bus(text);
        let out = run(&mut b);
        assert_eq!(out.len(), 1000);
        let changed = out
            .iter()
            .zip(clean())
            .filter(|(a, b)| a.frame != b.frame)
            .count();
        assert_eq!(changed as u64, b.hits[0].count);
        for (a, c) in out.iter().zip(clean()) {
            let flipped: u32 = a
                .frame
                .data()
                .iter()
                .zip(c.frame.data())
                .map(|(x, y)| (x ^ y).count_ones())
                .sum();
            assert!(flipped <= 1);
            assert_eq!(a.arrival_us, c.arrival_us);
        }
    }

    #[test]
    fn duplicates_are_bit_for_bit_copies_right_after() {
        let text = "[[faults.duplicate]]\nstart_s = 0\nend_s = 10\nrate = 0.05\n";
        let out = run(&mut bus(text));
        assert!(out.len() > 1000);
        let mut copies = 0;
        for w in out.windows(2) {
            if w[0].frame == w[1].frame {
                assert_eq!(w[1].arrival_us, w[0].arrival_us + 1);
                copies += 1;
            }
        }
        assert_eq!(copies, out.len() - 1000);
    }

    #[test]
    fn reordering_permutes_within_windows_and_keeps_the_time_slots() {
        let text = "[[faults.reorder]]\nstart_s = 1\nend_s = 3\nwindow = 8\n";
        let mut b = bus(text);
        let out = run(&mut b);
        assert_eq!(out.len(), 1000);
        let times: Vec<u64> = out.iter().map(|f| f.arrival_us).collect();
        assert_eq!(
            times,
            clean().iter().map(|f| f.arrival_us).collect::<Vec<_>>()
        );
        let numbers: Vec<u64> = out
            .iter()
            .map(|f| u64::from_le_bytes(f.frame.data().try_into().unwrap()))
            .collect();
        assert_ne!(numbers, (0..1000).collect::<Vec<u64>>());
        for (w, chunk) in numbers[100..300].chunks(8).enumerate() {
            let mut sorted = chunk.to_vec();
            sorted.sort_unstable();
            let first = 100 + 8 * w as u64;
            assert_eq!(sorted, (first..first + 8).collect::<Vec<u64>>());
        }
        assert!(b.hits[0].count >= 20);
    }

    #[test]
    fn silence_drops_everything_and_error_frames_come_at_their_rate() {
        let text = "[[faults.bus_silence]]\nstart_s = 1\nend_s = 2\n\
                    [[faults.error_frames]]\nstart_s = 0\nend_s = 4\nrate_hz = 10\n";
        let out = run(&mut bus(text));
        let errors: Vec<&BusFrame> = out
            .iter()
            .filter(|f| f.frame.kind() == ads_gateway::can::frame::FrameKind::Error)
            .collect();
        // 40 due in [0, 4), 10 of them in the silent second.
        assert_eq!(errors.len(), 30);
        let data = out.len() - errors.len();
        assert_eq!(data, 900);
        let mut last = 0;
        for f in &out {
            assert!(f.arrival_us >= last);
            last = f.arrival_us;
            let t = (f.arrival_us - ZERO) as f64 / 1e6;
            assert!(!(1.0..2.0).contains(&t));
        }
    }
}
