//! The truth files of a run: `truth.csv` (time series) and `truth.json`
//! (constants, the scenario, and everything needed to rebuild the exact
//! truth).
//!
//! truth.csv has one header line naming every column with its unit, then
//! one row per IMU sample time n·T_q (n = 0, 1, …, or every k-th), fixed
//! formatting so that files are byte-identical between runs:
//! `t_run_s, t_vehicle_s, q_inertial_to_body_{w,x,y,z},
//! omega_body_{x,y,z}_rad_s, omega_dot_body_{x,y,z}_rad_s2,
//! bias_g_{x,y,z}_rad_s, {roll,yaw,pitch}_orbital_rad, imu_sample` (n). The bias columns are
//! (1 + m)·S^Δ·b^g in the IMU basis G — the bias as it appears in the measured
//! rate, which is what the estimator estimates.
//!
//! truth.json's `imu` object holds the full gyro model: `gyro_matrix` is
//! M = (I + D + L)·(1 + m)·S^Δ at run time 0 (row-major, body rate + bias →
//! measured rate in G), with D, L's parameters; when Δ drifts thermally,
//! `misalignment_drift` gives Δ(t) = Δ + A·sin(2πt/P + φ) and
//! `calibration_samples` tabulates Δ(t) and M(t) every
//! [`CALIBRATION_SAMPLE_S`] (the score recomputes them exactly instead).
//!
//! truth.json holds the scenario's TOML text verbatim plus the effective
//! seed and duration, and `faults`: every injected fault with its window and
//! what it hit (the truth itself is the clean run's: faults only change what
//! the sensors send); `score` reparses it to recompute the truth
//! analytically at any instant (exact, no interpolation), and checks it
//! against rows of truth.csv so that mismatched files are caught.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use ads_gateway::capped_file::{read_capped_to_string, DBC_FILE_CAP_BYTES};
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::faults::{injected, Hits, InjectedFault};
use crate::scenario::{MisalignmentDriftConfig, Scenario, ScenarioFile};
use crate::simulation::{rng_stream, Simulation, STREAM_STAR_NOISE, STREAM_STAR_TIMING};
use crate::units::rad_to_arcsec;

/// File names inside a truth directory.
pub const TRUTH_CSV: &str = "truth.csv";
pub const TRUTH_JSON: &str = "truth.json";
/// Longest truth.csv row read when checking the file (ours are a few hundred bytes).
const MAX_TRUTH_ROW_BYTES: u64 = 64 * 1024;
/// Identifies the truth.json layout.
pub const TRUTH_FORMAT: &str = "ads-sim-truth/1";

/// The truth.csv header (names carry units).
pub const CSV_COLUMNS: [&str; 19] = [
    "t_run_s",
    "t_vehicle_s",
    "q_inertial_to_body_w",
    "q_inertial_to_body_x",
    "q_inertial_to_body_y",
    "q_inertial_to_body_z",
    "omega_body_x_rad_s",
    "omega_body_y_rad_s",
    "omega_body_z_rad_s",
    "omega_dot_body_x_rad_s2",
    "omega_dot_body_y_rad_s2",
    "omega_dot_body_z_rad_s2",
    "bias_g_x_rad_s",
    "bias_g_y_rad_s",
    "bias_g_z_rad_s",
    "roll_orbital_rad",
    "yaw_orbital_rad",
    "pitch_orbital_rad",
    "imu_sample",
];

/// Spacing of truth.json's `imu.calibration_samples` (s).
pub const CALIBRATION_SAMPLE_S: f64 = 60.0;

/// The gyro error model in truth.json (`imu`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TruthImu {
    /// M at run time 0, row by row.
    pub gyro_matrix: [[f64; 3]; 3],
    /// D = diag(this).
    pub scale_error_per_axis: [f64; 3],
    /// [a, b, c] of L = [[0,0,0],[a,0,0],[b,c,0]] (arcsec).
    pub nonorthogonality_arcsec: [f64; 3],
    /// The thermal drift of Δ, if there is one.
    pub misalignment_drift: Option<MisalignmentDriftConfig>,
    /// Δ(t) and M(t) every CALIBRATION_SAMPLE_S from 0 to the run's end
    /// (empty without drift: then they are constant).
    pub calibration_samples: Vec<CalibrationSample>,
}

/// The true calibration at one run time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationSample {
    pub t_run_s: f64,
    pub misalignment_arcsec: [f64; 3],
    pub gyro_matrix: [[f64; 3]; 3],
}

fn rows(m: &nalgebra::Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]])
}

/// The `imu` object of truth.json.
pub fn truth_imu(sim: &Simulation) -> TruthImu {
    let config = &sim.scenario().imu;
    let drift = config.misalignment_drift.is_active();
    // Bounded: the run is at most limits::MAX_DURATION_S long (180 samples).
    let count = (sim.duration() / CALIBRATION_SAMPLE_S).floor() as u64;
    let calibration_samples = if drift {
        (0..=count)
            .map(|k| {
                let t = k as f64 * CALIBRATION_SAMPLE_S;
                CalibrationSample {
                    t_run_s: t,
                    misalignment_arcsec: sim.imu.misalignment_at(t).map(rad_to_arcsec).into(),
                    gyro_matrix: rows(&sim.imu.gyro_matrix_at(t)),
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    TruthImu {
        gyro_matrix: rows(&sim.imu.gyro_matrix_at(0.0)),
        scale_error_per_axis: config.scale_error_per_axis,
        nonorthogonality_arcsec: config.nonorthogonality_arcsec,
        misalignment_drift: drift.then(|| config.misalignment_drift.clone()),
        calibration_samples,
    }
}

/// What the star tracker delivers over the run (computed from the same streams).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StarSummary {
    pub measurements: u64,
    pub invalid: u64,
    /// Run time of the first valid measurement, if any (s).
    pub first_valid_t_run_s: Option<f64>,
}

/// Star-tracker summary of a run, drawing the same random streams as the
/// sensor stream does (so it matches the frames exactly).
pub fn star_summary(sim: &Simulation) -> StarSummary {
    let mut noise = rng_stream(sim.seed(), STREAM_STAR_NOISE);
    let mut timing = rng_stream(sim.seed(), STREAM_STAR_TIMING);
    let count = sim.star_tracker.count(sim.duration());
    let mut invalid = 0;
    let mut first_valid = None;
    for k in 0..count {
        let m = sim.star_tracker.measure(
            k,
            &sim.trajectory,
            sim.vehicle_start_us(),
            &mut noise,
            &mut timing,
        );
        if m.valid {
            first_valid.get_or_insert(m.t_run);
        } else {
            invalid += 1;
        }
    }
    StarSummary {
        measurements: count,
        invalid,
        first_valid_t_run_s: first_valid,
    }
}

/// The contents of truth.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthJson {
    pub format: String,
    pub generator: String,
    pub scenario_name: String,
    pub seed: u64,
    pub duration_s: f64,
    pub vehicle_start_s: f64,
    pub vehicle_start_us: u64,
    pub bus_epoch_unix_s: u64,
    pub imu_period_s: f64,
    pub imu_sample_count: u64,
    pub imu_latency_s: f64,
    pub imu_time_message_every: u32,
    pub star_tracker_period_s: f64,
    pub star_tracker_latency_s: f64,
    pub star_tracker: StarSummary,
    /// Δ: misalignment of G with respect to B = A, rotation vector (arcsec).
    pub misalignment_arcsec: [f64; 3],
    /// m: scale-factor variation.
    pub scale_error: f64,
    /// S^Δ row by row (B → G).
    pub s_delta: [[f64; 3]; 3],
    /// The full gyro model M and the drift of Δ.
    #[serde(default)]
    pub imu: TruthImu,
    /// Upper bound of |ω| over the plan (deg/s).
    pub rate_bound_deg_s: f64,
    pub orbit_period_s: f64,
    /// Start times of the maneuver-plan segments (run time, s).
    pub segment_starts_s: Vec<f64>,
    pub truth_csv_columns: Vec<String>,
    /// truth.csv has a row every this many IMU periods.
    pub truth_csv_every_samples: u64,
    pub bias_note: String,
    /// The scenario file as given on the command line.
    pub scenario_file: String,
    /// The parsed scenario (for reading; `scenario_toml` is authoritative).
    pub scenario: Scenario,
    /// The scenario file's text, verbatim (without `--faults` files: their
    /// faults are in `scenario.faults` and `faults`).
    pub scenario_toml: String,
    /// Every injected fault, in fault-number order (empty for a clean run).
    #[serde(default)]
    pub faults: Vec<InjectedFault>,
}

fn io_error(path: &Path, what: &str) -> impl FnOnce(std::io::Error) -> SimError {
    let context = format!("{what} {}", path.display());
    move |e| SimError::io(context, e)
}

/// Build the truth.json contents of a run.
pub fn truth_json(sim: &Simulation, csv_every: u64, fault_hits: &[Hits]) -> TruthJson {
    let scenario = sim.scenario();
    let m = sim.imu.s_delta.matrix();
    TruthJson {
        format: TRUTH_FORMAT.to_string(),
        generator: format!("ads-sim {}", env!("CARGO_PKG_VERSION")),
        scenario_name: scenario.name.clone(),
        seed: scenario.seed,
        duration_s: scenario.duration_s,
        vehicle_start_s: scenario.time.vehicle_start_s,
        vehicle_start_us: sim.vehicle_start_us(),
        bus_epoch_unix_s: scenario.time.bus_epoch_unix_s,
        imu_period_s: scenario.imu.period_s,
        imu_sample_count: sim.imu_sample_count(),
        imu_latency_s: scenario.imu.latency_s,
        imu_time_message_every: scenario.imu.time_message_every,
        star_tracker_period_s: scenario.star_tracker.period_s,
        star_tracker_latency_s: scenario.star_tracker.latency_s,
        star_tracker: star_summary(sim),
        misalignment_arcsec: scenario.imu.misalignment_arcsec,
        scale_error: scenario.imu.scale_error,
        s_delta: rows(m),
        imu: truth_imu(sim),
        rate_bound_deg_s: sim.trajectory.rate_bound().to_degrees(),
        orbit_period_s: sim.orbit.period(),
        segment_starts_s: sim.trajectory.segment_starts(),
        truth_csv_columns: CSV_COLUMNS.iter().map(|c| c.to_string()).collect(),
        truth_csv_every_samples: csv_every,
        bias_note:
            "bias_g is (1+m) S^Delta b^g in the IMU basis G, as it appears in the measured rate"
                .to_string(),
        scenario_file: sim.file.path.display().to_string(),
        scenario: scenario.clone(),
        scenario_toml: sim.file.text.clone(),
        faults: injected(&scenario.faults, fault_hits),
    }
}

/// One truth.csv row.
fn write_csv_row(out: &mut impl Write, sim: &Simulation, n: u64) -> std::io::Result<()> {
    let t = sim.imu.sample_time(n);
    let r = sim.truth(t);
    // Adding 0.0 turns −0.0 into +0.0, so that zero is always printed alike.
    let q = r.q_inertial_to_body.into_inner();
    let [w, x, y, z] = [q.w, q.i, q.j, q.k].map(|c| c + 0.0);
    write!(
        out,
        "{:.7},{:.7},{w:.15},{x:.15},{y:.15},{z:.15}",
        r.t_run, r.t_vehicle
    )?;
    for v in [&r.omega_body, &r.omega_dot_body, &r.bias_g] {
        write!(
            out,
            ",{:.10e},{:.10e},{:.10e}",
            v.x + 0.0,
            v.y + 0.0,
            v.z + 0.0
        )?;
    }
    let [roll, yaw, pitch] = r.roll_yaw_pitch_orbital.map(|a| a + 0.0);
    writeln!(out, ",{roll:.12},{yaw:.12},{pitch:.12},{n}")
}

/// Write truth.csv with a row every `every` IMU periods; `on_row` sees n.
pub fn write_truth_csv(
    sim: &Simulation,
    path: &Path,
    every: u64,
    mut on_row: impl FnMut(u64),
) -> Result<(), SimError> {
    let file = File::create(path).map_err(io_error(path, "creating"))?;
    let mut out = BufWriter::with_capacity(1 << 20, file);
    let write_all =
        |out: &mut BufWriter<File>, on_row: &mut dyn FnMut(u64)| -> std::io::Result<()> {
            writeln!(out, "{}", CSV_COLUMNS.join(","))?;
            let every = every.max(1);
            let mut n = 0;
            while n <= sim.imu_sample_count() {
                write_csv_row(out, sim, n)?;
                on_row(n);
                n += every;
            }
            out.flush()
        };
    write_all(&mut out, &mut on_row).map_err(io_error(path, "writing"))
}

/// Write truth.json.
pub fn write_truth_json(
    sim: &Simulation,
    path: &Path,
    csv_every: u64,
    fault_hits: &[Hits],
) -> Result<(), SimError> {
    let json = truth_json(sim, csv_every, fault_hits);
    let text = serde_json::to_string_pretty(&json).map_err(|e| SimError::Truth {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    std::fs::write(path, text + "\n").map_err(io_error(path, "writing"))
}

/// A loaded truth directory: the metadata and the rebuilt exact truth.
#[derive(Debug, Clone)]
pub struct TruthDir {
    pub dir: PathBuf,
    pub json: TruthJson,
    pub sim: Simulation,
}

fn truth_error(path: &Path, reason: impl Into<String>) -> SimError {
    SimError::Truth {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

impl TruthDir {
    /// Read truth.json, rebuild the simulation, and check it against truth.csv.
    pub fn load(dir: &Path) -> Result<Self, SimError> {
        let json_path = dir.join(TRUTH_JSON);
        // Ours are tens of kB (one entry per injected fault); a cap keeps a
        // wrong file (a device, a huge log) from being read without end.
        let text = read_capped_to_string(&json_path, DBC_FILE_CAP_BYTES)
            .map_err(io_error(&json_path, "reading"))?;
        let json: TruthJson = serde_json::from_str(&text)
            .map_err(|e| truth_error(&json_path, format!("not a truth.json: {e}")))?;
        if json.format != TRUTH_FORMAT {
            return Err(truth_error(
                &json_path,
                format!("format {:?}, expected {TRUTH_FORMAT:?}", json.format),
            ));
        }
        let file = ScenarioFile::parse(&json.scenario_toml, &json_path)?
            .with_overrides(Some(json.seed), Some(json.duration_s))?;
        let sim = Simulation::new(file)?;
        let loaded = Self {
            dir: dir.to_path_buf(),
            json,
            sim,
        };
        loaded.check_csv()?;
        Ok(loaded)
    }

    /// Compare the first and last rows of truth.csv (if present) with the
    /// recomputed truth.
    fn check_csv(&self) -> Result<(), SimError> {
        let path = self.dir.join(TRUTH_CSV);
        let Ok(file) = File::open(&path) else {
            return Ok(());
        };
        let mut reader = BufReader::new(file);
        let mut header = String::new();
        let mut first = String::new();
        // Every read is capped: a row is under 1 kB, and a device or a file
        // without newlines must not be read without end.
        for line in [&mut header, &mut first] {
            (&mut reader)
                .take(MAX_TRUTH_ROW_BYTES)
                .read_line(line)
                .map_err(io_error(&path, "reading"))?;
        }
        let mut file = reader.into_inner();
        let len = file.metadata().map_err(io_error(&path, "reading"))?.len();
        file.seek(SeekFrom::Start(len.saturating_sub(4096)))
            .map_err(io_error(&path, "reading"))?;
        let mut tail = String::new();
        file.take(4096)
            .read_to_string(&mut tail)
            .map_err(io_error(&path, "reading"))?;
        let last = tail.lines().last().unwrap_or("");
        for row in [first.trim_end(), last] {
            self.check_row(&path, row)?;
        }
        Ok(())
    }

    fn check_row(&self, path: &Path, row: &str) -> Result<(), SimError> {
        let fields: Vec<f64> = row.split(',').filter_map(|f| f.parse().ok()).collect();
        if fields.len() != CSV_COLUMNS.len() {
            return Err(truth_error(
                path,
                format!("row {row:?} does not have {} numbers", CSV_COLUMNS.len()),
            ));
        }
        let truth = self.sim.truth(fields[0]);
        let q = truth.q_inertial_to_body.into_inner();
        let diff = [
            q.w - fields[2],
            q.i - fields[3],
            q.j - fields[4],
            q.k - fields[5],
        ]
        .iter()
        .fold(0.0f64, |m, d| m.max(d.abs()));
        if diff > 1e-12 {
            return Err(truth_error(
                path,
                format!(
                    "does not match truth.json at t = {} s (quaternion differs by {diff:e}); \
                     regenerate the truth directory with this ads-sim",
                    fields[0]
                ),
            ));
        }
        Ok(())
    }
}
