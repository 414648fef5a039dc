//! Requests from outside to the live loops of `log` and `run`, and the
//! signals that make them: SIGINT and SIGTERM stop (after draining, exit
//! status 0); SIGHUP reopens the log file (the logrotate convention, instead
//! of the default action, which kills the process unflushed).

use std::future::Future;

use tokio::signal::unix::{signal, Signal, SignalKind};

/// A request from outside (a signal, or a test).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Drain and stop; the name says who asked (`SIGTERM`).
    Stop(&'static str),
    /// Close the log file and open it again by name.
    ReopenLog,
}

/// Where requests come from.
pub trait ControlSource {
    fn next(&mut self) -> impl Future<Output = Control>;
}

/// The installed handlers. Install them before opening anything, so that a
/// signal right after "listening" stops the process cleanly.
#[derive(Debug)]
pub struct Signals {
    interrupt: Signal,
    terminate: Signal,
    hangup: Signal,
}

impl Signals {
    pub fn install() -> std::io::Result<Self> {
        Ok(Self {
            interrupt: signal(SignalKind::interrupt())?,
            terminate: signal(SignalKind::terminate())?,
            hangup: signal(SignalKind::hangup())?,
        })
    }
}

impl ControlSource for Signals {
    async fn next(&mut self) -> Control {
        tokio::select! {
            _ = self.interrupt.recv() => Control::Stop("SIGINT"),
            _ = self.terminate.recv() => Control::Stop("SIGTERM"),
            _ = self.hangup.recv() => Control::ReopenLog,
        }
    }
}
