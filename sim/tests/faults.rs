//! Fault injection end to end: the scenario files load, faults leave the
//! truth and every untouched frame exactly as in the clean run, runs are
//! reproducible, and truth.json lists what was injected.

#![allow(clippy::unwrap_used, clippy::float_cmp)]

use std::path::{Path, PathBuf};

use ads_sim::generate::{generate, GenerateOptions, SENSORS_LOG};
use ads_sim::scenario::ScenarioFile;
use ads_sim::simulation::Simulation;
use ads_sim::truth_files::{TruthJson, TRUTH_CSV, TRUTH_JSON};

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn quick_with(faults: Option<&str>) -> Simulation {
    let mut file = ScenarioFile::load(&scenarios().join("quick.toml")).unwrap();
    if let Some(name) = faults {
        file = file
            .with_faults_file(&scenarios().join("faults").join(name))
            .unwrap();
    }
    Simulation::new(file).unwrap()
}

fn run(sim: &Simulation) -> (tempfile::TempDir, Vec<String>, TruthJson) {
    let dir = tempfile::tempdir().unwrap();
    let options = GenerateOptions {
        progress: false,
        ..GenerateOptions::default()
    };
    generate(sim, dir.path(), &options).unwrap();
    let log = std::fs::read_to_string(dir.path().join(SENSORS_LOG)).unwrap();
    let json = std::fs::read_to_string(dir.path().join(TRUTH_JSON)).unwrap();
    let lines = log.lines().map(str::to_string).collect();
    (dir, lines, serde_json::from_str(&json).unwrap())
}

#[test]
fn every_fault_file_loads_and_faults_toml_uses_every_kind() {
    for entry in std::fs::read_dir(scenarios().join("faults")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let base = if name.contains("paper") {
            "paper.toml"
        } else {
            "quick.toml"
        };
        let file = ScenarioFile::load(&scenarios().join(base))
            .unwrap()
            .with_faults_file(&path)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(!file.scenario.faults.is_empty(), "{name}");
    }
    let f = ScenarioFile::load(&scenarios().join("faults.toml"))
        .unwrap()
        .scenario
        .faults;
    let sizes = [
        f.frame_loss.len(),
        f.crc_corruption.len(),
        f.duplicate.len(),
        f.reorder.len(),
        f.bus_silence.len(),
        f.error_frames.len(),
        f.imu_spike.len(),
        f.imu_gap.len(),
        f.imu_status.len(),
        f.star_outlier.len(),
        f.star_dropout.len(),
        f.star_loss_of_lock.len(),
        f.sensor_restart.len(),
        f.clock_step.len(),
    ];
    assert!(sizes.iter().all(|&n| n > 0), "{sizes:?}");
}

#[test]
fn a_spike_changes_one_frame_and_nothing_else_not_even_the_truth() {
    let (clean_dir, clean, clean_json) = run(&quick_with(None));
    let (fault_dir, faulty, json) = run(&quick_with(Some("imu-spike-100as.toml")));
    assert_eq!(clean.len(), faulty.len());
    let differing: Vec<(&String, &String)> =
        clean.iter().zip(&faulty).filter(|(a, b)| a != b).collect();
    // One sample, axis x: only its IMU_Increment_XY frame (id 100) differs.
    assert_eq!(differing.len(), 1, "{differing:?}");
    assert!(differing[0].1.contains(" 100#"), "{differing:?}");
    let truth_a = std::fs::read(clean_dir.path().join(TRUTH_CSV)).unwrap();
    let truth_b = std::fs::read(fault_dir.path().join(TRUTH_CSV)).unwrap();
    assert!(truth_a == truth_b, "truth.csv must not depend on faults");
    assert!(clean_json.faults.is_empty());
    assert_eq!(json.faults.len(), 1);
    let spike = &json.faults[0];
    assert_eq!((spike.class.as_str(), spike.hits), ("imu_spike", 1));
    // The first sample valid at or after 30 s is sample 3840 (30 s exactly).
    assert_eq!(spike.first_hit_s, Some(30.0));
    assert_eq!(json.seed, clean_json.seed);
}

#[test]
fn frame_loss_is_reproducible_and_near_its_rate_and_listed() {
    let (_a, first, json) = run(&quick_with(Some("imu-loss-10pct.toml")));
    let (_b, second, _) = run(&quick_with(Some("imu-loss-10pct.toml")));
    assert!(
        first == second,
        "same seed and faults must give the same log"
    );
    let (_c, clean, _) = run(&quick_with(None));
    let imu = |lines: &[String]| {
        lines
            .iter()
            .filter(|l| l.contains(" 100#") || l.contains(" 101#") || l.contains(" 102#"))
            .count()
    };
    let star = |lines: &[String]| lines.iter().filter(|l| l.contains(" 12")).count();
    let lost = imu(&clean) - imu(&first);
    let fraction = lost as f64 / imu(&clean) as f64;
    // 32 640 IMU frames, the 24 480 of the first 90 s lost at 10 %:
    // 0.075 of all, σ of the fraction ≈ 0.0015.
    assert!((fraction - 0.075).abs() < 0.006, "{fraction}");
    assert_eq!(star(&clean), star(&first), "star frames are not hit");
    let fault = &json.faults[0];
    assert_eq!(fault.class, "frame_loss");
    assert_eq!(fault.hits as usize, lost);
}

#[test]
fn a_restart_moves_the_sample_index_and_restarts_the_counters() {
    let (_a, clean, _) = run(&quick_with(None));
    let (_b, faulty, json) = run(&quick_with(Some("imu-restart-index-back.toml")));
    assert_eq!(clean.len(), faulty.len());
    let restart = &json.faults[0];
    assert_eq!(
        (restart.class.as_str(), restart.hits),
        ("sensor_restart", 1)
    );
    // Frames before the restart (60 s) are the clean ones.
    let first_change = clean.iter().zip(&faulty).position(|(a, b)| a != b).unwrap();
    let stamp = |l: &str| -> f64 { l[1..l.find(')').unwrap()].parse().unwrap() };
    let run_zero = 1_700_000_000.0 + 4250.0;
    let t = stamp(&faulty[first_change]) - run_zero;
    assert!((60.0..60.01).contains(&t), "{t}");
}

#[test]
fn score_windows_series_and_fault_effects_of_a_known_estimate() {
    use ads_gateway::can::candump::{LogReader, LogWriter};
    use ads_sim::fault_recovery::ErrorSample;
    use ads_sim::score::{score_log, score_records, FaultBaseline, ScoreOptions};
    use ads_sim::truth_files::TruthDir;
    use ads_sim::truth_outputs::{truth_output_frames, TruthOutputOptions};

    let (dir, _, _) = run(&quick_with(Some("imu-spike-100as.toml")));
    let truth = TruthDir::load(dir.path()).unwrap();
    // A known estimate: the truth with a constant 3-4-0 arcsec error (|δφ| = 5″).
    let options = TruthOutputOptions {
        attitude_error_arcsec: [3.0, 4.0, 0.0],
        ..TruthOutputOptions::default()
    };
    let frames = truth_output_frames(&truth.sim, &options).unwrap();
    let log_path = dir.path().join("outputs.log");
    let mut log = LogWriter::new(std::fs::File::create(&log_path).unwrap());
    for f in &frames {
        log.write_frame(f.timestamp(), "vcan0", &f.frame).unwrap();
    }
    log.flush().unwrap();
    let window = ScoreOptions {
        from_s: Some(40.0),
        to_s: Some(50.0),
        ..ScoreOptions::default()
    };
    let report = score_log(&truth, &log_path, &window).unwrap();
    // Outputs every 0.125 s valid in [40, 50]: 81 (both ends on the grid) or 80.
    assert!((80..=81).contains(&report.outputs), "{}", report.outputs);
    assert_eq!(report.series.len() as u64, report.outputs);
    assert!(report
        .series
        .iter()
        .all(|e| (40.0..=50.0).contains(&e.t_run)));
    assert_eq!(
        report.healthy.outputs + report.unhealthy.outputs,
        report.outputs
    );

    // Against a clean run at the same 5″: never over 2 × 5″, back at once.
    let whole = ScoreOptions::default();
    let plain = score_log(&truth, &log_path, &whole).unwrap();
    let clean_at = |level: f64| -> FaultBaseline {
        let clean = plain
            .series
            .iter()
            .map(|e| ErrorSample {
                t_run: e.t_run,
                attitude_norm_arcsec: level,
            })
            .collect();
        FaultBaseline::new(clean, whole.output_period_s, vec![])
    };
    let against = |baseline: &FaultBaseline| {
        let reader = LogReader::open(&log_path).unwrap();
        score_records(&truth, reader, &log_path, &whole, Some(baseline)).unwrap()
    };
    let report = against(&clean_at(5.0));
    let effect = &report.fault_effects[0];
    assert_eq!(effect.class, "imu_spike");
    let worst = effect.worst_attitude_error_after_arcsec.unwrap();
    // 5″ within the DBC quaternion resolution (2⁻³⁰ ≈ 0.0002″).
    assert!((worst - 5.0).abs() < 0.01, "{worst}");
    assert_eq!(effect.reconvergence_s, Some(0.0));
    assert!(effect.reconverged_in_time);
    let kept = report.outputs_kept.unwrap();
    assert_eq!((kept.kept, kept.expected), (plain.outputs, plain.outputs));
    // The truth-as-output log carries no status frames: silent all run.
    assert!(!report.status_cadence.at_1_hz);
    // A clean run at 1″: 5″ is over its 2″ bar to the end, never back.
    let report = against(&clean_at(1.0));
    assert_eq!(report.fault_effects[0].reconvergence_s, None);
    assert!(!report.fault_effects[0].reconverged_in_time);
}
