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
    let mut pipeline = pipeline();
    let mut sent = Vec::new();
    let mut log = Vec::new();
    let mut out = Vec::new();
    let mut emit = |out: &mut Vec<OutputFrame>, at: Timestamp, log: &mut Vec<TimedFrame>| {
        for o in out.drain(..) {
            sent.push(o.frame);
            log.push(TimedFrame {
                time: later(at, lag_s),
                frame: o.frame,
            });
        }
    };
    let wake_until = |pipeline: &mut Pipeline, until: Timestamp, out: &mut Vec<OutputFrame>| {
        let mut woke = Vec::new();
        while let Some(deadline) = pipeline.poll_timeout().filter(|d| *d <= until) {
            pipeline.handle_timeout(deadline, out);
            woke.push((deadline, out.len()));
        }
        woke
    };
    for f in frames {
        let mut from = 0;
        for (deadline, upto) in wake_until(&mut pipeline, f.time, &mut out) {
            let mut part: Vec<OutputFrame> = out[from..upto].to_vec();
            emit(&mut part, deadline, &mut log);
            from = upto;
        }
        out.clear();
        log.push(*f);
        pipeline.handle_timeout(f.time, &mut out);
        pipeline.handle_frame(&f.frame, &mut out);
        emit(&mut out, f.time, &mut log);
    }
    let end = later(frames[frames.len() - 1].time, tail_s);
    let mut from = 0;
    for (deadline, upto) in wake_until(&mut pipeline, end, &mut out) {
        let mut part: Vec<OutputFrame> = out[from..upto].to_vec();
        emit(&mut part, deadline, &mut log);
        from = upto;
    }
    (sent, log)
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
