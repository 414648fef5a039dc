//! Bytes on a wire, and nothing about attitude: plain CAN frame types
//! ([`frame`]), the DBC codec ([`dbc`]), end-to-end protection of sensor
//! messages by rolling counter and CRC-8 ([`e2e`]), candump `-l` logs
//! ([`candump`]) and the thin SocketCAN layer ([`socketcan`]).

pub mod candump;
pub mod dbc;
pub mod e2e;
pub mod frame;
pub mod logformat;
pub mod socketcan;
