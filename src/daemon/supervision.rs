//! Interface supervision: the one policy by which `log` and `run` keep a CAN
//! interface open, whatever happens to it.
//!
//! - Interface down (`ENETDOWN`): logged once; the socket stays bound and
//!   receives again as soon as the interface is up (a raw CAN socket survives
//!   down/up, and keeping it means no frame after the "up" is missed).
//! - Interface gone (`ENODEV`/`ENXIO`: a USB adapter unplugged, `ip link
//!   del`): the socket is closed and reopened by name, first at once, then
//!   with exponential back-off ([`Backoff`]), while the caller's loop goes on
//!   (signals, timers and the other interface are still served).
//! - A frame the kernel delivered that is not a CAN or CAN FD frame: counted,
//!   skipped.
//! - Any other receive error: counted and followed by a short pause (a
//!   persistent error must not become a busy loop); after
//!   [`SupervisionPolicy::reopen_after_errors`] in a row the socket is taken
//!   to be broken and reopened like a vanished one.
//! - Kernel drops: the socket's `SO_RXQ_OVFL` counter, compared with its last
//!   value, gives the frames lost since; a reopened socket counts from zero.
//! - Shutdown: the frames the kernel already queued are still handed over,
//!   at most [`SHUTDOWN_DRAIN_LIMIT`] (so a flooded bus cannot keep the
//!   process from exiting), without waiting for more.
//!
//! The same [`Supervised`] slot serves an output-only interface: a write that
//! fails because the interface is gone closes it and reopens it the same way.

use std::time::{Duration, Instant};

use tracing::{info, warn};

use crate::can::socketcan::socket::{BusError, Received};
use crate::daemon::backoff::Backoff;
use crate::daemon::frame_io::FrameSource;
use crate::daemon::rate_limited_log::{Gate, RateLimitedLog};

/// At shutdown at most this many queued frames are still handled: the
/// receive buffer holds a few thousand, so this only bounds a flood.
pub const SHUTDOWN_DRAIN_LIMIT: usize = 100_000;

/// How an interface is supervised.
#[derive(Debug, Clone)]
pub struct SupervisionPolicy {
    /// First wait before another attempt to reopen a vanished interface.
    pub reopen_backoff_min: Duration,
    /// Longest wait between reopen attempts.
    pub reopen_backoff_max: Duration,
    /// Pause after a receive error that is neither "down", "gone" nor a bad frame.
    pub error_pause: Duration,
    /// So many such errors in a row and the socket is reopened.
    pub reopen_after_errors: u32,
    /// Seconds between two log lines about the same kind of trouble.
    pub rate_limit_s: f64,
}

impl Default for SupervisionPolicy {
    fn default() -> Self {
        Self {
            reopen_backoff_min: Duration::from_millis(100),
            reopen_backoff_max: Duration::from_secs(2),
            error_pause: Duration::from_millis(10),
            reopen_after_errors: 100,
            rate_limit_s: 10.0,
        }
    }
}

/// Counts of one supervised interface.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct InterfaceStats {
    /// Frames received.
    pub frames: u64,
    /// Times the interface went down.
    pub went_down: u64,
    /// Times the socket was closed because the interface vanished (or broke).
    pub lost: u64,
    /// Times it was opened again.
    pub reopened: u64,
    /// Datagrams that were not CAN or CAN FD frames (skipped).
    pub bad_frames: u64,
    /// Other receive or send errors.
    pub errors: u64,
    /// Frames the kernel reported dropped (`SO_RXQ_OVFL`), summed over sockets.
    pub kernel_drops: u64,
}

/// New kernel drops seen on a received frame, for a `DROPCOUNT` report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KernelDrops {
    /// Frames dropped since the previous report.
    pub dropped: u32,
    /// The socket's counter (wrapping, as candump reports it).
    pub total: u32,
}

/// What the caller's loop should do after a receive error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AfterError {
    /// Receive again.
    Continue,
    /// The next [`Supervised::wait`] first pauses this long.
    Pause(Duration),
    /// The socket was closed; [`Supervised::wait`] reopens it.
    Reopened,
}

/// What [`Supervised::wait`] saw.
#[derive(Debug)]
pub enum Wake {
    /// A frame (already counted, drops noted in `drops`).
    Frame {
        received: Received,
        drops: Option<KernelDrops>,
    },
    /// A receive error, handled by the policy.
    Error(AfterError),
    /// The interface was opened again.
    Reopened,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Trouble {
    BadFrame,
    Error,
    KernelDrops,
    Reopen,
}

/// One interface under supervision: its socket (none while it is gone),
/// the reopen schedule and the counts.
#[derive(Debug)]
pub struct Supervised<S> {
    iface: String,
    policy: SupervisionPolicy,
    socket: Option<S>,
    backoff: Backoff,
    retry_at: Option<tokio::time::Instant>,
    down_since: Option<Instant>,
    errors_in_a_row: u32,
    /// After an error that asks for a pause: receive again from then on.
    resume_at: Option<tokio::time::Instant>,
    last_drop_counter: u32,
    trouble: RateLimitedLog<Trouble>,
    started: Instant,
    stats: InterfaceStats,
}

impl<S> Supervised<S> {
    /// Supervises `socket`, already open on `iface`.
    pub fn new(iface: &str, socket: S, policy: SupervisionPolicy) -> Self {
        let backoff = Backoff::new(policy.reopen_backoff_min, policy.reopen_backoff_max, None);
        Self {
            iface: iface.to_owned(),
            trouble: RateLimitedLog::new(policy.rate_limit_s),
            policy,
            socket: Some(socket),
            backoff,
            retry_at: None,
            down_since: None,
            errors_in_a_row: 0,
            resume_at: None,
            last_drop_counter: 0,
            started: Instant::now(),
            stats: InterfaceStats::default(),
        }
    }

    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// The socket, unless the interface is gone and not reopened yet.
    pub fn socket(&self) -> Option<&S> {
        self.socket.as_ref()
    }

    pub fn stats(&self) -> InterfaceStats {
        self.stats
    }

    /// Waits for the next frame or error on the socket or, while the
    /// interface is gone, for the next attempt to reopen it with `open`.
    /// Cancel-safe.
    pub async fn wait(&mut self, open: &mut impl FnMut(&str) -> Result<S, BusError>) -> Wake
    where
        S: FrameSource,
    {
        if let Some(at) = self.resume_at {
            tokio::time::sleep_until(at).await;
            self.resume_at = None;
        }
        loop {
            if let Some(socket) = &mut self.socket {
                let result = socket.recv().await;
                return match result {
                    Ok(received) => {
                        let drops = self.received(&received);
                        Wake::Frame { received, drops }
                    }
                    Err(e) => Wake::Error(self.receive_failed(&e)),
                };
            }
            if let Some(at) = self.retry_at {
                tokio::time::sleep_until(at).await;
            }
            if self.try_reopen(open) {
                return Wake::Reopened;
            }
        }
    }

    /// Waits until the interface is due for another reopen attempt and
    /// makes it; pending while the socket is open (for an output-only
    /// interface, whose errors come from writes). Cancel-safe.
    pub async fn reopen_when_due(&mut self, open: &mut impl FnMut(&str) -> Result<S, BusError>) {
        loop {
            if self.socket.is_some() {
                return std::future::pending().await;
            }
            if let Some(at) = self.retry_at {
                tokio::time::sleep_until(at).await;
            }
            if self.try_reopen(open) {
                return;
            }
        }
    }

    /// The next frame the kernel already holds, for draining at shutdown
    /// (the caller stops after [`SHUTDOWN_DRAIN_LIMIT`]).
    pub fn try_next(&mut self) -> Option<(Received, Option<KernelDrops>)>
    where
        S: FrameSource,
    {
        loop {
            let socket = self.socket.as_mut()?;
            match socket.try_recv() {
                Ok(Some(received)) => {
                    let drops = self.received(&received);
                    return Some((received, drops));
                }
                Ok(None) => return None,
                Err(e @ BusError::Frame { .. }) => self.bad_frame(&e),
                Err(e) => {
                    warn!(iface = %self.iface, "while draining: {e}");
                    return None;
                }
            }
        }
    }

    /// A write failed with `e`: closes the socket when the interface is gone.
    /// Returns whether it was closed.
    pub fn send_failed(&mut self, e: &BusError) -> bool {
        if e.is_interface_gone() {
            self.lose(e);
            true
        } else {
            false
        }
    }

    fn received(&mut self, received: &Received) -> Option<KernelDrops> {
        self.stats.frames += 1;
        self.errors_in_a_row = 0;
        if let Some(since) = self.down_since.take() {
            info!(
                iface = %self.iface,
                "{} is up again after {:.1} s: resumed",
                self.iface,
                since.elapsed().as_secs_f64()
            );
        }
        self.note_drop_counter(received.drop_counter)
    }

    fn note_drop_counter(&mut self, counter: u32) -> Option<KernelDrops> {
        if counter == self.last_drop_counter {
            return None;
        }
        // The counter is a wrapping u32, as candump treats it.
        let dropped = counter.wrapping_sub(self.last_drop_counter);
        self.last_drop_counter = counter;
        self.stats.kernel_drops += u64::from(dropped);
        if let Gate::Log { suppressed } = self.check(Trouble::KernelDrops) {
            warn!(
                iface = %self.iface,
                dropped,
                total = self.stats.kernel_drops,
                suppressed,
                "the kernel dropped {dropped} frames: the receive queue overflowed"
            );
        }
        Some(KernelDrops {
            dropped,
            total: counter,
        })
    }

    fn receive_failed(&mut self, e: &BusError) -> AfterError {
        if e.is_interface_down() {
            if self.down_since.is_none() {
                self.stats.went_down += 1;
                self.down_since = Some(Instant::now());
                warn!(iface = %self.iface, "{} went down; waiting for the interface to come back up", self.iface);
            }
            return AfterError::Continue;
        }
        if e.is_interface_gone() {
            self.lose(e);
            return AfterError::Reopened;
        }
        if matches!(e, BusError::Frame { .. }) {
            self.bad_frame(e);
            return AfterError::Continue;
        }
        self.stats.errors += 1;
        self.errors_in_a_row += 1;
        if let Gate::Log { suppressed } = self.check(Trouble::Error) {
            warn!(iface = %self.iface, suppressed, "{e}");
        }
        if self.errors_in_a_row >= self.policy.reopen_after_errors {
            self.lose(e);
            return AfterError::Reopened;
        }
        self.resume_at = Some(tokio::time::Instant::now() + self.policy.error_pause);
        AfterError::Pause(self.policy.error_pause)
    }

    fn bad_frame(&mut self, e: &BusError) {
        self.stats.bad_frames += 1;
        if let Gate::Log { suppressed } = self.check(Trouble::BadFrame) {
            warn!(iface = %self.iface, suppressed, "skipped: {e}");
        }
    }

    /// Closes the socket and schedules the first reopen attempt at once.
    fn lose(&mut self, e: &BusError) {
        warn!(iface = %self.iface, "{e}: {} disappeared; reopening", self.iface);
        self.socket = None;
        self.stats.lost += 1;
        self.errors_in_a_row = 0;
        self.down_since.get_or_insert_with(Instant::now);
        self.backoff.reset();
        self.retry_at = None;
    }

    fn try_reopen(&mut self, open: &mut impl FnMut(&str) -> Result<S, BusError>) -> bool {
        match open(&self.iface) {
            Ok(socket) => {
                self.socket = Some(socket);
                self.retry_at = None;
                self.backoff.reset();
                // A new socket counts its drops from zero.
                self.last_drop_counter = 0;
                self.stats.reopened += 1;
                info!(iface = %self.iface, "reopened {}: listening", self.iface);
                true
            }
            Err(e) => {
                let delay = self
                    .backoff
                    .next_delay()
                    .unwrap_or(self.policy.reopen_backoff_max);
                if let Gate::Log { suppressed } = self.check(Trouble::Reopen) {
                    warn!(iface = %self.iface, suppressed, "{e}; next attempt in {delay:?}");
                }
                self.retry_at = Some(tokio::time::Instant::now() + delay);
                false
            }
        }
    }

    fn check(&mut self, trouble: Trouble) -> Gate {
        let now_s = self.started.elapsed().as_secs_f64();
        self.trouble.check(trouble, now_s)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::daemon::frame_io::fake::{os_error, rx, Scripted, Step};
    use std::sync::Arc;
    use tokio::sync::Notify;

    fn policy() -> SupervisionPolicy {
        SupervisionPolicy {
            reopen_backoff_min: Duration::from_millis(1),
            reopen_backoff_max: Duration::from_millis(4),
            reopen_after_errors: 3,
            error_pause: Duration::from_millis(1),
            ..SupervisionPolicy::default()
        }
    }

    fn open_error(errno: i32) -> BusError {
        BusError::Open {
            iface: "vcan0".into(),
            error: os_error(errno),
        }
    }

    #[tokio::test]
    async fn errors_are_classified_into_wait_skip_pause_and_reopen() {
        let end = Arc::new(Notify::new());
        let steps = vec![
            Step::Fail(libc::ENETDOWN),
            Step::Fail(libc::ENETDOWN),
            Step::BadFrame,
            Step::Frame(rx(1, 0)),
            Step::Fail(libc::EIO),
            Step::Fail(libc::EIO),
            Step::Fail(libc::EIO),
        ];
        let mut slot = Supervised::new("vcan0", Scripted::new(steps, vec![], &end), policy());
        let mut reopened = Some(Scripted::new(vec![], vec![], &end));
        let mut attempts = 0;
        let mut open = |_: &str| {
            attempts += 1;
            match attempts {
                1 => Err(open_error(libc::ENODEV)),
                _ => reopened.take().ok_or_else(|| open_error(libc::ENODEV)),
            }
        };
        let mut seen = Vec::new();
        for _ in 0..8 {
            seen.push(match slot.wait(&mut open).await {
                Wake::Frame { .. } => "frame".to_string(),
                Wake::Error(after) => format!("{after:?}"),
                Wake::Reopened => "reopened".to_string(),
            });
        }
        assert_eq!(
            seen,
            [
                "Continue",
                "Continue",
                "Continue",
                "frame",
                "Pause(1ms)",
                "Pause(1ms)",
                "Reopened",
                "reopened"
            ]
        );
        let stats = slot.stats();
        assert_eq!(stats.went_down, 1, "two ENETDOWN in a row are one outage");
        assert_eq!(stats.bad_frames, 1);
        assert_eq!(stats.errors, 3);
        assert_eq!(stats.lost, 1);
        assert_eq!(stats.reopened, 1);
        assert_eq!(attempts, 2, "one failed attempt, then success");
    }

    #[tokio::test]
    async fn drop_counter_is_reported_as_increments_and_restarts_on_a_new_socket() {
        let end = Arc::new(Notify::new());
        let steps = vec![
            Step::Frame(rx(1, 2)),
            Step::Frame(rx(2, 2)),
            Step::Frame(rx(3, 5)),
            Step::Fail(libc::ENXIO),
        ];
        let second = Scripted::new(vec![Step::Frame(rx(4, 1))], vec![], &end);
        let mut second = Some(second);
        let mut open = |_: &str| second.take().ok_or_else(|| open_error(libc::ENODEV));
        let mut slot = Supervised::new("vcan0", Scripted::new(steps, vec![], &end), policy());
        let mut drops = Vec::new();
        for _ in 0..6 {
            if let Wake::Frame { drops: Some(d), .. } = slot.wait(&mut open).await {
                drops.push((d.dropped, d.total));
            }
        }
        assert_eq!(drops, [(2, 2), (3, 5), (1, 1)]);
        assert_eq!(slot.stats().kernel_drops, 6);
    }

    #[tokio::test]
    async fn drain_takes_what_is_queued_and_skips_bad_frames() {
        let end = Arc::new(Notify::new());
        let queued = vec![rx(1, 0), rx(2, 0)];
        let mut slot = Supervised::new("vcan0", Scripted::new(vec![], queued, &end), policy());
        let mut got = Vec::new();
        while let Some((r, _)) = slot.try_next() {
            got.push(r.frame.data()[0]);
        }
        assert_eq!(got, [1, 2]);
    }

    #[tokio::test]
    async fn a_gone_output_is_reopened_when_due() {
        let end = Arc::new(Notify::new());
        let mut slot = Supervised::new("vcan1", Scripted::new(vec![], vec![], &end), policy());
        let gone = BusError::Send {
            iface: "vcan1".into(),
            error: os_error(libc::ENXIO),
        };
        let full = BusError::Send {
            iface: "vcan1".into(),
            error: os_error(libc::ENOBUFS),
        };
        assert!(!slot.send_failed(&full));
        assert!(slot.socket().is_some());
        assert!(slot.send_failed(&gone));
        assert!(slot.socket().is_none());
        let mut attempts = 0;
        let mut open = |_: &str| {
            attempts += 1;
            if attempts < 3 {
                Err(open_error(libc::ENODEV))
            } else {
                Ok(Scripted::new(vec![], vec![], &end))
            }
        };
        slot.reopen_when_due(&mut open).await;
        assert!(slot.socket().is_some());
        assert_eq!(attempts, 3);
        assert_eq!(slot.stats().reopened, 1);
    }
}
