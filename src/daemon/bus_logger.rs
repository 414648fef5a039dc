//! The bus logger behind `ads-gateway log`: every frame seen on one
//! interface, with its kernel receive time, appended to a candump log, until
//! told to stop.
//!
//! - Frames are written through the caller's (buffered) [`LogWriter`]; the
//!   buffer is flushed once a second while traffic flows, and on shutdown.
//! - Kernel drop reports: when the socket's `SO_RXQ_OVFL` counter moves, a
//!   `DROPCOUNT:` line is written before the frame that carried the new
//!   value, exactly as candump does.
//! - The interface is supervised by the policy of [`supervision`] (the same
//!   as `run`'s): down is waited for with the socket kept, gone is reopened
//!   with back-off, and at shutdown the frames already queued in the socket
//!   are drained and written before the log is flushed.
//!
//! [`supervision`]: crate::daemon::supervision

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::time::Duration;

use tracing::info;

use crate::can::candump::{LogWriter, TimePrecision};
use crate::can::logformat::asc_writer::CandumpToAsc;
use crate::can::socketcan::socket::{BusError, BusSocket, Received, TimeSource};
use crate::daemon::control::{Control, ControlSource};
use crate::daemon::frame_io::FrameSource;
use crate::daemon::log_file;
use crate::daemon::supervision::{
    KernelDrops, Supervised, SupervisionPolicy, Wake, SHUTDOWN_DRAIN_LIMIT,
};

/// How often buffered log lines are flushed while frames arrive.
const FLUSH_PERIOD: Duration = Duration::from_secs(1);

/// What to log and how.
#[derive(Debug, Clone)]
pub struct LoggerConfig {
    pub iface: String,
    /// Receive buffer to ask the kernel for (bytes).
    pub rcvbuf_bytes: usize,
    /// How the interface is kept open.
    pub policy: SupervisionPolicy,
}

impl LoggerConfig {
    pub fn new(iface: &str) -> Self {
        Self {
            iface: iface.to_owned(),
            rcvbuf_bytes: crate::can::socketcan::DEFAULT_RCVBUF_BYTES,
            policy: SupervisionPolicy::default(),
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

/// Logs `socket` (opened on `config.iface`, see [`open`]) to `writer` (the
/// file at `path`, see [`log_file::create`]) until `control` says stop;
/// reopens the socket when the interface vanishes and the file on request.
pub async fn run(
    config: &LoggerConfig,
    socket: BusSocket,
    writer: &mut LogWriter<BufWriter<File>>,
    path: &Path,
    control: impl ControlSource,
) -> Result<LoggerStats, LoggerError> {
    log_setup(&socket);
    let reopen = |iface: &str| BusSocket::open(iface, config.rcvbuf_bytes).inspect(log_setup);
    let reopen_log = |writer: &mut LogWriter<BufWriter<File>>| log_file::reopen(path, writer);
    run_with(config, socket, reopen, writer, reopen_log, control).await
}

/// As [`run`], writing Vector ASC to `file` (created at `path`, see
/// [`log_file::create`]; `log --format asc`):
/// the loop writes candump lines and [`CandumpToAsc`] turns each into an ASC
/// event. A reopen (SIGHUP) ends the current file with its footer and starts
/// a new one with its own header, as a rotated ASC log must be complete.
pub async fn run_asc(
    config: &LoggerConfig,
    socket: BusSocket,
    file: BufWriter<File>,
    path: &Path,
    control: impl ControlSource,
) -> Result<LoggerStats, LoggerError> {
    log_setup(&socket);
    let asc = CandumpToAsc::new(file);
    let mut writer = LogWriter::with_precision(asc, TimePrecision::Nanos);
    let reopen = |iface: &str| BusSocket::open(iface, config.rcvbuf_bytes).inspect(log_setup);
    let reopen_log = |writer: &mut LogWriter<CandumpToAsc<BufWriter<File>>>| {
        log_file::reopen_asc(path, writer);
    };
    let stats = run_with(config, socket, reopen, &mut writer, reopen_log, control).await?;
    let mut file = writer.into_inner().finish()?;
    file.flush()?;
    Ok(stats)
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
    source: S,
    mut reopen: impl FnMut(&str) -> Result<S, BusError>,
    writer: &mut LogWriter<W>,
    mut reopen_log: impl FnMut(&mut LogWriter<W>),
    mut control: impl ControlSource,
) -> Result<LoggerStats, LoggerError> {
    let mut input = Supervised::new(&config.iface, source, config.policy.clone());
    let mut log = FrameLog::new(&config.iface);
    let mut flush_timer = tokio::time::interval(FLUSH_PERIOD);
    flush_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut unflushed = false;
    loop {
        tokio::select! {
            biased;
            request = control.next() => match request {
                Control::Stop(who) => {
                    info!("{who}: stopping");
                    break;
                }
                Control::ReopenLog => reopen_log(writer),
            },
            wake = input.wait(&mut reopen) => {
                if let Wake::Frame { received, drops } = wake {
                    log.write(writer, &received, drops)?;
                    unflushed = true;
                }
            }
            _ = flush_timer.tick(), if unflushed => {
                writer.flush()?;
                unflushed = false;
            }
        }
    }
    for _ in 0..SHUTDOWN_DRAIN_LIMIT {
        let Some((received, drops)) = input.try_next() else {
            break;
        };
        log.write(writer, &received, drops)?;
    }
    writer.flush()?;
    let interface = input.stats();
    Ok(LoggerStats {
        kernel_drops: interface.kernel_drops,
        went_down: interface.went_down,
        reopened: interface.reopened,
        bad_frames: interface.bad_frames,
        ..log.stats
    })
}

/// Writes frames and drop reports, and keeps the counts.
struct FrameLog<'a> {
    iface: &'a str,
    stats: LoggerStats,
}

impl<'a> FrameLog<'a> {
    fn new(iface: &'a str) -> Self {
        Self {
            iface,
            stats: LoggerStats::default(),
        }
    }

    fn write<W: Write>(
        &mut self,
        writer: &mut LogWriter<W>,
        rx: &Received,
        drops: Option<KernelDrops>,
    ) -> io::Result<()> {
        if let Some(d) = drops {
            writer.write_drop_count(self.iface, d.dropped, d.total)?;
            self.stats.drop_reports += 1;
        }
        if rx.time_source == TimeSource::Fallback {
            self.stats.fallback_timestamps += 1;
        }
        writer.write_frame(rx.time, self.iface, &rx.frame)?;
        self.stats.frames += 1;
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::candump::LogReader;
    use crate::daemon::frame_io::fake::{os_error, rx, Scripted, Step, StopOn};
    use std::collections::VecDeque;
    use std::sync::Arc;
    use tokio::sync::Notify;

    fn config() -> LoggerConfig {
        LoggerConfig {
            policy: SupervisionPolicy {
                reopen_backoff_min: Duration::from_millis(1),
                reopen_backoff_max: Duration::from_millis(4),
                ..SupervisionPolicy::default()
            },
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
        let open = move |_: &str| {
            let errno = match reopens.pop_front() {
                Some(Ok(source)) => return Ok(source),
                Some(Err(errno)) => errno,
                None => libc::ENODEV,
            };
            Err(BusError::Open {
                iface: "vcan0".into(),
                error: os_error(errno),
            })
        };
        let no_reopen = |_: &mut LogWriter<Vec<u8>>| {};
        let stop = StopOn(Arc::clone(end));
        let stats = run_with(&config(), first, open, &mut writer, no_reopen, stop)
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
