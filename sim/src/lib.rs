//! ads-sim: truth simulator, sensor emulator and scorer for ads-gateway.
//!
//! The simulator is the judge of the estimator, so it is built to be more
//! exact than anything it judges: the truth attitude, rate and angular
//! acceleration are closed-form ([`trajectory`]), the gyro increments are
//! quadratures of the measured rate to machine precision ([`imu_model`]),
//! and the scorer recomputes the analytic truth at every output's time of
//! validity instead of interpolating tables ([`score`]).
//!
//! Module map (one concept per file):
//! - [`scenario`]: the TOML scenario files;
//! - [`rate_profile`]: C² scalar rate profiles (smoothstep splines);
//! - [`trajectory`]: the truth Λ(t), ω(t), ε(t) from segments;
//! - [`quadrature`]: Gauss–Legendre rules;
//! - [`bias_model`]: the gyro bias b^g(t) and its exact integral;
//! - [`imu_model`]: the paper's eq. (1) measured increments, noise, quantisation;
//! - [`star_tracker_model`]: star-tracker times of validity, noise, lock;
//! - [`orbit`]: the circular orbit and the orbital frame O (roll/yaw/pitch 312);
//! - [`simulation`]: the full truth of one run (scenario + seed);
//! - [`frames`]: sensor frames through the DBC codec with E2E protection;
//! - [`bus_schedule`]: bus arrival times of the sensor frames;
//! - [`sensor_stream`]: the run's sensor frames in bus order (lazy);
//! - [`output_frames`]: the gateway's ADS_* output groups (decode, and encode for tests);
//! - [`generate`]: `ads-sim generate` (sensors.log + truth files);
//! - [`truth_files`]: truth.csv and truth.json;
//! - [`emulate`]: `ads-sim emulate`, real-time playback onto SocketCAN;
//! - [`faults`]: injected sensor and bus faults (`[faults]`);
//! - [`fault_recovery`]: per-fault worst error and re-convergence time against the clean run;
//! - [`input_coverage`]: where the inputs on the bus allowed no estimate, and the outputs kept;
//! - [`status_cadence`]: the longest time without an ADS_Status frame;
//! - [`clock_map`]: vehicle clock steps undone for scoring;
//! - [`true_calibration`]: `ads-sim true-calibration`, a state file with the true calibration;
//! - [`state_score`]: `ads-sim score-state`, a state file's calibration against the truth (the full model's nine parameters);
//! - [`error_series`]: the per-output error time series (`score --series`);
//! - [`bound`]: `ads-sim bound`, the Cramér–Rao bound of the gyro calibration;
//! - [`score`]: `ads-sim score`, comparing outputs with truth;
//! - [`calibration_score`]: each accepted calibration against the truth at its time;

//! - [`score_current`]: the current-time output's part of the score;
//! - [`report`]: `ads-sim report`, the score plus PNG figures like the paper's Figs. 6–9;
//! - [`truth_outputs`]: the truth encoded as output frames (a perfect estimator, for checks);
//! - [`units`], [`error`].

pub mod bias_model;
pub mod bound;
pub mod bus_schedule;
pub mod calibration_score;

pub mod clock_map;
pub mod emulate;
pub mod error;
pub mod error_series;
pub mod fault_recovery;
pub mod faults;
pub mod frames;
pub mod generate;
pub mod imu_model;
pub mod input_coverage;
pub mod nees;
pub mod orbit;
pub mod output_frames;
pub mod quadrature;
pub mod rate_profile;
pub mod report;
pub mod scenario;
pub mod score;
pub mod score_current;

pub mod sensor_stream;
pub mod simulation;
pub mod star_tracker_model;
pub mod state_score;
pub mod status_cadence;
pub mod trajectory;
pub mod true_calibration;
pub mod truth_files;
pub mod truth_outputs;
pub mod units;

pub use error::SimError;
