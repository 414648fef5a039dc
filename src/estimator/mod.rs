//! The sans-IO attitude determination and calibration core (Somov et al.).
//!
//! No tokio, no sockets, no clock: every input carries its time of validity on
//! the vehicle time base, and outputs are polled. Live and replay feed the same
//! inputs and therefore get the same outputs, bit for bit.
//!
//! Module map (one concept per file):
//! - [`types`]: inputs and outputs of the core;
//! - [`rotation`]: quaternion / MRP conversions, shadow set;
//! - [`mrp_kinematics`]: σ̇ = F^σ(σ, ω) and its inverse;
//! - [`two_pass_filter`]: cubic least squares on 9-sample windows + C² quintic spline;
//! - [`compensation`]: î = (1 − m̂)(Ŝ^Δ)ᵀ(ĩ − b̂τ);
//! - [`ode45`]: adaptive Dormand–Prince 5(4) with dense output;
//! - [`observer_gains`]: steady-state single-axis Kalman gains (Farrenkopf);
//! - [`observer`]: the discrete nonlinear Luenberger observer;
//! - [`fusion_gate`]: when to fuse a star-tracker measurement, and the mode;
//! - [`estimate_history`]: past estimates, to compare late star-tracker data at their time of validity;
//! - [`output_filter`]: recurrent output filter and decimation to T_p;
//! - [`bias_forecast`]: straight-line least squares over the last 20 s;
//! - [`quest`]: QUEST solution of Wahba's problem;
//! - [`calibration`]: off-line alignment and scale-factor calibration;
//! - [`orbit`]: circular orbit and the orbital frame O;
//! - [`euler312`]: roll/yaw/pitch in sequence 3-1-2;
//! - [`config`]: estimator parameters;
//! - [`core`]: the state machine tying them together.

pub mod attitude;
pub mod calibration;
pub mod config;
pub mod imu;
pub mod machine;
pub mod mekf;
pub mod output;
pub mod types;
