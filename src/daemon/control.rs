//! Requests from outside to the live loops of `log` and `run`, and the
//! signals that make them: SIGINT and SIGTERM stop (after draining, exit
//! status 0).

use std::future::Future;

use tokio::signal::unix::{signal, Signal, SignalKind};

/// A request from outside (a signal, or a test).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Drain and stop; the name says who asked (`SIGTERM`).
    Stop(&'static str),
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
}

impl Signals {
    pub fn install() -> std::io::Result<Self> {
        Ok(Self {
            interrupt: signal(SignalKind::interrupt())?,
            terminate: signal(SignalKind::terminate())?,
        })
    }
}

impl ControlSource for Signals {
    async fn next(&mut self) -> Control {
        tokio::select! {
            _ = self.interrupt.recv() => Control::Stop("SIGINT"),
            _ = self.terminate.recv() => Control::Stop("SIGTERM"),
        }
    }
}
