//! Attitude propagation and correction: rotations and MRPs ([`rotation`]),
//! MRP kinematics ([`mrp_kinematics`]), the ODE45 integrator ([`ode45`]),
//! the Luenberger observer ([`observer`]) and its gains
//! ([`observer_gains`]), when to fuse a star-tracker measurement
//! ([`fusion_gate`]), past estimates for late measurements
//! ([`estimate_history`]), each star-tracker head's mounting and noise
//! ([`star_head`]) and the heads' estimated mounting corrections in use
//! ([`mounting_correction`]).

pub mod estimate_history;
pub mod fusion_gate;
pub mod mounting_correction;
pub mod mrp_kinematics;
pub mod observer;
pub mod observer_error_covariance;
pub mod observer_gains;
pub mod ode45;
pub mod rotation;
pub mod star_head;
