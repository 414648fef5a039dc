//! The `run` command's per-frame work: log what was received, step the
//! pipeline, write its outputs back (retrying a full transmit queue with
//! back-off), log what was sent, persist accepted calibrations, and keep the
//! figures of the exit summary. Bad frames are logged once per reason per
//! interval.

use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use ads_gateway::can::frame::{CanFrame, Timestamp};
use ads_gateway::can::socketcan::{BusError, BusSocket, Received};
use ads_gateway::daemon::backoff::Backoff;
use ads_gateway::daemon::log_queue::{Direction, LogEntry, LogQueue, LogQueueStats};
use ads_gateway::daemon::rate_limited_log::{Gate, RateLimitedLog};
use ads_gateway::estimator::types::Calibration;
use ads_gateway::gateway::pipeline::{FrameOutcome, OutputFrame, Pipeline};
use ads_gateway::gateway::sensors::{RejectReason, SensorError};
use ads_gateway::gateway::state_file;
use tracing::{info, warn};

use crate::run_log_writer::ChannelSink;

/// Retries of one output frame while the transmit queue is full: 200 µs
/// (about one classical frame at 1 Mbit/s) doubling to 20 ms, 10 attempts,
/// about 80 ms in all before the frame is given up.
fn tx_backoff() -> Backoff {
    Backoff::new(
        Duration::from_micros(200),
        Duration::from_millis(20),
        Some(10),
    )
}

/// Kinds of trouble that are logged at most once per interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trouble {
    Rejected(RejectReason),
    KernelDrops,
    SendFailed,
    Receive,
}

/// Figures for the exit summary.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunStats {
    pub frames_received: u64,
    pub frames_sent: u64,
    /// Output frames given up (retries exhausted or a send error).
    pub frames_not_sent: u64,
    /// Frames the kernel dropped on our socket (`SO_RXQ_OVFL`), all sockets.
    pub kernel_drops: u64,
    pub receive_errors: u64,
    /// Time spent handling received frames (logging, decode, estimator,
    /// encode; not the writes).
    pub busy: Duration,
    pub first_frame: Option<Instant>,
    pub last_frame: Option<Instant>,
}

/// The state of a running gateway that outlives socket reopenings.
#[derive(Debug)]
pub struct Gateway {
    pipeline: Pipeline,
    log: Option<LogQueue<ChannelSink>>,
    state_path: Option<PathBuf>,
    trouble: RateLimitedLog<Trouble>,
    started: Instant,
    outputs: Vec<OutputFrame>,
    /// The drop counter of the current input socket, last seen.
    socket_drop_counter: u32,
    stats: RunStats,
}

impl Gateway {
    pub fn new(pipeline: Pipeline, state_path: Option<PathBuf>, rate_limit_s: f64) -> Self {
        Self {
            pipeline,
            log: None,
            state_path,
            trouble: RateLimitedLog::new(rate_limit_s),
            started: Instant::now(),
            outputs: Vec::with_capacity(64),
            socket_drop_counter: 0,
            stats: RunStats::default(),
        }
    }

    /// From now on every frame seen and sent goes to `log`.
    pub fn attach_log(&mut self, log: LogQueue<ChannelSink>) {
        self.log = Some(log);
    }

    pub fn stats(&self) -> RunStats {
        self.stats
    }

    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    /// A new input socket starts its drop counter from zero.
    pub fn socket_reopened(&mut self) {
        self.socket_drop_counter = 0;
    }

    /// Handles one received frame, writing its outputs to `output`.
    pub async fn handle(&mut self, received: Received, output: &BusSocket) {
        let now = Instant::now();
        self.stats.first_frame.get_or_insert(now);
        self.stats.last_frame = Some(now);
        self.stats.frames_received += 1;
        self.note_kernel_drops(received.drop_counter);
        self.log_entry(LogEntry::Frame {
            time: received.time,
            direction: Direction::Received,
            frame: received.frame,
        });
        if let Some(log) = &self.log {
            self.pipeline.counters_mut().log_dropped = log.stats().dropped;
        }

        self.outputs.clear();
        let (outcome, accepted) = self
            .pipeline
            .handle_frame(&received.frame, &mut self.outputs);
        self.stats.busy += now.elapsed();

        if let FrameOutcome::Rejected(e) = outcome {
            self.report_rejected(&e);
        }
        if let Some(calibration) = accepted {
            self.persist(&calibration);
        }
        for i in 0..self.outputs.len() {
            let frame = self.outputs[i].frame;
            self.send(&frame, output).await;
        }
    }

    /// Logs a receive error (rate-limited).
    pub fn receive_error(&mut self, e: &BusError) {
        self.stats.receive_errors += 1;
        if let Gate::Log { suppressed } = self.check(Trouble::Receive) {
            warn!(suppressed, "{e}");
        }
    }

    /// Hands the unreported losses to the log and closes the queue, for the
    /// writer to finish. Returns the queue's figures.
    pub async fn close_log(&mut self) -> Option<LogQueueStats> {
        let mut queue = self.log.take()?;
        // The writer is still draining: give it a moment to make room for the
        // last DROPCOUNT report rather than lose it too.
        for _ in 0..100 {
            if queue.report_losses() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        let stats = queue.stats();
        drop(queue.into_sink());
        Some(stats)
    }

    fn check(&mut self, trouble: Trouble) -> Gate {
        let now_s = self.started.elapsed().as_secs_f64();
        self.trouble.check(trouble, now_s)
    }

    fn log_entry(&mut self, entry: LogEntry) {
        if let Some(log) = &mut self.log {
            log.push(entry);
        }
    }

    fn note_kernel_drops(&mut self, counter: u32) {
        if counter == self.socket_drop_counter {
            return;
        }
        let dropped = counter.wrapping_sub(self.socket_drop_counter);
        self.socket_drop_counter = counter;
        self.stats.kernel_drops += u64::from(dropped);
        self.log_entry(LogEntry::KernelDropped {
            dropped,
            total: counter,
        });
        if let Gate::Log { suppressed } = self.check(Trouble::KernelDrops) {
            warn!(
                dropped,
                total = self.stats.kernel_drops,
                suppressed,
                "the kernel dropped frames: the receive queue overflowed"
            );
        }
    }

    fn report_rejected(&mut self, e: &SensorError) {
        if let Gate::Log { suppressed } = self.check(Trouble::Rejected(e.reason)) {
            let total = self.pipeline.assembler().counters().rejected(e.reason);
            warn!(
                reason = e.reason.as_str(),
                total, suppressed, "rejected frame: {e}"
            );
        }
    }

    fn persist(&mut self, calibration: &Calibration) {
        let Some(path) = &self.state_path else {
            info!(
                count = calibration.count,
                "calibration accepted (no state file: not persisted)"
            );
            return;
        };
        // Written inline: calibrations are minutes apart and the write is a
        // few milliseconds, which the socket's receive buffer absorbs.
        match state_file::save(path, calibration) {
            Ok(()) => info!(
                count = calibration.count,
                accepted_at = calibration.accepted_at,
                "calibration accepted, saved to {}",
                path.display()
            ),
            Err(e) => warn!("calibration accepted but not saved: {e}"),
        }
    }

    async fn send(&mut self, frame: &CanFrame, socket: &BusSocket) {
        let mut backoff = tx_backoff();
        loop {
            match socket.send_once(frame).await {
                Ok(()) => {
                    self.stats.frames_sent += 1;
                    self.log_entry(LogEntry::Frame {
                        time: wall_clock_now(),
                        direction: Direction::Sent,
                        frame: *frame,
                    });
                    return;
                }
                Err(e) if e.is_tx_queue_full() => match backoff.next_delay() {
                    Some(delay) => {
                        self.pipeline.counters_mut().tx_retries += 1;
                        tokio::time::sleep(delay).await;
                    }
                    None => return self.give_up(frame, &e),
                },
                Err(e) => return self.give_up(frame, &e),
            }
        }
    }

    fn give_up(&mut self, frame: &CanFrame, e: &BusError) {
        self.stats.frames_not_sent += 1;
        if let Gate::Log { suppressed } = self.check(Trouble::SendFailed) {
            warn!(
                id = frame.id().raw(),
                not_sent = self.stats.frames_not_sent,
                suppressed,
                "output frame not sent: {e}"
            );
        }
    }
}

/// Frames sent are logged at the time the write returned (the same clock as
/// the kernel's receive timestamps: `CLOCK_REALTIME`).
fn wall_clock_now() -> Timestamp {
    let since_epoch = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Timestamp::new(since_epoch.as_secs() as i64, since_epoch.subsec_nanos())
}
