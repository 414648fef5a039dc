//! What leaves the core: the output filter and decimation to T_p
//! ([`output_filter`]), the attitude variance behind each output
//! ([`output_covariance`]), the orbital frame ([`orbit`]) and roll/yaw/pitch
//! in sequence 3-1-2 ([`euler312`]); the current-time output carried to the
//! newest IMU sample beside the delayed one ([`output_predictor`]).

pub mod euler312;
pub mod orbit;
pub mod output_covariance;
pub mod output_filter;
pub mod output_predictor;
