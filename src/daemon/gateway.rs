//! The live gateway's per-frame work, without the loop around it ([`serve`]):
//! log what was received, step the [`Pipeline`], queue its outputs for
//! transmission, log what was sent, persist accepted calibrations, and keep
//! the figures of the exit summary. Bad frames are logged once per reason per
//! interval.
//!
//! Transmission never waits: outputs go into a bounded queue, each write is
//! tried without waiting for the socket, and a full transmit queue
//! (`ENOBUFS`, a bus-off controller) is retried with back-off on a timer the
//! loop serves beside reception ([`Gateway::transmit_due_at`]), so a bus that
//! takes no frames never holds up the frames coming in.
//!
//! [`serve`]: crate::daemon::serve

use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use tracing::{info, warn};

use crate::can::frame::{CanFrame, Timestamp};
use crate::can::socketcan::socket::{BusError, Received};
use crate::daemon::backoff::Backoff;
use crate::daemon::frame_io::FrameSink;
use crate::daemon::log_queue::{Direction, LogEntry, LogQueue, LogQueueStats};
use crate::daemon::log_writer_thread::ChannelSink;
use crate::daemon::rate_limited_log::{Gate, RateLimitedLog};
use crate::daemon::state_writer_thread::{StateWriterError, StateWriterSummary, StateWriterThread};
use crate::daemon::supervision::KernelDrops;
use crate::estimator::types::Calibration;
use crate::gateway::pipeline::{FrameOutcome, OutputFrame, Pipeline};
use crate::gateway::sensors::{RejectReason, SensorError};
use crate::gateway::state_file::{self, StateError};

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

/// Output frames waiting for the bus, at most: about two seconds of outputs
/// at the default rates (a 12-frame group at 8 Hz and the 1 Hz frames). When
/// the bus takes nothing for longer, the oldest are given up: a late
/// attitude is worth less than a current one.
const TX_PENDING_LIMIT: usize = 256;

/// Kinds of trouble that are logged at most once per interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Trouble {
    Rejected(RejectReason),
    SendFailed,
}

/// Figures for the exit summary.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunStats {
    pub frames_received: u64,
    pub frames_sent: u64,
    /// Output frames given up (retries exhausted, queue overflow, no output
    /// interface, or a send error).
    pub frames_not_sent: u64,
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
    /// Saves accepted calibrations off this thread (attached by the serve
    /// loop when there is a state file).
    state_writer: Option<StateWriterThread>,
    trouble: RateLimitedLog<Trouble>,
    started: Instant,
    outputs: Vec<OutputFrame>,
    pending: VecDeque<CanFrame>,
    tx_backoff: Backoff,
    tx_retry_at: Option<tokio::time::Instant>,
    /// The last frame's receive time and when it came (monotonic): the map
    /// from the monotonic clock to the pipeline's receive-time clock.
    last_received: Option<(Timestamp, tokio::time::Instant)>,
    stats: RunStats,
}

/// Longest wait for a timeout: a deadline further ahead than this (a clock
/// step in the frames' times) is looked at again after it.
const MAX_TIMEOUT_S: f64 = 10.0;

impl Gateway {
    pub fn new(pipeline: Pipeline, rate_limit_s: f64) -> Self {
        Self {
            pipeline,
            log: None,
            state_writer: None,
            trouble: RateLimitedLog::new(rate_limit_s),
            started: Instant::now(),
            outputs: Vec::with_capacity(64),
            pending: VecDeque::with_capacity(TX_PENDING_LIMIT),
            tx_backoff: tx_backoff(),
            tx_retry_at: None,
            last_received: None,
            stats: RunStats::default(),
        }
    }

    /// From now on every frame seen and sent goes to `log`.
    pub fn attach_log(&mut self, log: LogQueue<ChannelSink>) {
        self.log = Some(log);
    }

    /// From now on accepted calibrations are saved by `writer`.
    pub fn attach_state_writer(&mut self, writer: StateWriterThread) {
        self.state_writer = Some(writer);
    }

    /// Saves the calibration still waiting and stops the state writer.
    pub fn close_state_writer(&mut self) -> Option<Result<StateWriterSummary, StateWriterError>> {
        Some(self.state_writer.take()?.finish())
    }

    pub fn stats(&self) -> RunStats {
        self.stats
    }

    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    /// Output frames waiting for the bus.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Handles one received frame (with the kernel drops it revealed) and
    /// queues its outputs; [`Gateway::transmit`] writes them.
    pub fn handle(&mut self, received: Received, drops: Option<KernelDrops>) {
        let now = Instant::now();
        self.stats.first_frame.get_or_insert(now);
        self.stats.last_frame = Some(now);
        self.stats.frames_received += 1;
        if let Some(d) = drops {
            self.log_entry(LogEntry::KernelDropped {
                dropped: d.dropped,
                total: d.total,
            });
        }
        self.log_entry(LogEntry::Frame {
            time: received.time,
            direction: Direction::Received,
            frame: received.frame,
        });
        if let Some(log) = &self.log {
            self.pipeline.counters_mut().log_dropped = log.stats().dropped;
        }

        self.last_received = Some((received.time, tokio::time::Instant::now()));
        self.outputs.clear();
        // Status frames that fell due before this frame go first, at their
        // own deadlines, exactly as replay does with the log's times.
        self.pipeline
            .handle_timeout(received.time, &mut self.outputs);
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
        self.queue_outputs();
    }

    /// When [`Gateway::handle_timeout`] is next due (the pipeline's soft
    /// deadline: the next status frame if no attitude output brings it
    /// first). The pipeline's clock is the receive time of the frames, so
    /// its deadline is mapped to the monotonic clock through the last frame
    /// received: that frame's time plus the monotonic time since it came.
    pub fn timeout_at(&self) -> Option<tokio::time::Instant> {
        let deadline = self.pipeline.poll_timeout()?;
        let (rx_time, rx_instant) = self.last_received?;
        let ahead_s = (deadline.as_secs_f64() - rx_time.as_secs_f64()).clamp(0.0, MAX_TIMEOUT_S);
        Some(rx_instant + Duration::from_secs_f64(ahead_s))
    }

    /// Sends what fell due while no frame came (status frames at 1 Hz
    /// whatever the sensors do) and queues it for transmission.
    pub fn handle_timeout(&mut self) {
        let Some(now) = self.receive_clock_now() else {
            return;
        };
        self.outputs.clear();
        self.pipeline.handle_timeout(now, &mut self.outputs);
        self.queue_outputs();
    }

    /// Now on the pipeline's clock: the receive time of the latest frame
    /// read plus the monotonic time since it was read. With no backlog this
    /// is the realtime clock the kernel stamps frames with; when the
    /// gateway lags behind the bus it trails the wall clock by the lag, as
    /// the receive times of the frames it is reading do. `None` before the
    /// first frame.
    fn receive_clock_now(&self) -> Option<Timestamp> {
        let (rx_time, rx_instant) = self.last_received?;
        let since = rx_instant.elapsed().as_secs_f64();
        Some(Timestamp::from_micros(
            ((rx_time.as_secs_f64() + since) * 1e6).round() as i64,
        ))
    }

    fn queue_outputs(&mut self) {
        for i in 0..self.outputs.len() {
            if self.pending.len() == TX_PENDING_LIMIT {
                if let Some(oldest) = self.pending.pop_front() {
                    self.give_up(&oldest, "the bus took no frames for too long");
                }
                self.tx_backoff.reset();
            }
            self.pending.push_back(self.outputs[i].frame);
        }
    }

    /// When [`Gateway::transmit`] should next be called because of a full
    /// transmit queue; `None`: at the next received frame is soon enough.
    pub fn transmit_due_at(&self) -> Option<tokio::time::Instant> {
        if self.pending.is_empty() {
            None
        } else {
            self.tx_retry_at
        }
    }

    /// Writes the queued outputs to `sink` without waiting for it, until
    /// the queue is empty or the bus takes no more (then a retry is timed,
    /// see [`Gateway::transmit_due_at`]). `None`: no output interface at
    /// the moment (the frames wait, up to the queue's limit). Returns the
    /// error when the interface is gone, for the caller to reopen it.
    pub async fn transmit<K: FrameSink>(&mut self, sink: Option<&K>) -> Option<BusError> {
        let sink = sink?;
        if self
            .tx_retry_at
            .is_some_and(|at| at > tokio::time::Instant::now())
        {
            return None;
        }
        self.tx_retry_at = None;
        while let Some(frame) = self.pending.front().copied() {
            match try_send(sink, &frame).await {
                Ok(()) => {
                    self.pending.pop_front();
                    self.tx_backoff.reset();
                    self.stats.frames_sent += 1;
                    self.log_entry(LogEntry::Frame {
                        // On the pipeline's clock, not the wall clock: a
                        // replay of this log then sees the times the live
                        // pipeline saw (see gateway::replay_clock).
                        time: self.receive_clock_now().unwrap_or_else(wall_clock_now),
                        direction: Direction::Sent,
                        frame,
                    });
                }
                Err(SendAttempt::Busy) => match self.tx_backoff.next_delay() {
                    Some(delay) => {
                        self.pipeline.counters_mut().tx_retries += 1;
                        self.tx_retry_at = Some(tokio::time::Instant::now() + delay);
                        return None;
                    }
                    None => {
                        self.pending.pop_front();
                        self.tx_backoff.reset();
                        self.give_up(&frame, "the transmit queue stayed full");
                    }
                },
                Err(SendAttempt::Failed(e)) if e.is_interface_gone() => return Some(e),
                Err(SendAttempt::Failed(e)) => {
                    self.pending.pop_front();
                    self.give_up(&frame, &e.to_string());
                }
            }
        }
        None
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

    /// Asks the log writer to reopen the log file (SIGHUP).
    pub fn reopen_log(&self) {
        if let Some(log) = &self.log {
            log.sink().request_reopen();
        }
    }

    /// At exit: what is still queued for the bus is not sent.
    pub fn abandon_pending(&mut self) {
        while let Some(frame) = self.pending.pop_front() {
            self.give_up(&frame, "stopping");
        }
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
        let Some(writer) = &self.state_writer else {
            info!(
                count = calibration.count,
                "calibration accepted (no state file: not persisted)"
            );
            return;
        };
        info!(
            count = calibration.count,
            accepted_at = calibration.accepted_at,
            "calibration accepted"
        );
        if writer.offer(*calibration) {
            info!("calibration not yet saved superseded by the newer one");
        }
    }

    fn give_up(&mut self, frame: &CanFrame, why: &str) {
        self.stats.frames_not_sent += 1;
        if let Gate::Log { suppressed } = self.check(Trouble::SendFailed) {
            warn!(
                id = frame.id().raw(),
                not_sent = self.stats.frames_not_sent,
                suppressed,
                "output frame not sent: {why}"
            );
        }
    }
}

/// The persisted calibration to start with, or none: a missing or corrupt
/// state file is reported and the defaults are used.
pub fn calibration_at_start(path: Option<&Path>) -> Option<Calibration> {
    let path = path?;
    match state_file::load(path) {
        Ok(c) => {
            info!(
                count = c.count,
                accepted_at = c.accepted_at,
                "calibration loaded from {}",
                path.display()
            );
            Some(c)
        }
        Err(e @ StateError::Missing { .. }) => {
            info!("{e}: starting without a calibration");
            None
        }
        Err(e) => {
            warn!("{e}: starting without a calibration");
            None
        }
    }
}

/// Why one write did not happen.
enum SendAttempt {
    /// The transmit queue is full, or the socket is not writable right now.
    Busy,
    Failed(BusError),
}

/// One write that does not wait: the socket is polled once (a zero timeout
/// polls the write before it looks at the clock).
async fn try_send<K: FrameSink>(sink: &K, frame: &CanFrame) -> Result<(), SendAttempt> {
    match tokio::time::timeout(Duration::ZERO, sink.send_once(frame)).await {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) if e.is_tx_queue_full() => Err(SendAttempt::Busy),
        Ok(Err(e)) => Err(SendAttempt::Failed(e)),
        Err(_not_writable_yet) => Err(SendAttempt::Busy),
    }
}

/// Frames sent are logged at the time the write returned (the same clock as
/// the kernel's receive timestamps: `CLOCK_REALTIME`).
pub fn wall_clock_now() -> Timestamp {
    let since_epoch = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Timestamp::new(since_epoch.as_secs() as i64, since_epoch.subsec_nanos())
}
