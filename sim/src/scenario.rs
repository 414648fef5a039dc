//! Scenario files: what the simulated vehicle does and how its sensors err.
//!
//! A scenario is a TOML file (see `sim/scenarios/README.md` for every field,
//! and `paper.toml` for a commented example). Unknown fields are rejected
//! (`deny_unknown_fields`), and every error names the file and the field.
//! Values are in engineering units at this edge (deg, arcsec, km, s); the rest
//! of the simulator converts them to SI once, here or in the model builders.
//!
//! The IMU error model is the paper's eq. (1):
//! i^ω_m,s = Int(t_s, T_q, ω^g_m) + δ^n_s, ω^g_m = (1 + m)·S^Δ·(ω + b^g),
//! with S^Δ the exact rotation whose rotation vector is Δ (≈ I + [Δ×]).
//! The star tracker measures Λ^a_m = Λ ∘ Λ^n with Λ^n = exp(n/2), n ~ N(0, σ²I).

use std::path::{Path, PathBuf};

use ads_gateway::capped_file::{read_capped_to_string, TEXT_FILE_CAP_BYTES};
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::faults::FaultsConfig;
use crate::units::{US_PER_S, VEHICLE_COUNTER_MODULUS_US};

/// A whole scenario, as written in the TOML file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, copied into truth.json and score reports.
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Length of the run (s).
    pub duration_s: f64,
    /// Default random seed (the command line's `--seed` overrides it).
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default)]
    pub time: TimeBaseConfig,
    #[serde(default)]
    pub imu: ImuConfig,
    #[serde(default)]
    pub star_tracker: StarTrackerConfig,
    #[serde(default)]
    pub orbit: OrbitConfig,
    /// Attitude at the run start, scalar first, inertial → body.
    #[serde(default = "identity_quaternion")]
    pub initial_q_inertial_to_body: [f64; 4],
    /// Attitude at the run start relative to the orbital frame O (scalar
    /// first, O → body): Λ(0) = Λ_O(0) ∘ this. Replaces
    /// `initial_q_inertial_to_body` (which must then stay the identity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_q_orbital_to_body: Option<[f64; 4]>,
    /// The maneuver plan, executed in order.
    #[serde(rename = "segment", default)]
    pub segments: Vec<SegmentConfig>,
    /// Injected sensor and bus faults ([`crate::faults`]); none by default.
    #[serde(default, skip_serializing_if = "FaultsConfig::is_empty")]
    pub faults: FaultsConfig,
}

fn default_seed() -> u64 {
    1
}

fn identity_quaternion() -> [f64; 4] {
    [1.0, 0.0, 0.0, 0.0]
}

/// The vehicle time base and how bus arrival times are stamped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimeBaseConfig {
    /// Vehicle time at the run start (s). A whole number of µs below 2³² µs
    /// (4294.967296 s); start near the top to make the 32-bit µs counter wrap.
    pub vehicle_start_s: f64,
    /// Unix time (s) of vehicle time 0: log timestamps are this epoch +
    /// vehicle time + the sensor's latency.
    pub bus_epoch_unix_s: u64,
    /// Time one classical frame occupies the bus (µs); frames of a group
    /// are sent back to back at this spacing (130 µs ≈ 1 Mbit/s).
    pub frame_spacing_us: u64,
}

impl Default for TimeBaseConfig {
    fn default() -> Self {
        Self {
            vehicle_start_s: 1000.0,
            bus_epoch_unix_s: 1_700_000_000,
            frame_spacing_us: 130,
        }
    }
}

/// The integrating gyro unit (basis G).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuConfig {
    /// Increment period T_q (s).
    pub period_s: f64,
    /// Delay from the end of an increment's interval to its first frame on the bus (s).
    pub latency_s: f64,
    /// IMU_SampleIndex of the first sample (the 16-bit index wraps).
    pub first_sample_index: u16,
    /// An IMU_Time frame follows every this many samples (its sample's ToV
    /// must be a whole µs, and at least one per second is required).
    pub time_message_every: u32,
    /// White noise on each increment, σ per axis per sample (arcsec).
    pub noise_arcsec: f64,
    /// Scale-factor variation m (measured = (1 + m)·…).
    pub scale_error: f64,
    /// Misalignment Δ of G with respect to the body/tracker basis, as a rotation vector (arcsec).
    pub misalignment_arcsec: [f64; 3],
    /// Per-axis scale-factor errors [sx, sy, sz] of the triad: D = diag(…),
    /// on top of m (the full model M = (I + D + L)·(1 + m)·S^Δ).
    pub scale_error_per_axis: [f64; 3],
    /// Non-orthogonality [a, b, c] of the triad (arcsec): L = [[0,0,0],[a,0,0],[b,c,0]]
    /// (a: y axis toward x, b: z toward x, c: z toward y).
    pub nonorthogonality_arcsec: [f64; 3],
    /// A slow (thermal) sinusoidal change of Δ over the run.
    pub misalignment_drift: MisalignmentDriftConfig,
    /// Quantise increments to the DBC resolution, carrying the remainder to
    /// the next sample (an integrating gyro does not lose angle to rounding).
    pub quantize: bool,
    pub bias: BiasConfig,
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            period_s: 1.0 / 128.0,
            latency_s: 0.001,
            first_sample_index: 0,
            time_message_every: 16,
            noise_arcsec: 0.001,
            scale_error: 0.0,
            misalignment_arcsec: [0.0; 3],
            scale_error_per_axis: [0.0; 3],
            nonorthogonality_arcsec: [0.0; 3],
            misalignment_drift: MisalignmentDriftConfig::default(),
            quantize: true,
            bias: BiasConfig::default(),
        }
    }
}

/// Thermal drift of the misalignment: Δ(t) = Δ + A·sin(2π t / P + φ) per
/// axis (run time t), like the bias sinusoid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MisalignmentDriftConfig {
    /// Amplitude A per axis (arcsec); zero (the default) means no drift.
    pub amplitude_arcsec: [f64; 3],
    /// Period P (s), common to all axes; the default is the paper's orbit (700 km).
    pub period_s: f64,
    /// Phase φ per axis at run time 0 (deg).
    pub phase_deg: [f64; 3],
}

impl Default for MisalignmentDriftConfig {
    fn default() -> Self {
        Self {
            amplitude_arcsec: [0.0; 3],
            period_s: 5926.0,
            phase_deg: [0.0; 3],
        }
    }
}

impl MisalignmentDriftConfig {
    /// Does Δ change at all?
    pub fn is_active(&self) -> bool {
        self.amplitude_arcsec.iter().any(|a| *a != 0.0)
    }
}

/// Gyro bias b^g(t) (body basis, added to ω before S^Δ):
/// constant + random walk + a slow sinusoid, per axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BiasConfig {
    /// Constant part (arcsec/s).
    pub constant_arcsec_s: [f64; 3],
    /// Rate random-walk density σ_u (arcsec/s per √s): the bias changes by
    /// N(0, σ_u²·Δt) over Δt. Realised as knots joined by straight lines.
    pub random_walk_arcsec_s_per_sqrt_s: f64,
    /// Spacing of the random-walk knots (s).
    pub random_walk_knot_s: f64,
    /// Sinusoid amplitude per axis (arcsec/s).
    pub sinusoid_amplitude_arcsec_s: [f64; 3],
    /// Sinusoid period (s), common to all axes.
    pub sinusoid_period_s: f64,
    /// Sinusoid phase per axis at run time 0 (deg).
    pub sinusoid_phase_deg: [f64; 3],
}

impl Default for BiasConfig {
    fn default() -> Self {
        Self {
            constant_arcsec_s: [0.0; 3],
            random_walk_arcsec_s_per_sqrt_s: 0.0,
            random_walk_knot_s: 1.0,
            sinusoid_amplitude_arcsec_s: [0.0; 3],
            sinusoid_period_s: 3600.0,
            sinusoid_phase_deg: [0.0; 3],
        }
    }
}

/// The star tracker (basis A = S = B).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StarTrackerConfig {
    /// Measurement period (s).
    pub period_s: f64,
    /// Run time of the first measurement's time of validity (s); choose it
    /// off the IMU grid (real trackers are not synchronised to the IMU).
    pub first_tov_s: f64,
    /// Each time of validity is moved by a uniform random amount in ±jitter (s).
    pub jitter_s: f64,
    /// Time from validity to the first frame on the bus (s).
    pub latency_s: f64,
    /// Noise σ per axis per measurement (arcsec): Λ_m = Λ ∘ exp(n/2).
    pub noise_arcsec: f64,
    /// Above this |ω| the tracker loses lock and reports ST_Valid = 0 (deg/s).
    pub max_rate_deg_s: f64,
    /// Number of stars reported when valid: uniform in [min, max].
    pub num_stars: [u8; 2],
    /// The heads, head 1 first (at most [`limits::MAX_STAR_HEADS`]); empty:
    /// one head mounted with the identity, σ = `noise_arcsec` on every axis
    /// (the paper's tracker). The period, jitter, latency, lock rate and star
    /// count above are shared; `[faults]` act on head 1 only. Left out of
    /// truth.json when empty, which keeps the paper scenario's files as they were.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub heads: Vec<StarHeadConfig>,
}

/// One star-tracker head: Λ^S_m = Λ ∘ q_BS ∘ exp(n/2), n ~ N(0,
/// diag(σ_c², σ_c², σ_b²)) in the sensor basis, boresight = sensor z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StarHeadConfig {
    /// Body → sensor quaternion, scalar first (v_B = q ⊗ v_S ⊗ q̃).
    pub q_body_to_sensor: [f64; 4],
    /// σ about each cross-boresight axis (arcsec).
    pub cross_boresight_noise_arcsec: f64,
    /// σ about the boresight (arcsec).
    pub boresight_noise_arcsec: f64,
    /// Run time of this head's first time of validity (s); default
    /// `star_tracker.first_tov_s`.
    #[serde(default)]
    pub first_tov_s: Option<f64>,
    /// Run-time windows [start_s, end_s] in which this head has no lock
    /// (ST_Valid = 0), e.g. the Sun or the Earth in its field of view.
    #[serde(default)]
    pub lock_loss: Vec<[f64; 2]>,
}

impl Default for StarTrackerConfig {
    fn default() -> Self {
        Self {
            period_s: 1.0,
            first_tov_s: 0.3,
            jitter_s: 0.002,
            latency_s: 0.05,
            noise_arcsec: 0.33,
            max_rate_deg_s: 2.0,
            num_stars: [8, 14],
            heads: Vec::new(),
        }
    }
}

/// A circular orbit, for the orbital frame O (truth roll/yaw/pitch only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OrbitConfig {
    pub altitude_km: f64,
    pub inclination_deg: f64,
    /// Right ascension of the ascending node (deg).
    pub raan_deg: f64,
    /// Argument of latitude at vehicle time 0 (deg).
    pub arg_latitude_deg: f64,
}

impl Default for OrbitConfig {
    fn default() -> Self {
        Self {
            altitude_km: 700.0,
            inclination_deg: 97.8,
            raan_deg: 0.0,
            arg_latitude_deg: 0.0,
        }
    }
}

/// One piece of the maneuver plan. Each starts where the previous one ended;
/// rate and angular acceleration must be continuous across the joins.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SegmentConfig {
    /// Inertial hold (ω = 0). Without `duration_s` it lasts to the end of the
    /// run (only allowed as the last segment).
    Hold { duration_s: Option<f64> },
    /// Scanning route: rotation about body `axis` at `rate_deg_s` while that
    /// axis itself turns about `turn_axis` at `turn_rate_deg_s`, so the rate
    /// vector sweeps a cone; both rates ramp up from rest and back down over
    /// `ramp_s` with C² profiles.
    Scan {
        duration_s: f64,
        axis: [f64; 3],
        rate_deg_s: f64,
        turn_axis: Option<[f64; 3]>,
        #[serde(default)]
        turn_rate_deg_s: f64,
        ramp_s: f64,
    },
    /// Rest-to-rest rotational maneuver about a fixed (eigen)axis, either by
    /// `axis` + `angle_deg` or to `target_q_inertial_to_body` (shortest way).
    /// Ramp–coast–ramp rate profile: peak `peak_rate_deg_s` (reduced if the
    /// angle is too small to reach it) and |ε| ≤ `max_accel_deg_s2`.
    Slew {
        axis: Option<[f64; 3]>,
        angle_deg: Option<f64>,
        target_q_inertial_to_body: Option<[f64; 4]>,
        peak_rate_deg_s: f64,
        max_accel_deg_s2: f64,
    },
    /// General spline guidance: rate knots `[time_s, rate_deg_s]` about `axis`,
    /// and optionally about `turn_axis` (the same two-rotation form as a scan).
    /// Times are from the segment start; both lists must end at the same time.
    /// Allows rate-to-rate joins.
    Spline {
        axis: [f64; 3],
        rate_knots: Vec<[f64; 2]>,
        turn_axis: Option<[f64; 3]>,
        turn_rate_knots: Option<Vec<[f64; 2]>>,
    },
    /// Orbital-frame pointing: the body follows the orbital frame O (turning
    /// at the orbit rate about the orbit normal) at the attitude relative to
    /// O it starts with. Without `duration_s` it lasts to the end of the run
    /// (only allowed as the last segment).
    OrbitalHold { duration_s: Option<f64> },
    /// A rest-to-rest rotation relative to O about a fixed body `axis`
    /// (ramp–coast–ramp, as `Slew`) while following O: a survey slew of an
    /// Earth-pointing spacecraft (roll about O's x, pitch about O's z).
    OrbitalSlew {
        axis: [f64; 3],
        angle_deg: f64,
        peak_rate_deg_s: f64,
        max_accel_deg_s2: f64,
    },
    /// Classical coning about the start attitude's body z axis:
    /// Λ(t) = Λ₀ ∘ C̃ ∘ A(t) ∘ C ∘ Ã(t), A(t) = exp(ẑ Ω t/2), C = exp(x̂ θ/2).
    /// ω = Ω(−sinθ sinΩt, sinθ cosΩt, cosθ − 1): nonzero from the first
    /// instant, so only allowed as the first segment.
    Coning {
        duration_s: f64,
        half_angle_deg: f64,
        cone_rate_deg_s: f64,
    },
}

/// A field that parsed but is unusable; the loader adds the file name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    pub field: String,
    pub reason: String,
}

impl FieldError {
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// Attach the scenario file.
    pub fn in_file(self, file: &Path) -> SimError {
        SimError::ScenarioInvalid {
            file: file.to_path_buf(),
            field: self.field,
            reason: self.reason,
        }
    }
}

/// A parsed and checked scenario together with its source text (kept so that
/// truth.json can reproduce it exactly, float for float).
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioFile {
    pub path: PathBuf,
    pub text: String,
    pub scenario: Scenario,
}

impl ScenarioFile {
    /// Read and check a scenario file.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = read_capped_to_string(path, TEXT_FILE_CAP_BYTES)
            .map_err(|e| SimError::io(format!("reading scenario {}", path.display()), e))?;
        Self::parse(&text, path)
    }

    /// Parse and check scenario text; `path` is used in messages only.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SimError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| SimError::ScenarioParse {
            file: path.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        scenario.validate().map_err(|e| e.in_file(path))?;
        Ok(Self {
            path: path.to_path_buf(),
            text: text.to_string(),
            scenario,
        })
    }

    /// Add the faults of a faults file (`--faults FILE`) and re-check;
    /// errors name that file.
    pub fn with_faults_file(mut self, path: &Path) -> Result<Self, SimError> {
        let text = read_capped_to_string(path, TEXT_FILE_CAP_BYTES)
            .map_err(|e| SimError::io(format!("reading faults file {}", path.display()), e))?;
        let faults = FaultsConfig::parse_file(&text, path)?;
        faults
            .validate(self.scenario.duration_s)
            .map_err(|e| e.in_file(path))?;
        self.scenario.faults.extend(faults);
        self.scenario
            .validate()
            .map_err(|e| e.in_file(&self.path))?;
        Ok(self)
    }

    /// Apply command-line overrides (seed, duration) and re-check.
    pub fn with_overrides(
        mut self,
        seed: Option<u64>,
        duration_s: Option<f64>,
    ) -> Result<Self, SimError> {
        if let Some(seed) = seed {
            self.scenario.seed = seed;
        }
        if let Some(duration) = duration_s {
            self.scenario.duration_s = duration;
        }
        self.scenario
            .validate()
            .map_err(|e| e.in_file(&self.path))?;
        Ok(self)
    }
}

fn check(ok: bool, field: &str, reason: impl FnOnce() -> String) -> Result<(), FieldError> {
    if ok {
        Ok(())
    } else {
        Err(FieldError::new(field, reason()))
    }
}

fn positive(value: f64, field: &str) -> Result<(), FieldError> {
    check(value.is_finite() && value > 0.0, field, || {
        format!("must be a finite number > 0 (got {value})")
    })
}

fn non_negative(value: f64, field: &str) -> Result<(), FieldError> {
    check(value.is_finite() && value >= 0.0, field, || {
        format!("must be a finite number >= 0 (got {value})")
    })
}

/// `value` in [min, max] (`unit` for the message).
pub fn in_range(value: f64, min: f64, max: f64, field: &str, unit: &str) -> Result<(), FieldError> {
    check(
        value.is_finite() && value >= min && value <= max,
        field,
        || format!("must be in [{min}, {max}] {unit} (got {value})"),
    )
}

/// Every component of `values` in [−limit, limit].
fn bounded3(values: &[f64; 3], limit: f64, field: &str, unit: &str) -> Result<(), FieldError> {
    check(
        values.iter().all(|v| v.is_finite() && v.abs() <= limit),
        field,
        || format!("must be three numbers within ±{limit} {unit} (got {values:?})"),
    )
}

/// Ranges of a slew's angle (if given), peak rate and acceleration.
fn slew_ranges(
    angle_deg: Option<f64>,
    peak_rate_deg_s: f64,
    max_accel_deg_s2: f64,
    key: &dyn Fn(&str) -> String,
) -> Result<(), FieldError> {
    if let Some(a) = angle_deg {
        in_range(a, -3600.0, 3600.0, &key("angle_deg"), "deg")?;
    }
    in_range(
        peak_rate_deg_s,
        0.0,
        limits::MAX_RATE_DEG_S,
        &key("peak_rate_deg_s"),
        "deg/s",
    )?;
    in_range(
        max_accel_deg_s2,
        0.0,
        limits::MAX_ACCEL_DEG_S2,
        &key("max_accel_deg_s2"),
        "deg/s^2",
    )
}

/// Physical ranges of scenario values: wide enough for any real ADS bench,
/// narrow enough that nothing the simulator allocates or loops over from
/// them can exhaust the machine (a run of 3 h at 1 kHz is ~10⁷ samples).
pub mod limits {
    /// Longest run (s): three hours, about two orbits.
    pub const MAX_DURATION_S: f64 = 10_800.0;
    /// IMU period range (s): 10 kHz to 1 Hz.
    pub const IMU_PERIOD_S: (f64, f64) = (1e-4, 1.0);
    /// Star-tracker period range (s): 100 Hz to one per minute.
    pub const STAR_PERIOD_S: (f64, f64) = (0.01, 60.0);
    /// Largest sensor latency (s).
    pub const MAX_LATENCY_S: f64 = 1.0;
    /// Largest first star-tracker time of validity (s).
    pub const MAX_FIRST_TOV_S: f64 = 60.0;
    /// Largest IMU noise per sample (arcsec).
    pub const MAX_IMU_NOISE_ARCSEC: f64 = 100.0;
    /// Largest star-tracker noise (arcsec, 1°).
    pub const MAX_STAR_NOISE_ARCSEC: f64 = 3600.0;
    /// Largest misalignment component (arcsec, 1°).
    pub const MAX_MISALIGNMENT_ARCSEC: f64 = 3600.0;
    /// Largest per-axis scale-factor error (1 %, twice the paper's |m| ≤ 0.005 budget).
    pub const MAX_SCALE_ERROR_PER_AXIS: f64 = 0.01;
    /// Largest non-orthogonality component (arcsec, 10′: a triad worse than this is broken).
    pub const MAX_NONORTHOGONALITY_ARCSEC: f64 = 600.0;
    /// Largest thermal drift amplitude of Δ (arcsec, 10′).
    pub const MAX_MISALIGNMENT_DRIFT_ARCSEC: f64 = 600.0;
    /// Largest bias component, constant or sinusoid amplitude (arcsec/s).
    pub const MAX_BIAS_ARCSEC_S: f64 = 1000.0;
    /// Largest rate random-walk density (arcsec/s per √s).
    pub const MAX_RANDOM_WALK: f64 = 1.0;
    /// Smallest random-walk knot spacing (s): ≤ 10⁶ knots over the longest run.
    pub const MIN_KNOT_S: f64 = 0.01;
    /// Bias sinusoid period range (s).
    pub const SINUSOID_PERIOD_S: (f64, f64) = (1.0, 1e7);
    /// Largest star-tracker lock rate (deg/s).
    pub const MAX_LOCK_RATE_DEG_S: f64 = 90.0;
    /// Most star-tracker heads (the DBC has ST_*, ST2_*, ST3_*).
    pub const MAX_STAR_HEADS: usize = 3;
    /// Most lock-loss windows per head.
    pub const MAX_LOCK_LOSS_WINDOWS: usize = 64;
    /// Smallest star-tracker noise of a head (arcsec).
    pub const MIN_STAR_NOISE_ARCSEC: f64 = 1e-3;
    /// Orbit altitude range (km).
    pub const ALTITUDE_KM: (f64, f64) = (100.0, 100_000.0);
    /// Latest bus epoch (Unix s, year 2100): µs since 1970 stay far inside u64.
    pub const MAX_BUS_EPOCH_UNIX_S: u64 = 4_102_444_800;
    /// Largest frame spacing (µs).
    pub const MAX_FRAME_SPACING_US: u64 = 10_000;
    /// Largest |rate| of a segment profile (deg/s) and |acceleration| (deg/s²).
    pub const MAX_RATE_DEG_S: f64 = 3600.0;
    pub const MAX_ACCEL_DEG_S2: f64 = 3600.0;
}

/// Is `x` µs within 1e-6 µs of a whole number?
fn is_whole_us(seconds: f64) -> bool {
    let us = seconds * US_PER_S;
    (us - us.round()).abs() < 1e-6
}

impl Scenario {
    /// Check every field that serde cannot: ranges, consistency, and that the
    /// maneuver plan builds into a continuous trajectory.
    pub fn validate(&self) -> Result<(), FieldError> {
        check(!self.name.trim().is_empty(), "name", || {
            "must not be empty".into()
        })?;
        positive(self.duration_s, "duration_s")?;
        in_range(
            self.duration_s,
            0.0,
            limits::MAX_DURATION_S,
            "duration_s",
            "s",
        )?;
        self.validate_time()?;
        self.validate_imu()?;
        self.validate_star_tracker()?;
        self.validate_orbit()?;
        if let Some(q) = self.initial_q_orbital_to_body {
            let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            check(
                (norm - 1.0).abs() < 1e-6,
                "initial_q_orbital_to_body",
                || format!("must be a unit quaternion [w, x, y, z] (norm {norm})"),
            )?;
            check(
                self.initial_q_inertial_to_body
                    .iter()
                    .zip(identity_quaternion())
                    .all(|(a, b)| (a - b).abs() < 1e-12),
                "initial_q_inertial_to_body",
                || "cannot be given together with initial_q_orbital_to_body".into(),
            )?;
        }
        let q = self.initial_q_inertial_to_body;
        let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        check(
            (norm - 1.0).abs() < 1e-6,
            "initial_q_inertial_to_body",
            || format!("must be a unit quaternion [w, x, y, z] (norm {norm})"),
        )?;
        check(!self.segments.is_empty(), "segment", || {
            "at least one [[segment]] is required".into()
        })?;
        self.validate_segment_ranges()?;
        crate::trajectory::Trajectory::from_scenario(self)?;
        self.faults.validate(self.duration_s)
    }

    fn validate_time(&self) -> Result<(), FieldError> {
        let t = &self.time;
        let modulus_s = VEHICLE_COUNTER_MODULUS_US as f64 / US_PER_S;
        check(
            t.vehicle_start_s.is_finite()
                && t.vehicle_start_s >= 0.0
                && t.vehicle_start_s < modulus_s,
            "time.vehicle_start_s",
            || format!("must be in [0, {modulus_s}) s (got {})", t.vehicle_start_s),
        )?;
        check(
            is_whole_us(t.vehicle_start_s),
            "time.vehicle_start_s",
            || {
                format!(
                    "must be a whole number of microseconds (got {})",
                    t.vehicle_start_s
                )
            },
        )?;
        check(
            (1..=limits::MAX_FRAME_SPACING_US).contains(&t.frame_spacing_us),
            "time.frame_spacing_us",
            || format!("must be in [1, {}] us", limits::MAX_FRAME_SPACING_US),
        )?;
        check(
            t.bus_epoch_unix_s <= limits::MAX_BUS_EPOCH_UNIX_S,
            "time.bus_epoch_unix_s",
            || {
                format!(
                    "must be in [0, {}] s (got {})",
                    limits::MAX_BUS_EPOCH_UNIX_S,
                    t.bus_epoch_unix_s
                )
            },
        )
    }

    fn validate_imu(&self) -> Result<(), FieldError> {
        let imu = &self.imu;
        let (lo, hi) = limits::IMU_PERIOD_S;
        in_range(imu.period_s, lo, hi, "imu.period_s", "s")?;
        in_range(
            imu.latency_s,
            0.0,
            limits::MAX_LATENCY_S,
            "imu.latency_s",
            "s",
        )?;
        in_range(
            imu.noise_arcsec,
            0.0,
            limits::MAX_IMU_NOISE_ARCSEC,
            "imu.noise_arcsec",
            "arcsec",
        )?;
        check(
            imu.time_message_every >= 1,
            "imu.time_message_every",
            || "must be >= 1".into(),
        )?;
        let time_period = imu.period_s * f64::from(imu.time_message_every);
        check(is_whole_us(time_period), "imu.time_message_every", || {
            format!(
                "every {} samples of {} s is not a whole number of microseconds, so the \
                 referenced samples' times of validity would not be exact",
                imu.time_message_every, imu.period_s
            )
        })?;
        check(time_period <= 1.0 + 1e-12, "imu.time_message_every", || {
            format!("IMU_Time must be sent at least once per second (every {time_period} s)")
        })?;
        check(
            imu.scale_error.is_finite() && imu.scale_error.abs() < 0.5,
            "imu.scale_error",
            || {
                format!(
                    "must be a small number, |m| < 0.5 (got {})",
                    imu.scale_error
                )
            },
        )?;
        bounded3(
            &imu.misalignment_arcsec,
            limits::MAX_MISALIGNMENT_ARCSEC,
            "imu.misalignment_arcsec",
            "arcsec",
        )?;
        bounded3(
            &imu.scale_error_per_axis,
            limits::MAX_SCALE_ERROR_PER_AXIS,
            "imu.scale_error_per_axis",
            "(dimensionless)",
        )?;
        bounded3(
            &imu.nonorthogonality_arcsec,
            limits::MAX_NONORTHOGONALITY_ARCSEC,
            "imu.nonorthogonality_arcsec",
            "arcsec",
        )?;
        let drift = &imu.misalignment_drift;
        bounded3(
            &drift.amplitude_arcsec,
            limits::MAX_MISALIGNMENT_DRIFT_ARCSEC,
            "imu.misalignment_drift.amplitude_arcsec",
            "arcsec",
        )?;
        let (lo, hi) = limits::SINUSOID_PERIOD_S;
        in_range(
            drift.period_s,
            lo,
            hi,
            "imu.misalignment_drift.period_s",
            "s",
        )?;
        bounded3(
            &drift.phase_deg,
            360.0,
            "imu.misalignment_drift.phase_deg",
            "deg",
        )?;
        let b = &imu.bias;
        bounded3(
            &b.constant_arcsec_s,
            limits::MAX_BIAS_ARCSEC_S,
            "imu.bias.constant_arcsec_s",
            "arcsec/s",
        )?;
        in_range(
            b.random_walk_arcsec_s_per_sqrt_s,
            0.0,
            limits::MAX_RANDOM_WALK,
            "imu.bias.random_walk_arcsec_s_per_sqrt_s",
            "arcsec/s per sqrt(s)",
        )?;
        in_range(
            b.random_walk_knot_s,
            limits::MIN_KNOT_S,
            limits::MAX_DURATION_S,
            "imu.bias.random_walk_knot_s",
            "s",
        )?;
        bounded3(
            &b.sinusoid_amplitude_arcsec_s,
            limits::MAX_BIAS_ARCSEC_S,
            "imu.bias.sinusoid_amplitude_arcsec_s",
            "arcsec/s",
        )?;
        let (lo, hi) = limits::SINUSOID_PERIOD_S;
        in_range(
            b.sinusoid_period_s,
            lo,
            hi,
            "imu.bias.sinusoid_period_s",
            "s",
        )?;
        bounded3(
            &b.sinusoid_phase_deg,
            360.0,
            "imu.bias.sinusoid_phase_deg",
            "deg",
        )
    }

    fn validate_star_tracker(&self) -> Result<(), FieldError> {
        let st = &self.star_tracker;
        let (lo, hi) = limits::STAR_PERIOD_S;
        in_range(st.period_s, lo, hi, "star_tracker.period_s", "s")?;
        in_range(
            st.first_tov_s,
            0.0,
            limits::MAX_FIRST_TOV_S,
            "star_tracker.first_tov_s",
            "s",
        )?;
        non_negative(st.jitter_s, "star_tracker.jitter_s")?;
        check(
            st.jitter_s < 0.5 * st.period_s,
            "star_tracker.jitter_s",
            || format!("must be less than half the period (got {} s)", st.jitter_s),
        )?;
        check(
            st.first_tov_s >= st.jitter_s,
            "star_tracker.first_tov_s",
            || "must be at least jitter_s, so no measurement falls before the run start".into(),
        )?;
        in_range(
            st.latency_s,
            0.0,
            limits::MAX_LATENCY_S,
            "star_tracker.latency_s",
            "s",
        )?;
        in_range(
            st.noise_arcsec,
            0.0,
            limits::MAX_STAR_NOISE_ARCSEC,
            "star_tracker.noise_arcsec",
            "arcsec",
        )?;
        positive(st.max_rate_deg_s, "star_tracker.max_rate_deg_s")?;
        in_range(
            st.max_rate_deg_s,
            0.0,
            limits::MAX_LOCK_RATE_DEG_S,
            "star_tracker.max_rate_deg_s",
            "deg/s",
        )?;
        check(
            st.num_stars[0] <= st.num_stars[1],
            "star_tracker.num_stars",
            || {
                format!(
                    "must be [min, max] with min <= max (got {:?})",
                    st.num_stars
                )
            },
        )?;
        check(
            st.heads.len() <= limits::MAX_STAR_HEADS,
            "star_tracker.heads",
            || format!("at most 3 heads (got {})", st.heads.len()),
        )?;
        for (i, head) in st.heads.iter().enumerate() {
            self.validate_star_head(head, i + 1)?;
        }
        Ok(())
    }

    fn validate_star_head(&self, head: &StarHeadConfig, number: usize) -> Result<(), FieldError> {
        let q = head.q_body_to_sensor;
        let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        check(
            norm.is_finite() && (norm - 1.0).abs() <= 1e-6,
            "star_tracker.heads.q_body_to_sensor",
            || {
                format!("head {number}: must be a unit quaternion [w, x, y, z] (got {q:?}, norm {norm})")
            },
        )?;
        for (sigma, field) in [
            (
                head.cross_boresight_noise_arcsec,
                "star_tracker.heads.cross_boresight_noise_arcsec",
            ),
            (
                head.boresight_noise_arcsec,
                "star_tracker.heads.boresight_noise_arcsec",
            ),
        ] {
            in_range(
                sigma,
                limits::MIN_STAR_NOISE_ARCSEC,
                limits::MAX_STAR_NOISE_ARCSEC,
                field,
                "arcsec",
            )?;
        }
        if let Some(first) = head.first_tov_s {
            in_range(
                first,
                self.star_tracker.jitter_s,
                limits::MAX_FIRST_TOV_S,
                "star_tracker.heads.first_tov_s",
                "s",
            )?;
        }
        check(
            head.lock_loss.len() <= limits::MAX_LOCK_LOSS_WINDOWS,
            "star_tracker.heads.lock_loss",
            || {
                format!(
                    "head {number}: at most 64 windows (got {})",
                    head.lock_loss.len()
                )
            },
        )?;
        for window in &head.lock_loss {
            check(
                window.iter().all(|t| t.is_finite())
                    && window[0] >= 0.0
                    && window[0] < window[1]
                    && window[1] <= self.duration_s,
                "star_tracker.heads.lock_loss",
                || {
                    format!("head {number}: each window must be [start_s, end_s] with 0 <= start < end <= duration_s (got {window:?})")
                },
            )?;
        }
        Ok(())
    }

    fn validate_orbit(&self) -> Result<(), FieldError> {
        let o = &self.orbit;
        let (lo, hi) = limits::ALTITUDE_KM;
        in_range(o.altitude_km, lo, hi, "orbit.altitude_km", "km")?;
        in_range(
            o.inclination_deg,
            0.0,
            180.0,
            "orbit.inclination_deg",
            "deg",
        )?;
        for (v, f) in [
            (o.raan_deg, "orbit.raan_deg"),
            (o.arg_latitude_deg, "orbit.arg_latitude_deg"),
        ] {
            in_range(v, -360.0, 360.0, f, "deg")?;
        }
        Ok(())
    }

    /// Ranges of the maneuver plan's numbers (the trajectory builder checks
    /// their consistency).
    fn validate_segment_ranges(&self) -> Result<(), FieldError> {
        let max_t = limits::MAX_DURATION_S;
        let max_w = limits::MAX_RATE_DEG_S;
        for (i, segment) in self.segments.iter().enumerate() {
            let key = |name: &str| format!("segment #{}.{name}", i + 1);
            match segment {
                SegmentConfig::Hold { duration_s } => {
                    if let Some(d) = duration_s {
                        in_range(*d, 0.0, max_t, &key("duration_s"), "s")?;
                    }
                }
                SegmentConfig::Scan {
                    duration_s,
                    rate_deg_s,
                    turn_rate_deg_s,
                    ramp_s,
                    ..
                } => {
                    in_range(*duration_s, 0.0, max_t, &key("duration_s"), "s")?;
                    in_range(*ramp_s, 0.0, max_t, &key("ramp_s"), "s")?;
                    in_range(*rate_deg_s, -max_w, max_w, &key("rate_deg_s"), "deg/s")?;
                    in_range(
                        *turn_rate_deg_s,
                        -max_w,
                        max_w,
                        &key("turn_rate_deg_s"),
                        "deg/s",
                    )?;
                }
                SegmentConfig::OrbitalHold { duration_s } => {
                    if let Some(d) = duration_s {
                        in_range(*d, 0.0, max_t, &key("duration_s"), "s")?;
                    }
                }
                SegmentConfig::OrbitalSlew {
                    angle_deg,
                    peak_rate_deg_s,
                    max_accel_deg_s2,
                    ..
                } => slew_ranges(Some(*angle_deg), *peak_rate_deg_s, *max_accel_deg_s2, &key)?,
                SegmentConfig::Slew {
                    angle_deg,
                    peak_rate_deg_s,
                    max_accel_deg_s2,
                    ..
                } => slew_ranges(*angle_deg, *peak_rate_deg_s, *max_accel_deg_s2, &key)?,
                SegmentConfig::Spline {
                    rate_knots,
                    turn_rate_knots,
                    ..
                } => {
                    for (name, knots) in [
                        ("rate_knots", Some(rate_knots)),
                        ("turn_rate_knots", turn_rate_knots.as_ref()),
                    ] {
                        for [t, w] in knots.into_iter().flatten() {
                            in_range(*t, 0.0, max_t, &key(name), "s (knot time)")?;
                            in_range(*w, -max_w, max_w, &key(name), "deg/s (knot rate)")?;
                        }
                    }
                }
                SegmentConfig::Coning {
                    duration_s,
                    cone_rate_deg_s,
                    ..
                } => {
                    in_range(*duration_s, 0.0, max_t, &key("duration_s"), "s")?;
                    in_range(
                        *cone_rate_deg_s,
                        -max_w,
                        max_w,
                        &key("cone_rate_deg_s"),
                        "deg/s",
                    )?;
                }
            }
        }
        Ok(())
    }

    /// Vehicle time of the run start in whole µs (validated to be whole).
    pub fn vehicle_start_us(&self) -> u64 {
        (self.time.vehicle_start_s * US_PER_S).round() as u64
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn an_endless_device_as_a_scenario_is_a_clear_error() {
        let e = ScenarioFile::load(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/dev/zero") && e.contains("more than"), "{e}");
        let base = ScenarioFile::parse(MINIMAL, Path::new("t.toml")).unwrap();
        let e = base
            .with_faults_file(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("faults file /dev/zero") && e.contains("more than"),
            "{e}"
        );
    }

    const MINIMAL: &str = r#"
name = "t"
duration_s = 10
[[segment]]
kind = "hold"
"#;

    fn parse(text: &str) -> Result<ScenarioFile, SimError> {
        ScenarioFile::parse(text, Path::new("dir/test.toml"))
    }

    #[test]
    fn minimal_scenario_gets_the_paper_defaults() {
        let s = parse(MINIMAL).unwrap().scenario;
        assert_abs_diff_eq!(s.imu.period_s, 1.0 / 128.0);
        assert_abs_diff_eq!(s.star_tracker.noise_arcsec, 0.33);
        assert_abs_diff_eq!(s.imu.noise_arcsec, 0.001);
        assert_eq!(s.seed, 1);
    }

    #[test]
    fn unknown_top_level_field_names_field_and_file() {
        let err = parse(&format!("{MINIMAL}\n")).map(|_| ());
        assert!(err.is_ok());
        let text = MINIMAL.replace("duration_s = 10", "duration_s = 10\ndurration = 3");
        let msg = parse(&text).unwrap_err().to_string();
        assert!(msg.contains("dir/test.toml"), "{msg}");
        assert!(msg.contains("durration"), "{msg}");
    }

    #[test]
    fn unknown_nested_field_names_field_and_file() {
        let text = format!("{MINIMAL}\n[imu]\nnoise_arcsek = 0.1\n");
        let msg = parse(&text).unwrap_err().to_string();
        assert!(
            msg.contains("dir/test.toml") && msg.contains("noise_arcsek"),
            "{msg}"
        );
    }

    #[test]
    fn unknown_segment_field_names_field_and_file() {
        let text = MINIMAL.replace("kind = \"hold\"", "kind = \"hold\"\nrate = 3");
        let msg = parse(&text).unwrap_err().to_string();
        assert!(
            msg.contains("dir/test.toml") && msg.contains("rate"),
            "{msg}"
        );
    }

    #[test]
    fn unknown_segment_kind_is_rejected() {
        let text = MINIMAL.replace("\"hold\"", "\"hover\"");
        let msg = parse(&text).unwrap_err().to_string();
        assert!(
            msg.contains("dir/test.toml") && msg.contains("hover"),
            "{msg}"
        );
    }

    #[test]
    fn bad_value_names_field_and_file() {
        let text = format!("{MINIMAL}\n[star_tracker]\nperiod_s = -1\n");
        let err = parse(&text).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("dir/test.toml") && msg.contains("star_tracker.period_s"),
            "{msg}"
        );
    }

    #[test]
    fn star_heads_are_range_checked() {
        let head = |q: &str, cross: &str, bore: &str, extra: &str| {
            format!("{MINIMAL}\n[[star_tracker.heads]]\nq_body_to_sensor = {q}\ncross_boresight_noise_arcsec = {cross}\nboresight_noise_arcsec = {bore}\n{extra}")
        };
        let good = head(
            "[1.0, 0.0, 0.0, 0.0]",
            "1.0",
            "8.0",
            "lock_loss = [[1.0, 2.0]]\n",
        );
        assert_eq!(parse(&good).unwrap().scenario.star_tracker.heads.len(), 1);
        for (text, field) in [
            (
                head("[1.0, 0.0, 0.5, 0.0]", "1.0", "8.0", ""),
                "star_tracker.heads.q_body_to_sensor",
            ),
            (
                head("[1.0, 0.0, 0.0, 0.0]", "0.0", "8.0", ""),
                "star_tracker.heads.cross_boresight_noise_arcsec",
            ),
            (
                head("[1.0, 0.0, 0.0, 0.0]", "1.0", "1e9", ""),
                "star_tracker.heads.boresight_noise_arcsec",
            ),
            (
                head(
                    "[1.0, 0.0, 0.0, 0.0]",
                    "1.0",
                    "8.0",
                    "lock_loss = [[5.0, 2.0]]\n",
                ),
                "star_tracker.heads.lock_loss",
            ),
            (
                head("[1.0, 0.0, 0.0, 0.0]", "1.0", "8.0", "first_tov_s = 1e6\n"),
                "star_tracker.heads.first_tov_s",
            ),
        ] {
            let msg = parse(&text).unwrap_err().to_string();
            assert!(msg.contains(field), "{field}: {msg}");
        }
        let four = format!(
            "{MINIMAL}\n{}",
            "[[star_tracker.heads]]\nq_body_to_sensor = [1.0, 0.0, 0.0, 0.0]\ncross_boresight_noise_arcsec = 1.0\nboresight_noise_arcsec = 8.0\n".repeat(4)
        );
        let msg = parse(&four).unwrap_err().to_string();
        assert!(msg.contains("star_tracker.heads"), "{msg}");
    }

    #[test]
    fn vehicle_start_must_fit_the_counter_and_be_whole_us() {
        for bad in ["4294.967296", "1000.0000005", "-1"] {
            let text = format!("{MINIMAL}\n[time]\nvehicle_start_s = {bad}\n");
            let msg = parse(&text).unwrap_err().to_string();
            assert!(msg.contains("time.vehicle_start_s"), "{bad}: {msg}");
        }
    }

    #[test]
    fn imu_time_reference_must_be_whole_us() {
        // 1/128 s = 7812.5 µs: a single sample is not a whole µs.
        let text = format!("{MINIMAL}\n[imu]\ntime_message_every = 1\n");
        let msg = parse(&text).unwrap_err().to_string();
        assert!(msg.contains("imu.time_message_every"), "{msg}");
    }

    #[test]
    fn non_unit_initial_quaternion_is_rejected() {
        let text = MINIMAL.replace(
            "duration_s = 10",
            "duration_s = 10\ninitial_q_inertial_to_body = [1, 1, 0, 0]",
        );
        let msg = parse(&text).unwrap_err().to_string();
        assert!(msg.contains("initial_q_inertial_to_body"), "{msg}");
    }

    #[test]
    fn every_out_of_range_value_is_rejected_with_its_key() {
        let cases = [
            ("duration_s = 10", "duration_s = 1e12", "duration_s"),
            ("duration_s = 10", "duration_s = 1e6", "duration_s"),
            ("[imu]", "[imu]\nperiod_s = 1e-9", "imu.period_s"),
            ("[imu]", "[imu]\nnoise_arcsec = 1e9", "imu.noise_arcsec"),
            (
                "[imu]",
                "[imu]\nmisalignment_arcsec = [1e7, 0, 0]",
                "imu.misalignment_arcsec",
            ),
            (
                "[imu]",
                "[imu]\nscale_error_per_axis = [0, 0.02, 0]",
                "imu.scale_error_per_axis",
            ),
            (
                "[imu]",
                "[imu]\nnonorthogonality_arcsec = [0, 0, 700]",
                "imu.nonorthogonality_arcsec",
            ),
            (
                "[imu]",
                "[imu.misalignment_drift]\namplitude_arcsec = [1e4, 0, 0]",
                "imu.misalignment_drift.amplitude_arcsec",
            ),
            (
                "[imu]",
                "[imu.misalignment_drift]\nperiod_s = 0.1",
                "imu.misalignment_drift.period_s",
            ),
            (
                "[imu]",
                "[imu.bias]\nrandom_walk_knot_s = 1e-9",
                "imu.bias.random_walk_knot_s",
            ),
            (
                "[imu]",
                "[imu.bias]\nsinusoid_period_s = 1e-9",
                "imu.bias.sinusoid_period_s",
            ),
            (
                "[imu]",
                "[star_tracker]\nperiod_s = 1e-6",
                "star_tracker.period_s",
            ),
            (
                "[imu]",
                "[star_tracker]\nfirst_tov_s = 1e9",
                "star_tracker.first_tov_s",
            ),
            ("[imu]", "[orbit]\naltitude_km = 1e12", "orbit.altitude_km"),
            (
                "[imu]",
                "[time]\nbus_epoch_unix_s = 18446744073709",
                "time.bus_epoch_unix_s",
            ),
            (
                "[imu]",
                "[time]\nframe_spacing_us = 1000000000",
                "time.frame_spacing_us",
            ),
            (
                "kind = \"hold\"",
                "kind = \"scan\"\nduration_s = 1e9\naxis = [1, 0, 0]\nrate_deg_s = 1\nramp_s = 1",
                "segment #1.duration_s",
            ),
            (
                "kind = \"hold\"",
                "kind = \"scan\"\nduration_s = 5\naxis = [1, 0, 0]\nrate_deg_s = 1e9\nramp_s = 1",
                "segment #1.rate_deg_s",
            ),
        ];
        let text = format!("{MINIMAL}\n[imu]\n");
        for (from, to, key) in cases {
            let bad = text.replacen(from, to, 1);
            let err = parse(&bad).unwrap_err();
            match err {
                SimError::ScenarioInvalid { field, .. } => assert_eq!(field, key, "{bad}"),
                other => panic!("{bad}: {other}"),
            }
        }
    }

    #[test]
    fn a_faults_file_adds_checked_faults() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.toml");
        std::fs::write(
            &path,
            "[[faults.frame_loss]]\nstart_s = 1\nend_s = 2\nrate = 0.1\n",
        )
        .unwrap();
        let f = parse(MINIMAL).unwrap().with_faults_file(&path).unwrap();
        assert_eq!(f.scenario.faults.frame_loss.len(), 1);
        std::fs::write(
            &path,
            "[[faults.frame_loss]]\nstart_s = 1\nend_s = 20\nrate = 0.1\n",
        )
        .unwrap();
        let msg = parse(MINIMAL)
            .unwrap()
            .with_faults_file(&path)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("f.toml") && msg.contains("faults.frame_loss[0].end_s"),
            "{msg}"
        );
    }

    #[test]
    fn overrides_replace_seed_and_duration() {
        let f = parse(MINIMAL)
            .unwrap()
            .with_overrides(Some(7), Some(3.0))
            .unwrap();
        assert_eq!(f.scenario.seed, 7);
        assert_abs_diff_eq!(f.scenario.duration_s, 3.0);
        assert!(parse(MINIMAL)
            .unwrap()
            .with_overrides(None, Some(-3.0))
            .is_err());
    }
}
