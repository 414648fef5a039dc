//! From CAN frames to sensor samples: DBC mapping, E2E supervision, frame
//! pairing and times of validity. See [`assembler`].

pub mod assembler;
pub mod core_time;
pub mod imu_reorder;
pub mod ready_queue;
pub mod reject;
pub mod sequence_tracker;
pub mod star_clock;
pub mod units;
pub mod vehicle_clock;

pub use assembler::{AssemblyCounters, AssemblyEvent, SensorAssembler, SensorEvent};
pub use reject::{RejectDetail, RejectReason, SensorError, SensorInput};
