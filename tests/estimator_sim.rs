//! End-to-end estimator test on the paper scenario, without the bus: the
//! simulator's own truth and sensor models (`ads-sim`: exact increments by
//! quadrature, the same noise streams and quantisation with carry as its
//! sensor stream, the same star-tracker model) feed the core directly, in bus
//! arrival order, and the outputs are scored against the analytic truth at
//! their times of validity the way `ads-sim score` does (body-frame error
//! rotation vectors; "astro" = mode AstroCorrected, "inertial" = InertialOnly;
//! the first 60 s left out; `post_calibration` = after the first accepted
//! calibration).
//!
//! Three seeds of the 1800-s run take about a second. The figures are
//! printed with `cargo test -p ads-gateway --test estimator_sim -- --nocapture`;
//! `ESTIMATOR_SIM_DUMP=DIR` also writes the per-output errors as CSV.
//!
//! This is the estimator alone; the same figures through the bus (generate →
//! replay → score) also include the DBC quantisation of the outputs and the
//! sensor assembly.
#![allow(clippy::unwrap_used)]

use ads_gateway::estimator::attitude::rotation::rotation_vector_from_quaternion;
use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::{
    AttitudeOutput, Calibration, ImuSample, ImuStatus, Mode, StarMeasurement,
};
use ads_sim::imu_model::{increment_noise_arcsec, IncrementQuantizer};
use ads_sim::scenario::ScenarioFile;
use ads_sim::simulation::{
    rng_stream, Simulation, STREAM_IMU_NOISE, STREAM_STAR_NOISE, STREAM_STAR_TIMING,
};
use nalgebra::Vector3;
use std::path::Path;

use ads_gateway::units::ARCSEC;
/// DBC resolution of the increments (dbc/ads.dbc: 5e-5 arcsec).
const INCREMENT_LSB_ARCSEC: f64 = 5e-5;

enum Event {
    Imu(ImuSample),
    Star(StarMeasurement),
}

fn load(seed: u64) -> Simulation {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("sim/scenarios/paper.toml");
    let mut file = ScenarioFile::load(&path).unwrap();
    file.scenario.seed = seed;
    Simulation::new(file).unwrap()
}

/// The sensor data of the run in bus-arrival order.
fn events(sim: &Simulation) -> Vec<(f64, Event)> {
    let scenario = sim.scenario();
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    let mut imu_noise = rng_stream(sim.seed(), STREAM_IMU_NOISE);
    let mut star_noise = rng_stream(sim.seed(), STREAM_STAR_NOISE);
    let mut star_timing = rng_stream(sim.seed(), STREAM_STAR_TIMING);
    let mut quantizer = IncrementQuantizer::new(INCREMENT_LSB_ARCSEC, scenario.imu.quantize);
    let mut list = Vec::new();
    for n in 1..=sim.imu_sample_count() {
        let exact = sim.imu.exact_increment(&sim.trajectory, &sim.bias, n);
        let noise = increment_noise_arcsec(&sim.imu, &mut imu_noise);
        let raw = quantizer.quantize([0, 1, 2].map(|k| exact[k] / ARCSEC + noise[k]));
        let dtheta_g = Vector3::from(raw.map(|r| r as f64 * INCREMENT_LSB_ARCSEC * ARCSEC));
        let t_run = sim.imu.sample_time(n);
        list.push((
            t_run + scenario.imu.latency_s,
            Event::Imu(ImuSample {
                seq: n,
                tov: start + t_run,
                dtheta_g,
                status: ImuStatus::Ok,
            }),
        ));
    }
    for k in 0..sim.star_tracker.count(sim.duration()) {
        let m = sim.star_tracker.measure(
            k,
            &sim.trajectory,
            sim.vehicle_start_us(),
            &mut star_noise,
            &mut star_timing,
        );
        list.push((
            m.t_run + scenario.star_tracker.latency_s,
            Event::Star(StarMeasurement {
                tov: m.tov_vehicle_us as f64 * 1e-6,
                q_inertial_to_sensor: m.q_measured,
                valid: m.valid,
                num_stars: m.num_stars,
            }),
        ));
    }
    list.sort_by(|a, b| a.0.total_cmp(&b.0));
    list
}

fn estimator_for(sim: &Simulation) -> Estimator {
    let mut config = EstimatorConfig::default();
    let orbit = &sim.scenario().orbit;
    config.orbit.altitude_km = orbit.altitude_km;
    config.orbit.inclination_deg = orbit.inclination_deg;
    config.orbit.raan_deg = orbit.raan_deg;
    config.orbit.arg_latitude_deg = orbit.arg_latitude_deg;
    config.orbit.epoch_s = 0.0;
    Estimator::new(config).unwrap()
}

#[derive(Debug, Default, Clone, Copy)]
struct Rms {
    sum: [f64; 3],
    n: u64,
}

impl Rms {
    fn add(&mut self, e: &Vector3<f64>) {
        for k in 0..3 {
            self.sum[k] += e[k] * e[k];
        }
        self.n += 1;
    }
    fn rms(&self, unit: f64) -> [f64; 3] {
        self.sum.map(|s| (s / self.n.max(1) as f64).sqrt() / unit)
    }
}

#[derive(Debug, Default)]
struct Score {
    astro: Rms,
    inertial: Rms,
    bias: Rms,
    rate_astro: Rms,
    attitude_max_inertial: [f64; 3],
}

struct RunResult {
    outputs: u64,
    expected_outputs: u64,
    all: Score,
    post: Score,
    calibrations: Vec<Calibration>,
    alignment_error_arcsec: Option<Vector3<f64>>,
    scale_error_pct: Option<f64>,
}

fn score_output(score: &mut Score, o: &AttitudeOutput, sim: &Simulation, start: f64) {
    let truth = sim.truth(o.tov - start);
    let e = rotation_vector_from_quaternion(
        &(truth.q_inertial_to_body.inverse() * o.q_inertial_to_body),
    );
    match o.mode {
        Mode::AstroCorrected => {
            score.astro.add(&e);
            score.rate_astro.add(&(o.omega_body - truth.omega_body));
        }
        Mode::InertialOnly => {
            score.inertial.add(&e);
            for k in 0..3 {
                score.attitude_max_inertial[k] =
                    score.attitude_max_inertial[k].max(e[k].abs() / ARCSEC);
            }
        }
        _ => {}
    }
    score.bias.add(&(o.bias_g - truth.bias_g));
}

fn run(seed: u64) -> RunResult {
    let sim = load(seed);
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    let mut est = estimator_for(&sim);
    let mut all = Score::default();
    let mut post = Score::default();
    let mut calibrations = Vec::new();
    let mut outputs = 0;
    // ESTIMATOR_SIM_DUMP=DIR writes one CSV of errors per seed (diagnostics).
    let mut dump = std::env::var_os("ESTIMATOR_SIM_DUMP").and_then(|dir| {
        std::fs::File::create(Path::new(&dir).join(format!("errors_seed{seed}.csv")))
            .ok()
            .map(std::io::BufWriter::new)
    });
    for (_, event) in events(&sim) {
        match event {
            Event::Imu(s) => est.handle_imu(s),
            Event::Star(m) => est.handle_star(m),
        }
        if let Some(c) = est.poll_calibration() {
            calibrations.push(c);
        }
        while let Some(o) = est.poll_output() {
            outputs += 1;
            if let Some(dump) = dump.as_mut() {
                use std::io::Write;
                let truth = sim.truth(o.tov - start);
                let e = rotation_vector_from_quaternion(
                    &(truth.q_inertial_to_body.inverse() * o.q_inertial_to_body),
                ) / ARCSEC;
                let b = (o.bias_g - truth.bias_g) / ARCSEC;
                let _ = writeln!(
                    dump,
                    "{:.3},{},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.4}",
                    o.tov - start,
                    o.mode as u8,
                    e.x,
                    e.y,
                    e.z,
                    b.x,
                    b.y,
                    b.z,
                    truth.omega_body.norm().to_degrees()
                );
            }
            if o.tov - start < 60.0 {
                continue;
            }
            score_output(&mut all, &o, &sim, start);
            if calibrations.first().is_some_and(|c| o.tov >= c.accepted_at) {
                score_output(&mut post, &o, &sim, start);
            }
        }
    }
    let truth_misalignment = Vector3::from(sim.scenario().imu.misalignment_arcsec) * ARCSEC;
    let truth_scale = sim.scenario().imu.scale_error;
    let last = calibrations.last();
    println!("seed {seed}: {:#?}", est.stats());
    RunResult {
        outputs,
        expected_outputs: (sim.duration() * 8.0) as u64,
        all,
        post,
        alignment_error_arcsec: last
            .map(|c| (Vector3::from(c.misalignment) - truth_misalignment) / ARCSEC),
        scale_error_pct: last.map(|c| (c.scale_error - truth_scale) * 100.0),
        calibrations,
    }
}

fn report(seed: u64, r: &RunResult) {
    println!(
        "seed {seed}: outputs {}/{}; calibrations {} (first at {:?} s vehicle)",
        r.outputs,
        r.expected_outputs,
        r.calibrations.len(),
        r.calibrations.first().map(|c| c.accepted_at)
    );
    println!(
        "  last calibration: alignment error {:.3?} arcsec, scale error {:.5?} %",
        r.alignment_error_arcsec, r.scale_error_pct
    );
    for (name, s) in [("all", &r.all), ("post_calibration", &r.post)] {
        println!(
            "  {name}: attitude RMS astro {:.3?} ({} outputs), inertial {:.2?} ({}), inertial max {:.1?} arcsec; \
             rate RMS astro {:.3?} arcsec/s; bias RMS {:.4?} arcsec/s",
            s.astro.rms(ARCSEC),
            s.astro.n,
            s.inertial.rms(ARCSEC),
            s.inertial.n,
            s.attitude_max_inertial,
            s.rate_astro.rms(ARCSEC),
            s.bias.rms(ARCSEC)
        );
    }
}

fn assert_targets(r: &RunResult) {
    assert!(r.outputs as f64 >= 0.999 * r.expected_outputs as f64);
    let alignment = r.alignment_error_arcsec.unwrap();
    assert!(
        alignment.iter().all(|e| e.abs() <= 3.0),
        "alignment {alignment:?}"
    );
    assert!(r.scale_error_pct.unwrap().abs() <= 0.025);
    let post = &r.post;
    assert!(
        post.astro.rms(ARCSEC).iter().all(|&e| e <= 0.5),
        "{:?}",
        post.astro.rms(ARCSEC)
    );
    assert!(
        post.bias.rms(ARCSEC).iter().all(|&e| e <= 0.02),
        "{:?}",
        post.bias.rms(ARCSEC)
    );
    assert!(
        post.inertial.rms(ARCSEC).iter().all(|&e| e <= 30.0),
        "{:?}",
        post.inertial.rms(ARCSEC)
    );
}

/// Issue 4's must-show targets on the paper scenario, seeds 1, 2, 3.
#[test]
fn paper_scenario_three_seeds_meet_the_targets() {
    let results: Vec<_> = (1..=3).map(|seed| (seed, run(seed))).collect();
    for (seed, r) in &results {
        report(*seed, r);
    }
    for (_, r) in &results {
        assert_targets(r);
    }
}
