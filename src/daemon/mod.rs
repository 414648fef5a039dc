//! What only the live process needs: the bounded logging queue and its
//! accounting ([`log_queue`]) and the thread that writes it to a file
//! ([`log_writer_thread`]), the thread that saves accepted calibrations to
//! the state file ([`state_writer_thread`]), the log file reopened on SIGHUP ([`log_file`]), one log line per reason per interval
//! ([`rate_limited_log`]), retry delays ([`backoff`]), the frame source and
//! sink the loops are written against ([`frame_io`]), the one interface
//! supervision policy ([`supervision`]), the bus logger behind
//! `ads-gateway log` ([`bus_logger`]) and the gateway behind
//! `ads-gateway run` ([`gateway`], per frame; [`serve`], its loop), both
//! stopped by [`control`] requests (signals), with readiness for systemd
//! ([`sd_notify`]).

pub mod backoff;
pub mod bus_logger;
pub mod control;
pub mod frame_io;
pub mod gateway;
pub mod log_file;
pub mod log_queue;
pub mod log_writer_thread;
pub mod rate_limited_log;
pub mod sd_notify;
pub mod serve;
pub mod state_writer_thread;
pub mod supervision;
