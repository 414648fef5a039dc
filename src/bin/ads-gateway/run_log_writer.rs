//! The `run` command's log writer: a plain OS thread that drains the bounded
//! logging queue into a candump log, so file I/O never runs on the thread
//! that reads the bus and steps the estimator.

use std::fs::File;
use std::io::{self, BufWriter};
use std::path::Path;
use std::thread::JoinHandle;

use ads_gateway::can::candump::LogWriter;
use ads_gateway::daemon::log_queue::{Direction, LogEntry, LogSink, Offer};
use anyhow::Context;
use tokio::sync::mpsc;

/// The socket name in `DROPCOUNT` lines for entries lost in the logging
/// queue (kernel drops carry the interface's name, as candump writes them).
pub const QUEUE_SOCKET_NAME: &str = "log-queue";

/// The producer end: a tokio bounded channel, offered to without waiting.
#[derive(Debug)]
pub struct ChannelSink(mpsc::Sender<LogEntry>);

impl LogSink for ChannelSink {
    fn offer(&mut self, entry: LogEntry) -> Offer {
        match self.0.try_send(entry) {
            Ok(()) => Offer::Accepted {
                len_after: self.0.max_capacity() - self.0.capacity(),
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

/// The running writer thread.
#[derive(Debug)]
pub struct LogWriterThread {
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
    ) -> anyhow::Result<(ChannelSink, LogWriterThread)> {
        let file =
            File::create(path).with_context(|| format!("creating log {}", path.display()))?;
        let writer = LogWriter::new(BufWriter::with_capacity(1 << 16, file));
        let (tx, rx) = mpsc::channel(capacity);
        let handle = std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || drain(rx, writer, &input_iface, &output_iface))
            .context("starting the log writer thread")?;
        Ok((ChannelSink(tx), LogWriterThread { handle }))
    }

    /// Waits for the writer to write everything queued (the sink must have
    /// been dropped, which closes the queue) and flush.
    pub fn join(self) -> anyhow::Result<WriterSummary> {
        match self.handle.join() {
            Ok(result) => Ok(result.context("writing the log")?),
            Err(_) => anyhow::bail!("the log writer thread panicked"),
        }
    }
}

fn drain(
    mut rx: mpsc::Receiver<LogEntry>,
    mut writer: LogWriter<BufWriter<File>>,
    input_iface: &str,
    output_iface: &str,
) -> io::Result<WriterSummary> {
    let mut summary = WriterSummary::default();
    let mut batch = Vec::with_capacity(1024);
    // Blocks until something is queued or every sender is gone; flushing
    // after each batch keeps the file current when the bus is quiet, at a
    // cost of one write per batch when it is busy.
    while rx.blocking_recv_many(&mut batch, 1024) > 0 {
        for entry in batch.drain(..) {
            write_entry(&mut writer, &entry, input_iface, output_iface, &mut summary)?;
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
    input_iface: &str,
    output_iface: &str,
    summary: &mut WriterSummary,
) -> io::Result<()> {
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
