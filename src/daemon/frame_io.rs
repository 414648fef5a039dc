//! Where the live loops get frames from and put frames to: the real socket
//! ([`BusSocket`]) or, in tests, a scripted fake (see `fake` below), so the
//! bus logger and the gateway driver are tested without a CAN interface.

use std::future::Future;

use crate::can::frame::CanFrame;
use crate::can::socketcan::socket::{BusError, BusSocket, Received};

/// A source of received frames.
pub trait FrameSource {
    /// Waits for the next frame (cancel-safe: a frame is never half taken).
    fn recv(&mut self) -> impl Future<Output = Result<Received, BusError>>;
    /// The next frame if one is queued, without waiting.
    fn try_recv(&mut self) -> Result<Option<Received>, BusError>;
}

/// A place to write frames to.
pub trait FrameSink {
    /// One write; a full transmit queue comes back as an error
    /// ([`BusError::is_tx_queue_full`]) for the caller to retry later.
    fn send_once(&self, frame: &CanFrame) -> impl Future<Output = Result<(), BusError>>;
}

impl FrameSource for BusSocket {
    fn recv(&mut self) -> impl Future<Output = Result<Received, BusError>> {
        BusSocket::recv(self)
    }

    fn try_recv(&mut self) -> Result<Option<Received>, BusError> {
        BusSocket::try_recv(self)
    }
}

impl FrameSink for BusSocket {
    fn send_once(&self, frame: &CanFrame) -> impl Future<Output = Result<(), BusError>> {
        BusSocket::send_once(self, frame)
    }
}

/// Scripted frame sources and sinks for the loops' unit tests.
#[cfg(test)]
#[allow(clippy::unwrap_used)]
pub(crate) mod fake {
    use std::cell::{Cell, RefCell};
    use std::collections::VecDeque;
    use std::io;
    use std::rc::Rc;
    use std::sync::Arc;

    use tokio::sync::Notify;

    use super::*;
    use crate::can::frame::{CanId, Timestamp};
    use crate::can::socketcan::convert::ConvertError;
    use crate::can::socketcan::socket::TimeSource;

    /// One scripted event of a fake socket.
    pub enum Step {
        Frame(Received),
        /// A receive error with this errno.
        Fail(i32),
        BadFrame,
        /// Something that happens to the world at this point of the script
        /// (an interface deleted, say); then the next step.
        Call(Box<dyn FnOnce()>),
        /// The script is over: notify `end`, then stay idle like a quiet bus.
        End,
    }

    impl std::fmt::Debug for Step {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            match self {
                Step::Frame(rx) => write!(f, "Frame({rx:?})"),
                Step::Fail(errno) => write!(f, "Fail({errno})"),
                Step::BadFrame => write!(f, "BadFrame"),
                Step::Call(_) => write!(f, "Call"),
                Step::End => write!(f, "End"),
            }
        }
    }

    /// A socket that plays a script, and writes to `sink` if it has one.
    #[derive(Debug)]
    pub struct Scripted {
        steps: VecDeque<Step>,
        /// Frames `try_recv` finds queued at shutdown.
        queued: VecDeque<Received>,
        end: Arc<Notify>,
        sink: Option<Recording>,
        /// Deliver each frame at its receive time, counted from the first
        /// frame on the tokio clock (pause it in tests), instead of at once.
        paced: bool,
        first: Option<(Timestamp, tokio::time::Instant)>,
    }

    impl Scripted {
        pub fn new(steps: Vec<Step>, queued: Vec<Received>, end: &Arc<Notify>) -> Self {
            Self {
                steps: steps.into(),
                queued: queued.into(),
                end: Arc::clone(end),
                sink: None,
                paced: false,
                first: None,
            }
        }

        pub fn paced(mut self) -> Self {
            self.paced = true;
            self
        }

        async fn wait_for_its_time(&mut self, rx: &Received) {
            if !self.paced {
                return;
            }
            let (t0, start) = *self
                .first
                .get_or_insert_with(|| (rx.time, tokio::time::Instant::now()));
            let offset_s = rx.time.as_secs_f64() - t0.as_secs_f64();
            if offset_s > 0.0 {
                tokio::time::sleep_until(start + std::time::Duration::from_secs_f64(offset_s))
                    .await;
            }
        }

        pub fn with_sink(mut self, sink: Recording) -> Self {
            self.sink = Some(sink);
            self
        }
    }

    pub fn os_error(errno: i32) -> io::Error {
        io::Error::from_raw_os_error(errno)
    }

    impl FrameSource for Scripted {
        async fn recv(&mut self) -> Result<Received, BusError> {
            // Yield once, as a real socket would between frames, so the
            // loop's other branches (timers, signals) get their turn.
            tokio::task::yield_now().await;
            loop {
                // A paced frame is taken only once its time has come, so a
                // cancelled receive loses nothing (as with a real socket).
                if let Some(Step::Frame(rx)) = self.steps.front() {
                    let rx = *rx;
                    self.wait_for_its_time(&rx).await;
                }
                return match self.steps.pop_front() {
                    Some(Step::Frame(rx)) => Ok(rx),
                    Some(Step::Fail(errno)) => Err(BusError::Receive {
                        iface: "vcan0".into(),
                        error: os_error(errno),
                    }),
                    Some(Step::BadFrame) => Err(BusError::Frame {
                        iface: "vcan0".into(),
                        error: ConvertError::UnexpectedLength(5),
                    }),
                    Some(Step::Call(event)) => {
                        event();
                        continue;
                    }
                    Some(Step::End) | None => {
                        self.end.notify_one();
                        std::future::pending().await
                    }
                };
            }
        }

        fn try_recv(&mut self) -> Result<Option<Received>, BusError> {
            Ok(self.queued.pop_front())
        }
    }

    impl FrameSink for Scripted {
        async fn send_once(&self, frame: &CanFrame) -> Result<(), BusError> {
            match &self.sink {
                Some(sink) => sink.send_once(frame).await,
                None => panic!("this fake socket has no sink"),
            }
        }
    }

    /// A fake CAN bus to write to: it records what was written, can refuse
    /// the next `full_for` writes with `ENOBUFS`, and can be deleted and
    /// created again like `ip link del/add` (a socket opened before the
    /// deletion then fails with `ENXIO` for good).
    #[derive(Debug)]
    pub struct Bus {
        pub sent: RefCell<Vec<CanFrame>>,
        pub full_for: Cell<u32>,
        exists: Cell<bool>,
        generation: Cell<u32>,
    }

    impl Bus {
        pub fn new() -> Rc<Self> {
            Rc::new(Self {
                sent: RefCell::new(Vec::new()),
                full_for: Cell::new(0),
                exists: Cell::new(true),
                generation: Cell::new(0),
            })
        }

        pub fn delete(&self) {
            self.exists.set(false);
            self.generation.set(self.generation.get() + 1);
        }

        pub fn create(&self) {
            self.exists.set(true);
        }

        /// A socket on this bus, if it exists.
        pub fn open(self: &Rc<Self>) -> Result<Recording, BusError> {
            if self.exists.get() {
                Ok(Recording {
                    bus: Rc::clone(self),
                    generation: self.generation.get(),
                })
            } else {
                Err(BusError::Open {
                    iface: "vcan1".into(),
                    error: os_error(libc::ENODEV),
                })
            }
        }
    }

    /// A socket on a [`Bus`].
    #[derive(Debug)]
    pub struct Recording {
        bus: Rc<Bus>,
        generation: u32,
    }

    impl FrameSink for Recording {
        async fn send_once(&self, frame: &CanFrame) -> Result<(), BusError> {
            let send_error = |errno| BusError::Send {
                iface: "vcan1".into(),
                error: os_error(errno),
            };
            if self.generation != self.bus.generation.get() {
                return Err(send_error(libc::ENXIO));
            }
            let full_for = self.bus.full_for.get();
            if full_for > 0 {
                self.bus.full_for.set(full_for - 1);
                return Err(send_error(libc::ENOBUFS));
            }
            self.bus.sent.borrow_mut().push(*frame);
            Ok(())
        }
    }

    /// Asks to stop once `end` is notified (when a script is over).
    #[derive(Debug)]
    pub struct StopOn(pub Arc<Notify>);

    impl crate::daemon::control::ControlSource for StopOn {
        async fn next(&mut self) -> crate::daemon::control::Control {
            self.0.notified().await;
            crate::daemon::control::Control::Stop("test")
        }
    }

    /// A received classical frame `id#n` at second `1.7e9 + n ms`.
    pub fn rx(n: u8, drop_counter: u32) -> Received {
        Received {
            time: Timestamp::new(1_700_000_000, u32::from(n) * 1000),
            time_source: TimeSource::Kernel,
            frame: CanFrame::classic(CanId::Standard(0x100), &[n]).unwrap(),
            drop_counter,
        }
    }
}
