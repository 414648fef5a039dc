//! The SocketCAN layer (DESIGN.md §2, top): a thin tokio socket that turns
//! kernel frames into our [`CanFrame`](crate::CanFrame)s with kernel receive
//! timestamps and drop counts ([`socket`], [`convert`]), and the bus logger
//! that writes everything seen on an interface to a candump log ([`logger`]).

pub mod convert;
pub mod logger;
pub mod socket;

pub use socket::{BusError, BusSocket, Received, SocketSetup, TimeSource, DEFAULT_RCVBUF_BYTES};
