//! The bus logger: every frame seen on one interface, with its kernel receive
//! time, appended to a candump log (DESIGN.md §6), until told to stop.
//!
//! - Frames are written through the caller's (buffered) [`LogWriter`]; the
//!   buffer is flushed once a second while traffic flows, and on shutdown.
//! - Kernel drop reports: when the socket's `SO_RXQ_OVFL` counter moves, a
//!   `DROPCOUNT:` line is written before the frame that carried the new
//!   value, exactly as candump does.
//! - Shutdown (the future passed in resolves, e.g. on SIGINT/SIGTERM): the
//!   frames already queued in the socket are drained and written, then the
//!   log is flushed.
//! - Interface down (`ENETDOWN`): logged; the socket stays bound to the
//!   interface and receives again as soon as it is up (a raw CAN socket
//!   survives down/up, and keeping it means no frame after the "up" is
//!   missed while reopening).
//! - Interface gone (`ENODEV`/`ENXIO`, e.g. a USB adapter unplugged or
//!   `ip link del`) or any other receive error: the socket is closed and
//!   reopened by name with exponential back-off until it works again.

use std::future::Future;
use std::io::{self, Write};
use std::time::Duration;

use tracing::{info, warn};

use crate::can::candump::LogWriter;
use crate::can::socketcan::socket::{BusError, BusSocket, Received, TimeSource};

/// At most this many queued frames are drained at shutdown (so a flooded
/// bus cannot keep the logger from exiting).
const MAX_DRAIN_AT_SHUTDOWN: usize = 1_000_000;
/// How often buffered log lines are flushed while frames arrive.
const FLUSH_PERIOD: Duration = Duration::from_secs(1);

/// What to log and how.
#[derive(Debug, Clone)]
pub struct LoggerConfig {
    pub iface: String,
    /// Receive buffer to ask the kernel for (bytes).
    pub rcvbuf_bytes: usize,
    /// First wait before reopening a vanished interface; doubles per failure.
    pub reopen_backoff_min: Duration,
    /// Longest wait between reopen attempts.
    pub reopen_backoff_max: Duration,
}

impl LoggerConfig {
    pub fn new(iface: &str) -> Self {
        Self {
            iface: iface.to_owned(),
            rcvbuf_bytes: crate::can::socketcan::DEFAULT_RCVBUF_BYTES,
            reopen_backoff_min: Duration::from_millis(100),
            reopen_backoff_max: Duration::from_secs(5),
        }
    }
}

/// Counts of a logging run.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct LoggerStats {
    /// Frames written to the log.
    pub frames: u64,
    /// Frames the kernel reported dropped (`SO_RXQ_OVFL`), summed over sockets.
    pub kernel_drops: u64,
    /// `DROPCOUNT` lines written.
    pub drop_reports: u64,
    /// Times the interface went down.
    pub went_down: u64,
    /// Times the socket was reopened.
    pub reopened: u64,
    /// Frames that came without a kernel timestamp (logged with the read time).
    pub fallback_timestamps: u64,
    /// Datagrams that were not CAN or CAN FD frames (skipped).
    pub bad_frames: u64,
}

/// Why the logger stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum LoggerError {
    /// The interface could not be opened at start (it is not retried: a
    /// typo in `--iface` should fail at once).
    #[error(transparent)]
    Open(BusError),
    #[error("cannot write the log")]
    Write(#[from] io::Error),
}

/// A source of received frames: the real socket, or a scripted one in tests.
pub(crate) trait FrameSource {
    fn recv(&mut self) -> impl Future<Output = Result<Received, BusError>>;
    fn try_recv(&mut self) -> Result<Option<Received>, BusError>;
}

impl FrameSource for BusSocket {
    fn recv(&mut self) -> impl Future<Output = Result<Received, BusError>> {
        BusSocket::recv(self)
    }

    fn try_recv(&mut self) -> Result<Option<Received>, BusError> {
        BusSocket::try_recv(self)
    }
}

/// Logs `socket` (opened on `config.iface`, see [`open`]) until `shutdown`
/// resolves; reopens it on `config.iface` when the interface vanishes.
pub async fn run<W: Write>(
    config: &LoggerConfig,
    socket: BusSocket,
    writer: &mut LogWriter<W>,
    shutdown: impl Future<Output = ()>,
) -> Result<LoggerStats, LoggerError> {
    log_setup(&socket);
    let reopen = || BusSocket::open(&config.iface, config.rcvbuf_bytes).inspect(log_setup);
    run_with(config, socket, reopen, writer, shutdown).await
}

/// Opens the socket to log `config.iface` with. Not retried: a wrong
/// interface name should fail at once.
pub fn open(config: &LoggerConfig) -> Result<BusSocket, LoggerError> {
    BusSocket::open(&config.iface, config.rcvbuf_bytes).map_err(LoggerError::Open)
}

fn log_setup(socket: &BusSocket) {
    let setup = socket.setup();
    info!(
        iface = socket.iface(),
        fd_frames = setup.fd_frames,
        rcvbuf_bytes = setup.rcvbuf_bytes,
        rcvbuf_forced = setup.rcvbuf_forced,
        "listening on {}",
        socket.iface()
    );
}

/// The logging loop over any frame source; `reopen` makes a new one.
pub(crate) async fn run_with<S: FrameSource, W: Write>(
    config: &LoggerConfig,
    mut source: S,
    mut reopen: impl FnMut() -> Result<S, BusError>,
    writer: &mut LogWriter<W>,
    shutdown: impl Future<Output = ()>,
) -> Result<LoggerStats, LoggerError> {
    tokio::pin!(shutdown);
    let mut log = FrameLog::new(&config.iface);
    let mut flush_timer = tokio::time::interval(FLUSH_PERIOD);
    flush_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut unflushed = false;
    loop {
        let received = tokio::select! {
            biased;
            () = &mut shutdown => break,
            received = source.recv() => received,
            _ = flush_timer.tick(), if unflushed => {
                writer.flush()?;
                unflushed = false;
                continue;
            }
        };
        match received {
            Ok(frame) => {
                log.write(writer, &frame)?;
                unflushed = true;
            }
            Err(e) if e.is_interface_down() => {
                log.stats.went_down += 1;
                warn!(iface = %config.iface, "{e}; waiting for the interface to come back up");
            }
            Err(e @ BusError::Frame { .. }) => {
                log.stats.bad_frames += 1;
                warn!(iface = %config.iface, "skipped: {e}");
            }
            Err(e) => {
                warn!(iface = %config.iface, "{e}; reopening");
                writer.flush()?;
                match reopen_with_backoff(config, &mut reopen, &mut shutdown).await {
                    Some(new_source) => {
                        source = new_source;
                        log.reopened();
                    }
                    None => break, // shut down while waiting
                }
            }
        }
    }
    drain_queued(&mut source, &mut log, writer)?;
    writer.flush()?;
    Ok(log.stats)
}

/// Writes frames and drop reports, and keeps the counts.
struct FrameLog<'a> {
    iface: &'a str,
    /// The current socket's drop counter as last reported.
    last_drop_counter: u32,
    stats: LoggerStats,
}

impl<'a> FrameLog<'a> {
    fn new(iface: &'a str) -> Self {
        Self {
            iface,
            last_drop_counter: 0,
            stats: LoggerStats::default(),
        }
    }

    fn write<W: Write>(&mut self, writer: &mut LogWriter<W>, rx: &Received) -> io::Result<()> {
        if rx.drop_counter != self.last_drop_counter {
            // The counter is a wrapping u32, as candump treats it.
            let dropped = rx.drop_counter.wrapping_sub(self.last_drop_counter);
            writer.write_drop_count(self.iface, dropped, rx.drop_counter)?;
            warn!(
                iface = self.iface,
                "kernel dropped {dropped} frames (total {})", rx.drop_counter
            );
            self.last_drop_counter = rx.drop_counter;
            self.stats.kernel_drops += u64::from(dropped);
            self.stats.drop_reports += 1;
        }
        if rx.time_source == TimeSource::Fallback {
            self.stats.fallback_timestamps += 1;
        }
        writer.write_frame(rx.time, self.iface, &rx.frame)?;
        self.stats.frames += 1;
        Ok(())
    }

    /// A new socket counts its drops from zero.
    fn reopened(&mut self) {
        self.last_drop_counter = 0;
        self.stats.reopened += 1;
    }
}

/// Tries `reopen` until it works, waiting min, 2·min, 4·min ... max between
/// attempts; `None` if `shutdown` came first.
async fn reopen_with_backoff<S>(
    config: &LoggerConfig,
    reopen: &mut impl FnMut() -> Result<S, BusError>,
    shutdown: &mut std::pin::Pin<&mut impl Future<Output = ()>>,
) -> Option<S> {
    let mut wait = config.reopen_backoff_min;
    loop {
        tokio::select! {
            biased;
            () = shutdown.as_mut() => return None,
            () = tokio::time::sleep(wait) => {}
        }
        match reopen() {
            Ok(source) => {
                info!(iface = %config.iface, "reopened {}", config.iface);
                return Some(source);
            }
            Err(e) => {
                wait = (wait * 2).min(config.reopen_backoff_max);
                warn!(iface = %config.iface, "{e}; next attempt in {wait:?}");
            }
        }
    }
}

/// Writes the frames already queued on the socket (received before the
/// shutdown request), without waiting for more.
fn drain_queued<S: FrameSource, W: Write>(
    source: &mut S,
    log: &mut FrameLog<'_>,
    writer: &mut LogWriter<W>,
) -> io::Result<()> {
    for _ in 0..MAX_DRAIN_AT_SHUTDOWN {
        match source.try_recv() {
            Ok(Some(frame)) => log.write(writer, &frame)?,
            Ok(None) => break,
            Err(e @ BusError::Frame { .. }) => {
                log.stats.bad_frames += 1;
                warn!(iface = log.iface, "skipped: {e}");
            }
            Err(e) => {
                warn!(iface = log.iface, "while draining: {e}");
                break;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::candump::LogReader;
    use crate::can::frame::{CanFrame, CanId, Timestamp};
    use crate::can::socketcan::convert::ConvertError;
    use std::collections::VecDeque;
    use std::sync::Arc;
    use tokio::sync::Notify;

    /// One scripted event of a fake socket.
    enum Step {
        Frame(Received),
        Fail(i32),
        BadFrame,
        /// The script is over: ask for shutdown, then stay idle like a quiet bus.
        End,
    }

    struct Scripted {
        steps: VecDeque<Step>,
        /// Frames `try_recv` finds queued at shutdown.
        queued: VecDeque<Received>,
        end: Arc<Notify>,
    }

    impl Scripted {
        fn new(steps: Vec<Step>, queued: Vec<Received>, end: &Arc<Notify>) -> Self {
            Self {
                steps: steps.into(),
                queued: queued.into(),
                end: Arc::clone(end),
            }
        }
    }

    impl FrameSource for Scripted {
        async fn recv(&mut self) -> Result<Received, BusError> {
            match self.steps.pop_front() {
                Some(Step::Frame(rx)) => Ok(rx),
                Some(Step::Fail(errno)) => Err(BusError::Receive {
                    iface: "vcan0".into(),
                    error: io::Error::from_raw_os_error(errno),
                }),
                Some(Step::BadFrame) => Err(BusError::Frame {
                    iface: "vcan0".into(),
                    error: ConvertError::UnexpectedLength(5),
                }),
                Some(Step::End) | None => {
                    self.end.notify_one();
                    std::future::pending().await
                }
            }
        }

        fn try_recv(&mut self) -> Result<Option<Received>, BusError> {
            Ok(self.queued.pop_front())
        }
    }

    fn rx(n: u8, drop_counter: u32) -> Received {
        Received {
            time: Timestamp::new(1_700_000_000, u32::from(n) * 1000),
            time_source: TimeSource::Kernel,
            frame: CanFrame::classic(CanId::Standard(0x100), &[n]).unwrap(),
            drop_counter,
        }
    }

    fn config() -> LoggerConfig {
        LoggerConfig {
            reopen_backoff_min: Duration::from_millis(1),
            reopen_backoff_max: Duration::from_millis(4),
            ..LoggerConfig::new("vcan0")
        }
    }

    /// Runs the loop over `first` (then the sources `reopens` yields, an
    /// errno meaning a failed attempt) until a script ends; returns the log
    /// text and the stats.
    async fn run_script(
        first: Scripted,
        mut reopens: VecDeque<Result<Scripted, i32>>,
        end: &Arc<Notify>,
    ) -> (String, LoggerStats) {
        let mut writer = LogWriter::new(Vec::new());
        let open = move || {
            let errno = match reopens.pop_front() {
                Some(Ok(source)) => return Ok(source),
                Some(Err(errno)) => errno,
                None => libc::ENODEV,
            };
            Err(BusError::Open {
                iface: "vcan0".into(),
                error: io::Error::from_raw_os_error(errno),
            })
        };
        let stats = run_with(&config(), first, open, &mut writer, end.notified())
            .await
            .unwrap();
        (String::from_utf8(writer.into_inner()).unwrap(), stats)
    }

    fn data_bytes(log: &str) -> Vec<u8> {
        LogReader::new(log.as_bytes())
            .map(|r| r.unwrap().frame.data()[0])
            .collect()
    }

    #[tokio::test]
    async fn frames_and_drop_reports_are_written_in_order_and_queue_is_drained() {
        let end = Arc::new(Notify::new());
        let steps = vec![
            Step::Frame(rx(1, 0)),
            Step::Frame(rx(2, 3)),
            Step::Frame(rx(3, 3)),
            Step::End,
        ];
        let source = Scripted::new(steps, vec![rx(4, 3), rx(5, 3)], &end);
        let (log, stats) = run_script(source, VecDeque::new(), &end).await;
        assert_eq!(data_bytes(&log), [1, 2, 3, 4, 5]);
        let lines: Vec<&str> = log.lines().collect();
        assert_eq!(
            lines[1],
            "DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 3)"
        );
        assert_eq!(lines[2], "(1700000000.000002) vcan0 100#02");
        assert_eq!(stats.frames, 5);
        assert_eq!(stats.kernel_drops, 3);
        assert_eq!(stats.drop_reports, 1);
    }

    #[tokio::test]
    async fn interface_down_keeps_the_socket_and_bad_frames_are_skipped() {
        let end = Arc::new(Notify::new());
        let steps = vec![
            Step::Frame(rx(1, 0)),
            Step::Fail(libc::ENETDOWN),
            Step::BadFrame,
            Step::Frame(rx(2, 0)),
            Step::End,
        ];
        let source = Scripted::new(steps, vec![], &end);
        let (log, stats) = run_script(source, VecDeque::new(), &end).await;
        assert_eq!(data_bytes(&log), [1, 2]);
        assert_eq!(stats.went_down, 1);
        assert_eq!(stats.bad_frames, 1);
        assert_eq!(stats.reopened, 0);
    }

    #[tokio::test]
    async fn vanished_interface_is_reopened_with_backoff_and_drop_counts_restart() {
        let end = Arc::new(Notify::new());
        let first = Scripted::new(
            vec![Step::Frame(rx(1, 2)), Step::Fail(libc::ENODEV)],
            vec![],
            &end,
        );
        let second = Scripted::new(
            vec![Step::Frame(rx(2, 0)), Step::Frame(rx(3, 1)), Step::End],
            vec![],
            &end,
        );
        let reopens = VecDeque::from([Err(libc::ENODEV), Err(libc::ENODEV), Ok(second)]);
        let (log, stats) = run_script(first, reopens, &end).await;
        assert_eq!(data_bytes(&log), [1, 2, 3]);
        assert_eq!(stats.reopened, 1);
        // 2 drops on the first socket, then 1 on the new one (counted from 0).
        assert_eq!(stats.kernel_drops, 3);
        assert!(log.contains("DROPCOUNT: dropped 1 CAN frame on 'vcan0' socket (total drops 1)"));
    }
}
