//! A CAN_RAW socket on one interface, for tokio: `socketcan` 4 opens, binds
//! and configures it, frames go in and out as our [`CanFrame`], every received
//! frame comes with the kernel's receive timestamp and the socket's drop
//! counter.
//!
//! Why not `socketcan::tokio::CanFdSocket` as is: its
//! `read_frame_with_timestamp` does deliver `SO_TIMESTAMPNS`, but its
//! `recvmsg` ignores the `SO_RXQ_OVFL` control message (the kernel's count of
//! frames dropped because the socket's queue was full), and its `AsyncFd` is
//! private, so one cannot wait for readiness and call one's own `recvmsg`
//! (registering the fd a second time with epoll fails). So this wraps the
//! blocking `socketcan::CanFdSocket` in our own `tokio::io::unix::AsyncFd`
//! and receives with `nix::sys::socket::recvmsg`, parsing both control
//! messages (`nix` keeps this free of `unsafe`).
//!
//! Socket set-up, in the order of candump's: CAN FD frames enabled when the
//! kernel supports them (else classical only), all error classes
//! delivered (`CAN_RAW_ERR_FILTER` = `CAN_ERR_MASK`), `SO_TIMESTAMPNS`,
//! `SO_RXQ_OVFL`, and a large receive buffer (`SO_RCVBUFFORCE`, which
//! ignores `net.core.rmem_max` but needs `CAP_NET_ADMIN`, else `SO_RCVBUF`,
//! which the kernel caps at `rmem_max`).

use std::io::{self, IoSliceMut};
use std::os::fd::{AsFd, AsRawFd, OwnedFd};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use nix::sys::socket::{self as nixsock, sockopt, ControlMessageOwned, MsgFlags};
use nix::sys::time::TimeSpec;
use socketcan::{CanFdSocket, Socket as _, SocketOptions as _};
use tokio::io::unix::AsyncFd;
use tokio::io::Interest;

use super::convert::{from_kernel_bytes, to_socketcan, ConvertError, CANFD_MTU};
use crate::can::frame::{CanFrame, Timestamp};

/// Default receive buffer request: 8 MiB (the kernel doubles it for
/// bookkeeping). Each queued frame costs about 1 KiB of buffer, so this holds
/// several thousand frames while the reader is busy.
pub const DEFAULT_RCVBUF_BYTES: usize = 8 << 20;

/// How long [`BusSocket::send`] waits before retrying when the interface's
/// transmit queue is full (`ENOBUFS`, which the kernel does not report as
/// "would block").
const TX_QUEUE_FULL_RETRY: Duration = Duration::from_micros(200);

/// Errors of the bus layer. The message includes the OS error (which is
/// therefore not also a `source`, so error chains do not print it twice).
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("cannot open CAN interface {iface}: {error}")]
    Open { iface: String, error: io::Error },
    #[error("cannot configure the socket on {iface} ({what}): {error}")]
    Configure {
        iface: String,
        what: &'static str,
        error: io::Error,
    },
    #[error("receive on {iface} failed: {error}")]
    Receive { iface: String, error: io::Error },
    #[error("send on {iface} failed: {error}")]
    Send { iface: String, error: io::Error },
    #[error("bad frame on {iface}: {error}")]
    Frame { iface: String, error: ConvertError },
}

impl BusError {
    fn os_error(&self) -> Option<i32> {
        match self {
            BusError::Open { error, .. }
            | BusError::Configure { error, .. }
            | BusError::Receive { error, .. }
            | BusError::Send { error, .. } => error.raw_os_error(),
            BusError::Frame { .. } => None,
        }
    }

    /// The interface went down (`ENETDOWN`); the socket stays bound and
    /// receives again once the interface is up.
    pub fn is_interface_down(&self) -> bool {
        self.os_error() == Some(libc::ENETDOWN)
    }

    /// The interface's transmit queue is full (`ENOBUFS`): retry later.
    pub fn is_tx_queue_full(&self) -> bool {
        self.os_error() == Some(libc::ENOBUFS)
    }

    /// The interface disappeared (`ENODEV`, `ENXIO`): the socket is unbound
    /// and must be opened again.
    pub fn is_interface_gone(&self) -> bool {
        matches!(self.os_error(), Some(libc::ENODEV | libc::ENXIO))
    }
}

/// Where a receive time came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeSource {
    /// `SO_TIMESTAMPNS`: when the kernel queued the frame.
    Kernel,
    /// The kernel sent no timestamp; the time `recvmsg` returned.
    Fallback,
}

/// One received frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    pub time: Timestamp,
    pub time_source: TimeSource,
    pub frame: CanFrame,
    /// The socket's drop counter (`SO_RXQ_OVFL`): frames dropped on this
    /// socket since it was opened. The kernel only reports it once non-zero.
    pub drop_counter: u32,
}

/// What [`BusSocket::open`] managed to set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SocketSetup {
    /// CAN FD frames are received (the kernel supports `CAN_RAW_FD_FRAMES`).
    pub fd_frames: bool,
    /// `SO_RCVBUFFORCE` was accepted (else `SO_RCVBUF`, capped by `rmem_max`).
    pub rcvbuf_forced: bool,
    /// The receive buffer the kernel granted, in bytes (`SO_RCVBUF` read back).
    pub rcvbuf_bytes: usize,
}

/// A configured CAN_RAW socket bound to one interface.
#[derive(Debug)]
pub struct BusSocket {
    iface: String,
    fd: AsyncFd<CanFdSocket>,
    setup: SocketSetup,
    /// Ancillary data buffer for `recvmsg`, reused (no allocation per frame).
    cmsg: Vec<u8>,
    drop_counter: u32,
}

impl BusSocket {
    /// Opens and configures a socket on `iface` (see the module docs), with
    /// a receive buffer of `rcvbuf_bytes` requested.
    pub fn open(iface: &str, rcvbuf_bytes: usize) -> Result<Self, BusError> {
        let (socket, fd_frames) = open_raw(iface)?;
        let configure = |what, result: io::Result<()>| {
            result.map_err(|error| BusError::Configure {
                iface: iface.to_owned(),
                what,
                error,
            })
        };
        configure("error filter", socket.set_error_filter_accept_all())?;
        configure("SO_TIMESTAMPNS", socket.set_recv_timestamp(true))?;
        configure(
            "SO_RXQ_OVFL",
            nixsock::setsockopt(&socket.as_fd(), sockopt::RxqOvfl, &1).map_err(io::Error::from),
        )?;
        let rcvbuf_forced =
            nixsock::setsockopt(&socket.as_fd(), sockopt::RcvBufForce, &rcvbuf_bytes).is_ok();
        if !rcvbuf_forced {
            configure(
                "SO_RCVBUF",
                nixsock::setsockopt(&socket.as_fd(), sockopt::RcvBuf, &rcvbuf_bytes)
                    .map_err(io::Error::from),
            )?;
        }
        let rcvbuf_bytes = nixsock::getsockopt(&socket.as_fd(), sockopt::RcvBuf).unwrap_or(0);
        configure("non-blocking mode", socket.set_nonblocking(true))?;
        let fd = register_with_tokio(socket).map_err(|error| BusError::Open {
            iface: iface.to_owned(),
            error,
        })?;
        Ok(Self {
            iface: iface.to_owned(),
            fd,
            setup: SocketSetup {
                fd_frames,
                rcvbuf_forced,
                rcvbuf_bytes,
            },
            cmsg: nix::cmsg_space!(TimeSpec, u32),
            drop_counter: 0,
        })
    }

    pub fn iface(&self) -> &str {
        &self.iface
    }

    pub fn setup(&self) -> SocketSetup {
        self.setup
    }

    /// Waits for the next frame.
    pub async fn recv(&mut self) -> Result<Received, BusError> {
        loop {
            // ERROR too: when the interface goes down the kernel only sets the
            // socket error (EPOLLERR), which "readable" alone would not wake on.
            let mut guard = self
                .fd
                .ready(Interest::READABLE | Interest::ERROR)
                .await
                .map_err(|error| BusError::Receive {
                    iface: self.iface.clone(),
                    error,
                })?;
            let cmsg = &mut self.cmsg;
            match guard.try_io(|fd| recv_one(fd.get_ref(), cmsg)) {
                Ok(result) => return self.finish_receive(result),
                Err(_would_block) => continue,
            }
        }
    }

    /// The next frame if one is queued, without waiting (for draining the
    /// queue before shutting down).
    pub fn try_recv(&mut self) -> Result<Option<Received>, BusError> {
        match recv_one(self.fd.get_ref(), &mut self.cmsg) {
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
            result => self.finish_receive(result).map(Some),
        }
    }

    fn finish_receive(&mut self, result: io::Result<RawReceive>) -> Result<Received, BusError> {
        let raw = result.map_err(|error| BusError::Receive {
            iface: self.iface.clone(),
            error,
        })?;
        if let Some(counter) = raw.drop_counter {
            self.drop_counter = counter;
        }
        let bytes = raw
            .bytes
            .get(..raw.len)
            .ok_or(ConvertError::UnexpectedLength(raw.len));
        let frame = bytes
            .and_then(from_kernel_bytes)
            .map_err(|error| BusError::Frame {
                iface: self.iface.clone(),
                error,
            })?;
        let (time, time_source) = match raw.time {
            Some(time) => (time, TimeSource::Kernel),
            None => (now(), TimeSource::Fallback),
        };
        Ok(Received {
            time,
            time_source,
            frame,
            drop_counter: self.drop_counter,
        })
    }

    /// Sends a frame; waits while the interface's transmit queue is full.
    pub async fn send(&self, frame: &CanFrame) -> Result<(), BusError> {
        loop {
            match self.send_once(frame).await {
                Err(e) if e.is_tx_queue_full() => tokio::time::sleep(TX_QUEUE_FULL_RETRY).await,
                result => return result,
            }
        }
    }

    /// Sends a frame, waiting only while the socket's own buffer is full; a
    /// full transmit queue comes back as an error ([`BusError::is_tx_queue_full`])
    /// for a caller that retries with its own back-off and counts the retries.
    pub async fn send_once(&self, frame: &CanFrame) -> Result<(), BusError> {
        let frame = to_socketcan(frame).map_err(|error| BusError::Frame {
            iface: self.iface.clone(),
            error,
        })?;
        self.fd
            .async_io(Interest::WRITABLE, |s| s.write_frame(&frame))
            .await
            .map_err(|error| BusError::Send {
                iface: self.iface.clone(),
                error,
            })
    }
}

/// A bound CAN_RAW socket with CAN FD frames enabled if the kernel allows.
fn open_raw(iface: &str) -> Result<(CanFdSocket, bool), BusError> {
    let open_error = |error| BusError::Open {
        iface: iface.to_owned(),
        error,
    };
    match CanFdSocket::open(iface) {
        Ok(socket) => Ok((socket, true)),
        Err(e) if matches!(e.raw_os_error(), Some(libc::ENOPROTOOPT | libc::EINVAL)) => {
            // A kernel without CAN FD: a classical socket, driven through the
            // same type (its reads and writes of classical frames are 16 bytes).
            let classic = socketcan::CanSocket::open(iface).map_err(open_error)?;
            let owned = OwnedFd::from(classic.as_raw_socket().try_clone().map_err(open_error)?);
            Ok((CanFdSocket::from(owned), false))
        }
        Err(e) => Err(open_error(e)),
    }
}

/// Registers the socket with tokio's reactor.
///
/// `AsyncFd::register` is `unsafe` (tokio ≥ 1.52 deprecated the safe `new`,
/// which had the same contract unchecked): the fd must stay open and be the
/// same for the life of the `AsyncFd`. It is: the `CanFdSocket` owns it
/// (a `socket2::Socket`), is moved into the `AsyncFd`, is never swapped out
/// (we never call `get_mut`), and closes it only when the `AsyncFd` drops it.
/// This is the one `unsafe` of the crate (the workspace denies it elsewhere).
#[allow(unsafe_code)]
fn register_with_tokio(socket: CanFdSocket) -> io::Result<AsyncFd<CanFdSocket>> {
    // SAFETY: see above; `socket` owns its fd and the AsyncFd owns `socket`.
    unsafe { AsyncFd::register(socket) }.map_err(|e| e.into_parts().1)
}

/// What one `recvmsg` returned.
struct RawReceive {
    bytes: [u8; CANFD_MTU],
    /// The datagram's real length (may exceed `bytes`).
    len: usize,
    time: Option<Timestamp>,
    drop_counter: Option<u32>,
}

fn recv_one(socket: &CanFdSocket, cmsg: &mut Vec<u8>) -> io::Result<RawReceive> {
    let mut bytes = [0u8; CANFD_MTU];
    let (len, time, drop_counter) = {
        let mut iov = [IoSliceMut::new(&mut bytes)];
        let msg = nixsock::recvmsg::<()>(
            socket.as_raw_fd(),
            &mut iov,
            Some(cmsg.as_mut_slice()),
            // MSG_TRUNC: report the real length, so a longer (CAN XL) frame is
            // an error rather than a truncated FD frame.
            MsgFlags::MSG_TRUNC,
        )?;
        let mut time = None;
        let mut drop_counter = None;
        for message in msg.cmsgs()? {
            match message {
                ControlMessageOwned::ScmTimestampns(ts) => time = Some(timestamp_of(ts)),
                ControlMessageOwned::RxqOvfl(count) => drop_counter = Some(count),
                _ => {}
            }
        }
        (msg.bytes, time, drop_counter)
    };
    Ok(RawReceive {
        bytes,
        len,
        time,
        drop_counter,
    })
}

fn timestamp_of(ts: TimeSpec) -> Timestamp {
    Timestamp::new(ts.tv_sec(), ts.tv_nsec().clamp(0, 999_999_999) as u32)
}

fn now() -> Timestamp {
    let since_epoch = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Timestamp::new(since_epoch.as_secs() as i64, since_epoch.subsec_nanos())
}
