//! Helpers shared by the tests that run on a real `vcan0`
//! (tests/vcan_*.rs): finding and taking the interface, changing it with
//! `ip link`, the paths of the two binaries, child processes whose stderr a
//! test waits on, and a monitor socket that reads what the bus delivered.
//!
//! Each test binary includes this with `mod common;` and uses only part of
//! it, hence the `dead_code` allowance.
#![allow(dead_code, clippy::unwrap_used)]

pub mod child;
pub mod exe;
pub mod monitor;
pub mod vcan;
