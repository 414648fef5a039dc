//! The SocketCAN layer, kept thin: a tokio socket that turns kernel frames
//! into our [`CanFrame`](crate::CanFrame)s with kernel receive timestamps and
//! drop counts ([`socket`]), and the conversion between kernel and plain frames
//! ([`convert`]). What the live process builds on top of it (the bus logger,
//! interface supervision) lives in [`crate::daemon`].

pub mod convert;
pub mod socket;

pub use socket::{BusError, BusSocket, Received, SocketSetup, TimeSource, DEFAULT_RCVBUF_BYTES};
