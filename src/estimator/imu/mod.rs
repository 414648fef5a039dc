//! IMU increments to compensated angular rate: the two-pass filter
//! ([`two_pass_filter`]), compensation of bias, scale and misalignment
//! ([`compensation`]) and the per-axis model of its residual error
//! ([`turn_error`]), the coning correction of each interval ([`coning`])
//! and the bias forecast used during maneuvers
//! ([`bias_forecast`]).

pub mod bias_forecast;
pub mod compensation;
pub mod coning;
pub mod turn_error;
pub mod two_pass_filter;
