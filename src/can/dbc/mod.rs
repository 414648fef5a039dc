//! DBC-driven encoding and decoding of CAN frames: the DBC codec of the
//! [`crate::can`] layer (bytes on a wire, nothing about attitude).
//!
//! A [`Database`] is loaded from DBC text through `can-dbc` and validated;
//! it then decodes frames into physical signal values and encodes named
//! values into frames. Supported: Intel and Motorola bit order (Motorola
//! with the DBC start-bit convention, as cantools), signed/unsigned integers
//! of 1..=64 bits, IEEE float32/float64 (`SIG_VALTYPE_`), scale and offset,
//! `[min|max]` checks on encode, value tables (`VAL_`), simple multiplexing
//! (`M` / `mNN`), standard and extended ids, classical and CAN FD sizes up
//! to 64 bytes. Every failure is a typed error ([`DbcError`],
//! [`DecodeError`], [`EncodeError`]); decoding never panics on any frame.
//!
//! Hot paths resolve a `&Signal` once and call [`Signal::decode`] /
//! [`Signal::encode`], which do not allocate.

mod bits;
mod database;
mod error;
mod message;
mod signal;

pub use bits::{low_bits_mask, BitLayout, ByteOrder, MAX_PAYLOAD_BITS};
pub use database::{Database, ADS_DBC};
pub use error::{DbcError, DecodeError, EncodeError};
pub use message::{DecodedMessage, Message};
pub use signal::{MuxRole, Signal, ValueType};
