//! IMU increments to compensated angular rate: the two-pass filter
//! ([`two_pass_filter`]), compensation of bias, scale and misalignment
//! ([`compensation`]), the coning correction of each interval ([`coning`])
//! and the bias forecast used during maneuvers
//! ([`bias_forecast`]).

pub mod bias_forecast;
pub mod compensation;
pub mod coning;
pub mod two_pass_filter;
