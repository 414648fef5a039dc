//! What only the live process needs: the bounded logging queue and its
//! accounting ([`log_queue`]), one log line per reason per interval
//! ([`rate_limited_log`]), retry delays ([`backoff`]) and the bus logger
//! behind `ads-gateway log` ([`bus_logger`]).

pub mod backoff;
pub mod bus_logger;
pub mod log_queue;
pub mod rate_limited_log;
