//! Bytes on a wire, and nothing about attitude: plain CAN frame types
//! ([`frame`]), the DBC codec ([`dbc`]), end-to-end protection of sensor
//! messages by rolling counter and CRC-8 ([`e2e`]), candump `-l` logs
//! ([`candump`]), Vector ASC and BLF logs ([`logformat`]), length-capped
//! line reading for the text logs ([`capped_line`]) and the thin SocketCAN
//! layer ([`socketcan`]).

pub mod candump;
pub mod capped_line;
pub mod dbc;
pub mod e2e;
pub mod frame;
pub mod logformat;
pub mod socketcan;
