//! A replay of a live gateway's own log sends the status frames the live run
//! sent (`gateway::replay_clock`): also when the gateway lagged behind the
//! bus, and through the silence after the last sensor frame.
//!
//! The live run is modelled as the live loop runs the pipeline: it wakes at
//! each status deadline while no frame is due and reads each frame at its
//! receive time. Its log holds each frame read and, after it, the frames it
//! made, stamped `lag_s` later (a gateway that lagged behind the bus, or a
//! logger elsewhere on the bus seeing our outputs late).

#![allow(clippy::unwrap_used)]

mod golden_log;

use ads_gateway::can::frame::{CanFrame, CanId, TimedFrame, Timestamp};
use ads_gateway::gateway::config::GatewayConfig;
use ads_gateway::gateway::pipeline::{OutputFrame, Pipeline};
use ads_gateway::gateway::replay_clock::ReplayClock;
use golden_log::golden;

const STATUS: CanId = CanId::Standard(0x20F);

fn pipeline() -> Pipeline {
    let resolved = GatewayConfig::default().resolve().unwrap();
    Pipeline::new(
        resolved.inputs,
        resolved.outputs,
        &resolved.config.estimator,
        None,
    )
    .unwrap()
    .with_supervision(&resolved.config.supervision)
}

fn later(t: Timestamp, seconds: f64) -> Timestamp {
    Timestamp::from_micros(t.as_micros() + (seconds * 1e6).round() as i64)
}

/// What the live run sent, and its log (see the module docs). The sensors
/// stop after `frames`; the gateway runs on for `tail_s`.
fn live(frames: &[TimedFrame], lag_s: f64, tail_s: f64) -> (Vec<CanFrame>, Vec<TimedFrame>) {
    struct Live {
        pipeline: Pipeline,
        out: Vec<OutputFrame>,
        sent: Vec<CanFrame>,
        log: Vec<TimedFrame>,
        lag_s: f64,
    }
    impl Live {
        /// What the pipeline made at `at` goes out, and into the log `lag_s` later.
        fn emit(&mut self, at: Timestamp) {
            for o in self.out.drain(..) {
                self.sent.push(o.frame);
                self.log.push(TimedFrame {
                    time: later(at, self.lag_s),
                    frame: o.frame,
                });
            }
        }
        /// Wakes at every status deadline up to `until`, as the live loop does.
        fn wake_until(&mut self, until: Timestamp) {
            while let Some(deadline) = self.pipeline.poll_timeout().filter(|d| *d <= until) {
                self.pipeline.handle_timeout(deadline, &mut self.out);
                self.emit(deadline);
            }
        }
    }
    let mut live = Live {
        pipeline: pipeline(),
        out: Vec::new(),
        sent: Vec::new(),
        log: Vec::new(),
        lag_s,
    };
    for f in frames {
        live.wake_until(f.time);
        live.log.push(*f);
        live.pipeline.handle_timeout(f.time, &mut live.out);
        live.pipeline.handle_frame(&f.frame, &mut live.out);
        live.emit(f.time);
    }
    live.wake_until(later(frames[frames.len() - 1].time, tail_s));
    (live.sent, live.log)
}

/// `ads-gateway replay`'s loop over `log`.
fn replay(log: &[TimedFrame]) -> Vec<CanFrame> {
    let mut pipeline = pipeline();
    let mut clock = ReplayClock::new();
    let mut out = Vec::new();
    for r in log {
        clock.before_frame(&mut pipeline, r.time, &r.frame, &mut out);
        pipeline.handle_frame(&r.frame, &mut out);
    }
    clock.finish(&mut pipeline, &mut out);
    out.iter().map(|o| o.frame).collect()
}

/// The replay loop before `ReplayClock`: every record's time to the timer.
fn replay_every_record_ticks(log: &[TimedFrame]) -> Vec<CanFrame> {
    let mut pipeline = pipeline();
    let mut out = Vec::new();
    for r in log {
        pipeline.handle_timeout(r.time, &mut out);
        pipeline.handle_frame(&r.frame, &mut out);
    }
    out.iter().map(|o| o.frame).collect()
}

fn status_frames(frames: &[CanFrame]) -> usize {
    frames.iter().filter(|f| f.id() == STATUS).count()
}

#[test]
fn a_gateway_lagging_three_seconds_behind_the_bus_replays_to_what_it_sent() {
    let frames = golden();
    let (sent, log) = live(&frames, 3.0, 0.0);
    assert_eq!(replay(&log), sent);
    // Without the deferral the lagging stamps of the sent frames fire status
    // frames the live run never sent.
    let naive = replay_every_record_ticks(&log);
    assert!(
        status_frames(&naive) > status_frames(&sent),
        "{} status frames, live {}",
        status_frames(&naive),
        status_frames(&sent)
    );
}

#[test]
fn the_status_frames_after_the_last_sensor_frame_replay_too() {
    // The gateway stamps what it sends on its pipeline's clock (no lag in
    // the stamps): the ten seconds after the sensors stopped carry the
    // timer's status frames, and the replay sends the same.
    let frames = golden();
    let cut = frames.len() * 3 / 5;
    let (sent, log) = live(&frames[..cut], 0.0, 10.0);
    let (sent_no_tail, _) = live(&frames[..cut], 0.0, 0.0);
    // 10 s of 1-Hz status groups of 8 status pages each, besides the
    // calibration frames.
    assert!(status_frames(&sent) >= status_frames(&sent_no_tail) + 9 * 8);
    assert_eq!(replay(&log), sent);
}
