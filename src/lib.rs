//! ads-gateway: astro-inertial attitude determination on a CAN bus.
//!
//! Data flows one way through four layers:
//! - [`can`]: bytes on a wire — frame types, DBC codec, E2E protection,
//!   candump logs, the SocketCAN socket;
//! - [`gateway`]: frames to sensor samples and back — signal mapping, sensor
//!   assembly, output encoding, the pipeline shared by `run` and `replay`,
//!   configuration and the persisted calibration;
//! - [`estimator`]: the sans-IO attitude determination and calibration core
//!   (no clock, no I/O; the paper's algorithms);
//! - [`daemon`]: what only the live process needs — logging queue,
//!   rate-limited log, back-off, the bus logger;
//! - [`units`]: the angle-unit factors used at the edges;
//! - [`capped_file`]: whole-file reads with a size cap, for files users name.

pub mod can;
pub mod capped_file;
pub mod daemon;
pub mod estimator;
pub mod gateway;
pub mod units;

pub use can::frame::{CanFrame, CanId, FrameKind, TimedFrame, Timestamp};
