//! The live gateway's log writer: a plain OS thread that drains the bounded
//! logging queue ([`log_queue`](crate::daemon::log_queue)) into a candump
//! log, so file I/O never runs on the thread that reads the bus and steps
//! the estimator.

use std::fs::File;
use std::io::{self, BufWriter};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use tokio::sync::mpsc;

use crate::can::candump::LogWriter;
use crate::daemon::log_file;
use crate::daemon::log_queue::{Direction, LogEntry, LogSink, Offer};

/// The socket name in `DROPCOUNT` lines for entries lost in the logging
/// queue (kernel drops carry the interface's name, as candump writes them).
pub const QUEUE_SOCKET_NAME: &str = "log-queue";

/// What goes down the channel.
#[derive(Debug)]
enum Message {
    Entry(LogEntry),
    /// Reopen the file (after the entries before it).
    Reopen,
}

/// The producer end: a tokio bounded channel, offered to without waiting.
#[derive(Debug)]
pub struct ChannelSink {
    tx: mpsc::Sender<Message>,
    /// A reopen request that found the channel full: the writer looks at
    /// this after every batch (and a full channel means a batch is coming).
    reopen: Arc<AtomicBool>,
}

impl ChannelSink {
    /// Asks the writer to reopen the log file by name (SIGHUP).
    pub fn request_reopen(&self) {
        if self.tx.try_send(Message::Reopen).is_err() {
            self.reopen.store(true, Ordering::Release);
        }
    }
}

impl LogSink for ChannelSink {
    fn offer(&mut self, entry: LogEntry) -> Offer {
        match self.tx.try_send(Message::Entry(entry)) {
            Ok(()) => Offer::Accepted {
                len_after: self.tx.max_capacity() - self.tx.capacity(),
            },
            Err(mpsc::error::TrySendError::Full(_)) => Offer::Full,
            Err(mpsc::error::TrySendError::Closed(_)) => Offer::Closed,
        }
    }
}

/// What the writer did, returned when it is joined.
#[derive(Debug, Clone, Copy, Default)]
pub struct WriterSummary {
    pub frames_written: u64,
    pub drop_lines: u64,
}

/// Why the log could not be written.
#[derive(Debug, thiserror::Error)]
pub enum LogWriterError {
    #[error("cannot create log {path}: {source}")]
    Create { path: PathBuf, source: io::Error },
    #[error("cannot start the log writer thread: {0}")]
    Spawn(io::Error),
    #[error("cannot write log {path}: {source}")]
    Write { path: PathBuf, source: io::Error },
    #[error("the log writer thread panicked")]
    Panicked,
}

/// The running writer thread.
#[derive(Debug)]
pub struct LogWriterThread {
    path: PathBuf,
    handle: JoinHandle<io::Result<WriterSummary>>,
}

impl LogWriterThread {
    /// Creates the log file and starts the writer; frames received are
    /// named `input_iface`, frames sent `output_iface`.
    pub fn spawn(
        path: &Path,
        capacity: usize,
        input_iface: String,
        output_iface: String,
    ) -> Result<(ChannelSink, LogWriterThread), LogWriterError> {
        let file = log_file::create(path).map_err(|source| LogWriterError::Create {
            path: path.into(),
            source,
        })?;
        let writer = LogWriter::new(file);
        let (tx, rx) = mpsc::channel(capacity);
        let reopen = Arc::new(AtomicBool::new(false));
        let target = Target {
            path: path.into(),
            reopen: Arc::clone(&reopen),
            input_iface,
            output_iface,
        };
        let handle = std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || drain(rx, writer, &target))
            .map_err(LogWriterError::Spawn)?;
        let thread = LogWriterThread {
            path: path.into(),
            handle,
        };
        Ok((ChannelSink { tx, reopen }, thread))
    }

    /// Waits for the writer to write everything queued (the sink must have
    /// been dropped, which closes the queue) and flush.
    pub fn join(self) -> Result<WriterSummary, LogWriterError> {
        match self.handle.join() {
            Ok(result) => result.map_err(|source| LogWriterError::Write {
                path: self.path,
                source,
            }),
            Err(_) => Err(LogWriterError::Panicked),
        }
    }
}

/// Where and under which names the writer writes.
struct Target {
    path: PathBuf,
    reopen: Arc<AtomicBool>,
    input_iface: String,
    output_iface: String,
}

fn drain(
    mut rx: mpsc::Receiver<Message>,
    mut writer: LogWriter<BufWriter<File>>,
    target: &Target,
) -> io::Result<WriterSummary> {
    let mut summary = WriterSummary::default();
    let mut batch = Vec::with_capacity(1024);
    // Blocks until something is queued or every sender is gone; flushing
    // after each batch keeps the file current when the bus is quiet, at a
    // cost of one write per batch when it is busy.
    while rx.blocking_recv_many(&mut batch, 1024) > 0 {
        for message in batch.drain(..) {
            match message {
                Message::Entry(entry) => write_entry(&mut writer, &entry, target, &mut summary)?,
                Message::Reopen => log_file::reopen(&target.path, &mut writer),
            }
        }
        if target.reopen.swap(false, Ordering::AcqRel) {
            log_file::reopen(&target.path, &mut writer);
        }
        writer.flush()?;
    }
    writer.flush()?;
    writer.get_ref().get_ref().sync_all()?;
    Ok(summary)
}

fn write_entry(
    writer: &mut LogWriter<BufWriter<File>>,
    entry: &LogEntry,
    target: &Target,
    summary: &mut WriterSummary,
) -> io::Result<()> {
    let (input_iface, output_iface) = (&target.input_iface, &target.output_iface);
    match *entry {
        LogEntry::Frame {
            time,
            direction,
            frame,
        } => {
            let iface = match direction {
                Direction::Received => input_iface,
                Direction::Sent => output_iface,
            };
            writer.write_frame(time, iface, &frame)?;
            summary.frames_written += 1;
        }
        LogEntry::Dropped { dropped, total } => {
            writer.write_drop_count(QUEUE_SOCKET_NAME, dropped, total)?;
            summary.drop_lines += 1;
        }
        LogEntry::KernelDropped { dropped, total } => {
            writer.write_drop_count(input_iface, dropped, total)?;
            summary.drop_lines += 1;
        }
    }
    Ok(())
}
