//! The gateway's domain between the wire and the core: which DBC signal
//! carries which quantity ([`mapping`]), sensor assembly from frames to
//! samples ([`sensors`]), core outputs back to frames ([`output_encoder`]),
//! the pipeline that chains them and is shared by `run` and `replay`
//! ([`pipeline`]), the configuration file ([`config`]) and the persisted
//! calibration ([`state_file`]).

pub mod config;
pub mod counts;
pub mod mapping;
pub mod output_encoder;
pub mod pipeline;
pub mod replay_clock;
pub mod sensors;
pub mod state_file;
pub mod supervision;
