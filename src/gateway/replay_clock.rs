//! The receive-time clock a replay gives the [`Pipeline`]'s status timer,
//! so that a replay of a gateway's own log sends the status frames the live
//! run sent.
//!
//! A live gateway advances the timer with the receive time of each frame it
//! reads and, while none comes, with its own wake-ups. Its log holds the
//! frames it read (stamped by the kernel when they arrived) and the frames it
//! sent, stamped on the pipeline's clock (the receive time of the latest
//! frame read plus the time since). Replay has only the log, so:
//!
//! - a frame the pipeline reads as sensor data, or a CAN error frame, is a
//!   frame the live pipeline read: its time goes to
//!   [`Pipeline::handle_timeout`] before the frame, as live;
//! - any other frame (the gateway's own outputs, other traffic) only
//!   *defers* a clock tick: its time stands for a live wake-up, which sent
//!   what fell due by then. The tick is taken before the next sensor frame,
//!   but never later than that frame's receive time: a frame that was
//!   already waiting in the socket was read, live, before any timer
//!   wake-up, on its own earlier receive time (and a log written by another
//!   logger on the bus stamps our outputs when it saw them, later than our
//!   clock said). Status frames sent by the timer during a sensor silence,
//!   and after the last sensor frame ([`ReplayClock::finish`]), come out as
//!   they did live.
//!
//! Before this, a replay of the log of a gateway that lagged behind the bus
//! by more than the status grace (1.05 s; its sent frames were stamped by the
//! wall clock) sent status frames the live run never sent.

use crate::can::frame::{CanFrame, FrameKind, Timestamp};
use crate::gateway::pipeline::{OutputFrame, Pipeline};

/// See the module docs. One per replay, fed every record in log order.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReplayClock {
    /// The latest time of the frames since the last sensor frame that the
    /// live pipeline did not read as sensor data.
    deferred: Option<Timestamp>,
}

impl ReplayClock {
    pub fn new() -> Self {
        Self::default()
    }

    /// Advances `pipeline`'s clock for a record at `time` holding `frame`;
    /// call it before [`Pipeline::handle_frame`] of the same frame.
    pub fn before_frame(
        &mut self,
        pipeline: &mut Pipeline,
        time: Timestamp,
        frame: &CanFrame,
        out: &mut Vec<OutputFrame>,
    ) {
        if !read_live(pipeline, frame) {
            self.deferred = Some(self.deferred.map_or(time, |d| d.max(time)));
            return;
        }
        if let Some(deferred) = self.deferred.take() {
            pipeline.handle_timeout(deferred.min(time), out);
        }
        pipeline.handle_timeout(time, out);
    }

    /// The tick still deferred at the end of the log (what the live timer
    /// sent after the last sensor frame).
    pub fn finish(&mut self, pipeline: &mut Pipeline, out: &mut Vec<OutputFrame>) {
        if let Some(deferred) = self.deferred.take() {
            pipeline.handle_timeout(deferred, out);
        }
    }
}

/// Whether the live pipeline's clock was advanced by this frame's receive
/// time for certain: sensor data and bus error frames.
fn read_live(pipeline: &Pipeline, frame: &CanFrame) -> bool {
    frame.kind() == FrameKind::Error || pipeline.assembler().is_sensor_frame(frame)
}
