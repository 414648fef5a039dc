//! The sans-IO attitude determination and calibration core (Somov et al.,
//! "Signal processing in astroinertial attitude determination system for the
//! space robots").
//!
//! No async runtime, no sockets, no clock: every input carries its time of
//! validity on the vehicle time base, and outputs are polled. Live and replay
//! feed the same inputs and therefore get the same outputs, bit for bit. The
//! entry point is [`machine::Estimator`].
//!
//! Module map (one concept per file): [`types`] (inputs and outputs,
//! conventions), [`config`] (parameters and their ranges), [`imu`]
//! (two-pass filter, compensation, bias forecast), [`attitude`] (rotations,
//! MRP kinematics, ODE45, observer and gains, fusion gate, estimate
//! history), [`output`] (output filter, orbit, roll/yaw/pitch),
//! [`calibration`] (pairs, accumulation, QUEST, acceptance), [`mekf`] (the
//! multiplicative extended Kalman filter, the default `kind = "mekf"`, which
//! scores better than the paper's observer, and the analytic noise floor;
//! `kind = "observer"`, [`config::EstimatorConfig::paper`], is the paper's),
//! [`machine`] (the state machine tying them together).
//!
//! # Paper map
//!
//! | Paper | What | Implemented in |
//! |---|---|---|
//! | §1, σ̇ = F^σ(σ, ω) | MRP kinematics | `attitude/mrp_kinematics.rs`: [`attitude::mrp_kinematics::mrp_rate`] |
//! | §1, ω from σ, σ̇ | inverse kinematics | `attitude/mrp_kinematics.rs`: [`attitude::mrp_kinematics::body_rate_from_mrp_rate`] |
//! | §1, σ = λ/(1+λ0), λ = 2σ/(1+σ²) | Λ ⇔ σ | `attitude/rotation.rs`: [`attitude::rotation::mrp_from_quaternion`], [`attitude::rotation::quaternion_from_mrp`] |
//! | §2, eq. (1) | sensor model ω_m^g = (1 + m)S^Δ(ω + b^g) | `imu/compensation.rs`: [`imu::compensation::Compensation`] (its inverse) |
//! | §3, Fig. 3 | cubic least squares on 9-sample windows | `imu/two_pass_filter.rs`: [`imu::two_pass_filter::CubicWindowFit::fit`] |
//! | §3, Fig. 3 | C² quintic spline between window centres | `imu/two_pass_filter.rs`: [`imu::two_pass_filter::QuinticSegment::hermite`], [`imu::two_pass_filter::TwoPassFilter::push`] |
//! | §3, î = (1 − m̂)(Ŝ^Δ)ᵀ(ĩ − b̂τ) | compensation | `imu/compensation.rs`: [`imu::compensation::Compensation::apply`] |
//! | §3, ODE45 of σ̇ on T_k | adaptive Dormand–Prince 5(4), dense output | `attitude/ode45.rs`: [`attitude::ode45::integrate`]; driven by `machine/interval.rs` (`Estimator::integrate_interval`) |
//! | §3, Q_k = Λ̃^a_m ∘ Λ̂_k, Λ̂_k+1 = R̂_k ∘ ΔP_k, b̂_k+1 = b̂_k + 4g2σ^q | Luenberger observer | `attitude/observer.rs`: [`attitude::observer::correction`], [`attitude::observer::corrected_front`]; driven by `machine/star_fusion.rs` (`Estimator::fuse_star`) |
//! | §3, g1, g2 "by analytic relations" | steady-state / covariance gains | `attitude/observer_gains.rs`: [`attitude::observer_gains::SteadyStateGains::new`], [`attitude::observer_gains::SingleAxisCovariance::update`] |
//! | §3, initial condition from the AS at t_0 | initialisation | `machine/star_fusion.rs` (`Estimator::initialise_from`) |
//! | §3 end, Fig. 4 | output filter, decimation to T_p | `output/output_filter.rs`: [`output::output_filter::OutputFilter::push`] |
//! | §3 end, ω ≥ 1 deg/s | astro-correction disabled | `attitude/fusion_gate.rs`: [`attitude::fusion_gate::StarChecks::rate_check`], [`attitude::fusion_gate::ManeuverDetector`] |
//! | §3 end, §5: 20-s forecast of b̂ | bias forecast | `imu/bias_forecast.rs`: [`imu::bias_forecast::BiasForecaster::fit`], [`imu::bias_forecast::BiasLine::at`] |
//! | §4, ω̂^g_l, ω̂^a_l | rate pairs | `calibration/pair_builder.rs`: [`calibration::RatePairBuilder::push_star`] |
//! | §4, QUEST on unit vectors → Ŝ^Δ | Wahba's problem | `calibration/quest.rs`: [`calibration::quest::AttitudeProfile::solve`] |
//! | §4, m_l → least squares → m̂ | scale factor | `calibration/accumulator.rs`: [`calibration::CalibrationAccumulator::add`], [`calibration::CalibrationAccumulator::solve`] |
//! | §4 (replaced by default) | calibration filter: MEKF augmented with Δ, m (or the full gyro matrix), no holds | `calibration/augmented_filter.rs`: [`calibration::augmented_filter::CalibrationFilter`]; `calibration/gyro_model.rs`; acceptance `calibration/filter_acceptance.rs`; driven by `machine/calibration_filter_driver.rs` |
//! | §4, m̂ "applied … until the next calibration" | applying a calibration | `machine/calibration_driver.rs`: [`machine::Estimator::apply_calibration`] |
//! | §2, roll φ1, yaw φ2, pitch φ3 in sequence 312 | attitude to the ORF | `output/euler312.rs`: [`output::euler312::roll_yaw_pitch_orbital`]; `output/orbit.rs`: [`output::orbit::CircularOrbit::q_inertial_to_orbital`] |
//! | §5, Figs. 6–9 | simulation results | `tests/estimator_sim.rs`, `scripts/paper-figures` |
//!
//! # Deliberate departures from the paper
//!
//! | Departure | Reason | Where |
//! |---|---|---|
//! | Calibration by default with an MEKF augmented with the calibration states (Pittelkau 2001), fed with the raw increments and every star-tracker attitude, instead of the paper's off-line QUEST on rate pairs (`calibration.method = "quest"` restores it) | it estimates the bias jointly, so no inertial hold is needed, and uses the whole attitude history: 0.03–0.04″ and ≤ 0.00002 % on the paper scenario against 0.4–2″ (`cargo test -p ads-gateway --test estimator_calibration_filter -- --nocapture`) | [`calibration::augmented_filter`] |
//! | A new calibration is accepted whenever its worst σ improved by `calibration.filter_improvement_factor` or it differs from the one in use by more than the 99.9 % χ² point (filter method); with a calibration random walk σ_c (`calibration.filter_parameter_random_walk_arcsec_per_sqrt_s`, default 0) the one in use ages by σ_c²·(t − t₀) in both tests | the paper applies one calibration "until the next"; this says when the next one is worth it, and keeps a drifting Δ tracked (thermal-alignment.toml: in-use RMS ≤ 0.52″ against ≤ 1.26″ constant, `scripts/calibration-figures`) | [`calibration::filter_acceptance`] |
//! | Optional full 9-parameter gyro matrix (`calibration.gyro_model = "full"`) | real triads have per-axis scale factors and non-orthogonality the paper's (1 + m)S^Δ cannot represent | [`calibration::gyro_model`], [`imu::compensation::Compensation::gyro_matrix`] |
//! | Scale compensation 1/(1 + m̂) instead of (1 − m̂) (config `compensation.scale_model = "paper_first_order"` restores the paper's) | (1 − m)(1 + m) = 1 − m² leaves 2.5e-5 at m = 0.005, as large as the scale target | [`imu::compensation::ScaleModel`] |
//! | m_l = \|ω̂^g_l\|/\|ω̂^a_l\| − 1 instead of the paper's 1 − ω̂^g_l/ω̂^a_l | under the paper's own model ω̂^g/ω̂^a = 1 + m, so its expression estimates −m | [`calibration`] module doc, [`calibration::CalibrationAccumulator::add`] |
//! | A coning correction δβ = β_raw − β̂ added at the end of every interval (not in the paper) | the cubic fit smooths vibration above a few Hz, and with it the rectified coning rotation: at 10 Hz, 0.01° coning the spline alone drifts 8.5″ about the cone axis in 300 s, with the correction 0.15″ (`tests/coning_drift.rs`) | [`imu::coning`], `machine/interval.rs` |
//! | The observer rotates the estimate *toward* the measurement, ΔP = Q(e^q, −g1·φ) | with Q_k = Λ̃^a_m ∘ Λ̂_k as written, +g1·φ would move the estimate away; unit tests pin the sign | [`attitude::observer`] |
//! | Calibration rates over 10-s baselines between star-tracker measurements instead of 1-s (T_p) differences | a 1-s difference has √2·0.33″/s noise, 10× the direction noise of a 10-s baseline; T_p samples in between carry no new star-tracker information | [`calibration`] module doc, [`calibration::PairBuilderConfig`] |
//! | Output filter: linear-phase triangular FIR on MRP mismatches around a rate-propagated reference, instead of a recurrent filter on σ | exactly known delay at every frequency, no lag or curvature bias on a rotating body (a plain filter on σ is 4.7″ off at 1 deg/s²) | [`output::output_filter`] |
//! | The 20-s bias forecast is a straight line fitted to the history of b̂ (one per T_o while astro-corrected and quiet), not to ω̂^g/ω̂^a | b̂ is the quantity forecast; the rate pairs are not available in flight at T_o (the calibration's 10-s baselines give two per 20-s window). Measured: through a 40-s maneuver with a 2e-3″/s² bias ramp b̂ follows the ramp at 0.85–1.18× its slope (`cargo test -p ads-gateway --test estimator_bias_forecast -- --nocapture`); against the paper's version on the same data (the line through b_l = ω̂^g_l − ω̂^a_l, ω̂^a from consecutive star-tracker attitudes 1 s apart, last 20 s), the attitude drift the bias error makes over a 40-s maneuver is 1.22–2.50″ per axis with ours and 0.28–14.52″ with the paper's, seeds 1–3 (`cargo test -p ads-gateway --test bias_forecast_paper -- --nocapture`) | [`imu::bias_forecast`] |
//! | After an IMU outage that restarted the chain, the 20-s forecast window reaches back over the outage until the estimates from before it age out | a restart keeps b̂ (it does not change in a few seconds), so the estimates before the outage are as good as they were; a window cut by the outage fitted the slope of a maneuver soon after it to the re-convergence transient alone. Measured (`scripts/fault-figures sim/scenarios/faults/bus-silence-5s.toml`): a slew 18 s after a 5-s bus silence leaves a worst \|δφ\| after the fault of 2.36″, 1.86″, 2.03″ on seeds 1–3 instead of 3.74″, 2.42″, 2.61″, and re-converges within the 10-s bar on all three (seeds 1 and 3: 39 s before) | [`imu::bias_forecast::BiasForecaster::extend_over_gap`] |
//! | A star-tracker dropout in a quiet phase (stale beyond `star_tracker.timeout_s`, not the wait for the first fix after a maneuver) does not count toward the 20-s forecast window either; the slope needs 10 s of estimates after the latest gap in the window, the mean of the whole window until then | b̂ is frozen during a dropout, so the estimates before it are as good as they were; a line through both sides of the gap reads the offset between them (the re-convergence after the dropout) as a drift. Measured (`scripts/fault-figures sim/scenarios/faults/star-dropout-20s.toml`): the slew 7.5 s after a 20-s dropout leaves a worst \|δφ\| after the fault of 1.31″ on seed 2 (2.92″ with the window cut by the dropout, 4.47″ with a line across it) and re-converges in 0.4 s on seeds 1–3 (seed 2: 29.3 s before) | [`imu::bias_forecast::BiasForecaster::fit`] |
//! | Beyond the paper: a current-time output carried from the integration front to the newest IMU sample, beside the delayed one; the correction passed on with τ = T_p as a decaying offset (PX4 EKF2's output predictor feeds it back instead) | the delayed output is 156.25 ms old; its astro RMS costs 0.7 % at most (`cargo test -p ads-gateway --test estimator_current_output -- --nocapture`) | [`output::output_predictor`] |
//! | Gains g1, g2 from the single-axis Kalman relations: Farrenkopf's steady state, or (default, `observer.gain_schedule = "covariance"`) the propagated single-axis covariance that converges to it | the paper's "analytic relations" (Somov & Butyrin 2016) are not given; these are the optimal gains of the same gyro/star-tracker model | [`attitude::observer_gains`] |
//! | Beyond the paper: per-axis attitude and bias σ out. The observer's is the error covariance of the filter as it runs (propagated with the gyro's own bias random walk `compensation.error_bias_random_walk_*`, updated in Joseph form with the gains it used, plus its steady lag behind a bias ramp), not its gains' design covariance; the residual calibration error enters per axis from the calibration's own σ; the bias forecast's slope error is charged while b̂ follows it | the design covariance (σ_u 1e-3, calibration σ × 3 on every axis) over-states the errors (NEES 0.5–2.4 where 3 is consistent); measured per phase by `scripts/paper-figures` | [`attitude::observer_error_covariance`], [`imu::turn_error`] |
//! | Late star-tracker measurements are compared with the stored estimate at their own time of validity and the correction transported to the front | measurements arrive at arbitrary times of validity, not on the T_o grid | [`attitude::estimate_history`], `machine/star_fusion.rs` |
//! | Up to three star-tracker heads, each with a mounting q_BS and noise σ_c across / σ_b about its boresight, instead of one isotropic tracker with S = B (`star_tracker.heads`; empty = the paper's) | real trackers are 6–10× worse about the boresight, spacecraft carry two or three heads; the MEKF takes R = C diag(σ_c², σ_c², σ_b²) Cᵀ, the observer one single-axis covariance per body axis with (R_B)_ii (cross-axis terms of R_B dropped); QUEST calibration pairs from head 1 only; the calibration filter fuses every head with its own R_B | [`attitude::star_head`], `machine/star_fusion.rs`, [`calibration::head_alignment`] |
//! | Head 1 defines the body frame; each further head's mounting error ε_k relative to its configured mounting (3 states per head in the calibration filter, H = [I 0 0 … I …]) is estimated and reported with the calibration (state file, `replay --save-state`, the `ADS_Calibration_HeadKMounting` frames) and, while that calibration is in use, taken off the head's measurements by the observer and the MEKF (`calibration.apply_head_mounting`) | the paper's single tracker defines B, so it has nothing to align; a spacecraft's heads are mounted to arcseconds but not known to them | [`calibration::head_alignment`], [`attitude::mounting_correction`] |
//!
//! # Faults: what is rejected, bridged, re-initialised
//!
//! | Fault | Rejected / bridged | Mode | Re-initialises | Counters, flags |
//! |---|---|---|---|---|
//! | IMU sample non-finite, duplicate or older sequence number | rejected | unchanged | no | `imu_rejected_invalid`, `imu_rejected_sequence` |
//! | IMU sample failed / saturated | treated as missing | unchanged | no | `imu_rejected_status` |
//! | IMU gap ≤ `imu.max_bridged_gap_samples` (default 16 samples, 125 ms) | bridged with the last fitted rate and acceleration | unchanged | no | `imu_bridged_samples`; `IMU_GAP`, `OUTPUT_EXTRAPOLATED` |
//! | half an IMU sample (`ImuSample::missing`: the XY or the Z frame lost) | the axes that arrived are used, the others filled from the last fitted rate and acceleration; no gap | unchanged | no | `imu_half_samples`; `IMU_GAP`, `OUTPUT_EXTRAPOLATED` |
//! | longer IMU gap, time of validity off its sequence number, ODE45 failure | chain restarts | `Degraded` until the next usable star | from the next usable star (b̂ and the calibration kept; after a gap the bias covariance is aged over it by the process model) | `imu_restarts`, `imu_time_jumps`, `ode_failures`; `IMU_GAP` |
//! | vehicle clock step (back, or forward beyond `star_tracker.max_age_s`); through the gateway only right after an IMU restart, since it absorbs a step over contiguous samples (`gateway::sensors::core_time`) | as a time jump, and every stored time is forgotten | `Degraded` until the next star | from the next star on the new time base; b̂ and its covariance are kept, so the outputs after it are as converged as the bias was | `clock_steps` |
//! | star-tracker clock step of its own (the tracker's times off its cadence and off the IMU's time base) | nothing here: the gateway's sensor assembly resyncs the tracker's times onto the IMU's (`gateway::sensors::star_clock`) | unchanged | no | the gateway's `star_clock_step` |
//! | star invalid, too few stars, non-finite, stale, queue overflow | rejected | `InertialOnly` once the last fused star is older than `star_tracker.timeout_s` | no | `star_rejected_*`; `ST_REJECTED`, `ST_STALE` |
//! | star during a maneuver (\|ω\| ≥ `gating.maneuver_rate_deg_per_s`) | not fused (b̂ follows the 20-s forecast); still used for calibration pairs | `InertialOnly` | no | `star_gated_maneuver`; `MANEUVER_GATING` |
//! | star outlier: innovation \|φ\| beyond max(k·σ_i, floor), σ_i the per-axis innovation σ of the observer covariance — a χ² gate with 3 degrees of freedom, χ² = \|φ\|²/σ_i² ≤ k² (k = `star_tracker.innovation_gate_sigma`) | kept out of the observer and of the calibration pairs | unchanged | no | `star_outliers_rejected`; `ST_REJECTED`; two in a row set `ESTIMATE_UNCONVERGED` |
//! | `star_tracker.reinitialise_after_rejections` gate rejections in a row that lie on one straight line of innovations (residuals within the gate floor): the estimate, not the tracker, is wrong | — | unchanged | attitude from the newest; bias re-estimated from the drift of the innovations, its σ (the fit's) put into the covariance; inconsistent sets slide on (oldest dropped) | `star_reinitialisations`; `ESTIMATE_UNCONVERGED` until the bias σ is back under its threshold |
//! | error not bounded yet: before the first fixes (prior bias σ), after a re-initialisation, after a slew with an uncalibrated IMU (the residual scale/misalignment moves the apparent bias), long inertial propagation | — | unchanged | — | `ESTIMATE_UNCONVERGED` while the filter's per-axis bias σ > `health.max_bias_sigma_arcsec_per_s` or attitude σ > `health.max_attitude_sigma_arcsec` ([`machine::Estimator::converged`]) |
//! | a configuration value out of its range | the estimator is not built | — | — | [`config::ConfigError`] names the key |
//!
#![warn(missing_docs)]

pub mod attitude;
pub mod calibration;
pub mod config;
pub mod imu;
pub mod machine;
pub mod mekf;
pub mod output;
pub mod types;
