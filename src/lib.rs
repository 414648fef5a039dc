//! ads-gateway: astro-inertial attitude determination on a CAN bus.
//!
//! Layers, from the wire up (see `DESIGN.md` §2 of the project brief):
//! - [`frame`]: plain CAN frame types;
//! - [`candump`]: candump `-l` log reading and writing;
//! - [`bus`]: the SocketCAN layer (thin) and the bus logger;
//! - [`dbc`]: DBC-driven signal encoding and decoding;
//! - [`e2e`]: rolling counter and CRC-8 protection of sensor messages;
//! - [`mapping`]: which DBC message/signal carries which quantity;
//! - [`sensors`]: sensor assembly (E2E supervision, pairing, times of validity);
//! - [`estimator`]: the sans-IO attitude determination and calibration core;
//! - [`output_encoder`]: core outputs to DBC frames;
//! - [`state_file`]: the persisted calibration.

pub mod bus;
pub mod candump;
pub mod config;
pub mod dbc;
pub mod e2e;
pub mod estimator;
pub mod frame;
pub mod mapping;
pub mod output_encoder;
pub mod pipeline;
pub mod sensors;
pub mod state_file;

pub use frame::{CanFrame, CanId, FrameKind, TimedFrame, Timestamp};
