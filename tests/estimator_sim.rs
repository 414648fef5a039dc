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

mod sim_events;

use ads_gateway::estimator::attitude::rotation::rotation_vector_from_quaternion;
use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::types::{AttitudeOutput, Calibration, Mode};
use ads_gateway::units::ARCSEC;
use ads_sim::nees::{NeesAccumulator, NeesInput, NeesStats};
use ads_sim::simulation::Simulation;
use nalgebra::Vector3;
use sim_events::{estimator_for, events, Event};

/// paper.toml with another seed.
fn load(seed: u64) -> Simulation {
    sim_events::load("paper.toml", seed)
}
use std::path::Path;

/// T_p of the default configuration (8 Hz outputs).
const OUTPUT_PERIOD_S: f64 = 0.125;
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
    /// NEES of the attitude and bias against the outputs' own σ, as
    /// `ads-sim score` computes it from the frames (`sim/src/nees.rs`).
    nees: NeesStats,
}

struct RunResult {
    outputs: u64,
    expected_outputs: u64,
    all: Score,
    post: Score,
    /// Before the first accepted calibration (after the first 60 s).
    pre: Score,
    calibrations: Vec<Calibration>,
    alignment_error_arcsec: Option<Vector3<f64>>,
    scale_error_pct: Option<f64>,
}

fn score_output(score: &mut Score, o: &AttitudeOutput, sim: &Simulation, start: f64) {
    let truth = sim.truth(o.tov - start);
    let e = rotation_vector_from_quaternion(
        &(truth.q_inertial_to_body.inverse() * o.q_inertial_to_body),
    );
    let bias_error = o.bias_g - truth.bias_g;
    score.nees.add(
        &NeesInput {
            t_run: o.tov - start,
            mode: o.mode as u8,
            attitude_error: e.into(),
            attitude_sigma: Some(o.attitude_sigma_body.into()),
            bias_error: Some(bias_error.into()),
            bias_sigma: Some(o.bias_sigma_body.into()),
        },
        OUTPUT_PERIOD_S,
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
    score.bias.add(&bias_error);
}

fn run(seed: u64) -> RunResult {
    run_with(seed, EstimatorConfig::paper())
}

fn run_with(seed: u64, config: EstimatorConfig) -> RunResult {
    let sim = load(seed);
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    let mut est = estimator_for(&sim, config);
    let mut all = Score::default();
    let mut post = Score::default();
    let mut pre = Score::default();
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
                    "{:.3},{},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.4},{:.5},{:.6}",
                    o.tov - start,
                    o.mode as u8,
                    e.x,
                    e.y,
                    e.z,
                    b.x,
                    b.y,
                    b.z,
                    truth.omega_body.norm().to_degrees(),
                    o.attitude_sigma_body.x / ARCSEC,
                    o.bias_sigma_body.x / ARCSEC
                );
            }
            if o.tov - start < 60.0 {
                continue;
            }
            score_output(&mut all, &o, &sim, start);
            if calibrations.first().is_some_and(|c| o.tov >= c.accepted_at) {
                score_output(&mut post, &o, &sim, start);
            } else {
                score_output(&mut pre, &o, &sim, start);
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
        pre,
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

/// The paper's bars (§5, issue 4's must-show targets): alignment ≈3″,
/// scale ≈0.025 %, attitude 0.5″ astro-corrected and 30″ inertial-only, bias
/// 0.02″/s. Every estimator variant here meets them with a margin of 2-300×,
/// so they say only "paper parity"; [`within_today`] is what has teeth.
fn assert_paper_bars(r: &RunResult) {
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

/// Tolerances at ~2× the tuned observer's figures on paper.toml seeds 1-3
/// (worst axis, worst seed), today: `cargo test -p ads-gateway --test
/// estimator_sim paper_scenario -- --nocapture`.
mod today {
    /// Post-calibration astro-corrected attitude RMS: today 0.105″ (seed 3 z;
    /// seeds 1-3 0.088-0.105″).
    pub const POST_ASTRO_RMS_ARCSEC: f64 = 0.2;
    /// The same figure as the gain guard: near the optimum the RMS is flat
    /// in the gains (a 2× detuning either way costs only 15-27 % on the
    /// worst axis, see `detuned_observer_gains_break_todays_tolerances`), so
    /// the 2× tolerance above cannot see it; this bound sits 10 % above
    /// today's worst axis of seeds 1-3: 0.105″ (seed 3 z; seed 1 0.099″,
    /// seed 2 0.104″).
    pub const POST_ASTRO_RMS_GAIN_GUARD_ARCSEC: f64 = 0.115;
    /// Post-calibration astro-corrected rate RMS: today 0.039″/s (seeds 1, 3).
    pub const POST_RATE_RMS_ARCSEC_S: f64 = 0.08;
    /// Post-calibration bias RMS: today 0.0110″/s (seed 1 z; seeds 1-3
    /// 0.0050-0.0110″/s).
    pub const POST_BIAS_RMS_ARCSEC_S: f64 = 0.02;
    /// Post-calibration inertial-only attitude RMS: today 0.24″ (seed 3 z).
    pub const POST_INERTIAL_RMS_ARCSEC: f64 = 0.5;
    /// Largest inertial-only attitude error: today 0.5″ (seeds 1, 3 z).
    pub const POST_INERTIAL_MAX_ARCSEC: f64 = 1.0;
    /// Last calibration's alignment error: today 0.039″ (seed 1 x, z).
    pub const ALIGNMENT_ERROR_ARCSEC: f64 = 0.08;
    /// Last calibration's scale-factor error: today 0.00002 % (seed 2).
    pub const SCALE_ERROR_PCT: f64 = 0.00004;
}

/// Which of the [`today`] tolerances `r` breaks (empty: within all).
fn beyond_today(r: &RunResult) -> Vec<String> {
    let post = &r.post;
    let abs = |v: Option<Vector3<f64>>| v.map_or([f64::INFINITY; 3], |v| v.abs().into());
    let scale = r.scale_error_pct.map_or(f64::INFINITY, f64::abs);
    let figures = [
        (
            "post-cal astro attitude RMS",
            post.astro.rms(ARCSEC),
            today::POST_ASTRO_RMS_ARCSEC,
        ),
        (
            "post-cal astro attitude RMS (gain guard)",
            post.astro.rms(ARCSEC),
            today::POST_ASTRO_RMS_GAIN_GUARD_ARCSEC,
        ),
        (
            "post-cal astro rate RMS",
            post.rate_astro.rms(ARCSEC),
            today::POST_RATE_RMS_ARCSEC_S,
        ),
        (
            "post-cal bias RMS",
            post.bias.rms(ARCSEC),
            today::POST_BIAS_RMS_ARCSEC_S,
        ),
        (
            "post-cal inertial attitude RMS",
            post.inertial.rms(ARCSEC),
            today::POST_INERTIAL_RMS_ARCSEC,
        ),
        (
            "post-cal inertial attitude max",
            post.attitude_max_inertial,
            today::POST_INERTIAL_MAX_ARCSEC,
        ),
        (
            "alignment error",
            abs(r.alignment_error_arcsec),
            today::ALIGNMENT_ERROR_ARCSEC,
        ),
        ("scale error %", [scale; 3], today::SCALE_ERROR_PCT),
    ];
    figures
        .iter()
        .filter(|(_, figure, tolerance)| figure.iter().any(|f| f > tolerance))
        .map(|(what, figure, tolerance)| format!("{what} {figure:.4?} > {tolerance}"))
        .collect()
}

/// Issue 4's must-show targets on the paper scenario, seeds 1, 2, 3, and
/// issue 10's teeth: every figure within ~2× of today's ([`today`]).
#[test]
fn paper_scenario_three_seeds_meet_the_targets() {
    let results: Vec<_> = (1..=3).map(|seed| (seed, run(seed))).collect();
    for (seed, r) in &results {
        report(*seed, r);
    }
    for (seed, r) in &results {
        assert_paper_bars(r);
        let beyond = beyond_today(r);
        assert!(beyond.is_empty(), "seed {seed}: {beyond:#?}");
    }
}

/// The tolerances catch a detuned observer: with both gains ×2 or ×0.5
/// (`observer.gain_scale`), seeds 1 and 2 each break one of [`today`]; only
/// the gain guard does. today (`cargo test -p ads-gateway --test
/// estimator_sim detuned -- --nocapture`), post-calibration astro RMS per
/// axis against tuned (0.098, 0.099, 0.097)″ and (0.102, 0.088, 0.104)″:
/// ×2 (0.122, 0.126, 0.121)″ and (0.129, 0.121, 0.127)″, every axis worse;
/// ×0.5 (0.090, 0.099, 0.121)″ and (0.090, 0.070, 0.132)″: x and y as good
/// or better (the design bias random walk, 1e-3″/s^1.5, is 10× the
/// scenario's), z worse. Bias, rate, inertial and calibration figures stay
/// inside their 2× tolerances either way.
///
/// Not repeated for the MEKF, whose noise tuning barely moves it: its σ_u
/// ×2 or ×0.5 moves the worst axis of the 6-state filter (σ_u 3e-4) from
/// 0.096″ to 0.096″/0.101″ on seed 1 and from 0.098″ to 0.099″/0.104″ on
/// seed 2, and leaves the 9-state filter's (σ_u 1e-4) at 0.102″ on both;
/// its star-tracker σ ×2 or ×0.5 also changes the calibration (the post-
/// calibration phase shrinks from 11095 outputs to 9975 or 5020 on seed 1),
/// so it is no clean detuning.
#[test]
fn detuned_observer_gains_break_todays_tolerances() {
    for seed in [1, 2] {
        for gain_scale in [2.0, 0.5] {
            let mut config = EstimatorConfig::paper();
            config.observer.gain_scale = gain_scale;
            let r = run_with(seed, config);
            report(seed, &r);
            let beyond = beyond_today(&r);
            println!("seed {seed}, gains x{gain_scale}: beyond today's tolerances: {beyond:#?}");
            assert!(
                !beyond.is_empty(),
                "seed {seed}: gains x{gain_scale} pass every tolerance"
            );
        }
    }
}

/// The MEKF tuned to a bias random walk `rw` (arcsec/s^1.5), with or without
/// its bias-rate state.
fn mekf_config(rw: f64, bias_rate: bool) -> EstimatorConfig {
    let mut c = EstimatorConfig {
        kind: ads_gateway::estimator::config::EstimatorKind::Mekf,
        ..EstimatorConfig::paper()
    };
    c.mekf.bias_random_walk_arcsec_per_s_per_sqrt_s = Some(rw);
    if !bias_rate {
        c.mekf
            .bias_acceleration_random_walk_arcsec_per_s2_per_sqrt_s = Some(0.0);
        c.mekf.initial_bias_rate_sigma_arcsec_per_s2 = 0.0;
    }
    c
}

/// The default MEKF with its astro-corrected outputs blended half-way to the
/// calibration filter's attitude: `examples/mekf-blend.toml`, the file the
/// README's blend figures are replayed with (`scripts/floor-gap` row 1h).
fn blended_default() -> EstimatorConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/mekf-blend.toml");
    ads_gateway::gateway::config::GatewayConfig::load(&path)
        .unwrap()
        .estimator
}

/// The 9-state MEKF with the calibration filter's estimate put in use at
/// every 5 % improvement, judged every second (row 1d of `scripts/floor-gap`,
/// the best of README "Observer or MEKF, against the analytic floor", but
/// with the bias-rate prior at its default 1e-3 where floor-gap has 1e-4).
fn mekf_live_calibration() -> EstimatorConfig {
    let mut c = mekf_config(1e-4, true);
    c.calibration.filter_improvement_factor = 1.05;
    c.calibration.attempt_interval_s = Some(1.0);
    c
}

/// The observer and the MEKF on the same frames (issue 10), against the
/// analytic floor of the scenario's sensors: post-calibration astro-corrected
/// attitude RMS per axis, and the NEES of each filter's own σ.
///
/// `cargo test -p ads-gateway --test estimator_sim observer_and_mekf -- --nocapture`
#[test]
fn observer_and_mekf_side_by_side_against_the_floor() {
    use ads_gateway::estimator::mekf::NoiseFloor;
    // The scenario's sensors: the floor uses its bias random walk (1e-4).
    let mut sensors = EstimatorConfig::paper();
    sensors.imu.bias_random_walk_arcsec_per_s_per_sqrt_s = 1e-4;
    let floor = NoiseFloor::from_config(&sensors);
    let floor_arcsec = floor.attitude_sigma_mean / ARCSEC;
    println!(
        "floor (Farrenkopf, paper sensors): posterior {:.4}, interval RMS {floor_arcsec:.4} arcsec per axis",
        floor.attitude_sigma_posterior / ARCSEC,
    );
    let variants = [
        ("observer", EstimatorConfig::paper()),
        ("mekf 6-state, sigma_u 3e-4", mekf_config(3e-4, false)),
        ("mekf 9-state, sigma_u 1e-4", mekf_config(1e-4, true)),
        ("mekf 9-state, live calibration", mekf_live_calibration()),
        // Row 1g of `scripts/floor-gap`: the orbit-harmonic bias model, σ_a
        // 1e-8, the calibration judged every second at 5 % improvement.
        (
            "mekf default: 12-state orbit harmonic, live calibration",
            EstimatorConfig::default(),
        ),
        // Row 1h: the default's outputs blended half-way to the calibration
        // filter's attitude (`examples/mekf-blend.toml`).
        ("mekf default, blended (w 0.5)", blended_default()),
    ];
    let mut worst_ratio = [0.0f64; 6];
    for seed in 1..=3 {
        for (v, (name, config)) in variants.iter().enumerate() {
            let r = run_with(seed, config.clone());
            assert_paper_bars(&r);
            let rms = r.post.astro.rms(ARCSEC);
            let worst = rms.iter().cloned().fold(0.0, f64::max);
            worst_ratio[v] = worst_ratio[v].max(worst / floor_arcsec);
            println!(
                "seed {seed} {name}: post-cal astro RMS {rms:.4?} arcsec ({} outputs), worst/floor {:.2}",
                r.post.astro.n,
                worst / floor_arcsec,
            );
        }
    }
    for (v, (name, _)) in variants.iter().enumerate() {
        println!(
            "{name}: worst axis/floor {:.2} over seeds 1-3",
            worst_ratio[v]
        );
    }
    // today (seeds 1-3, worst axis, the command above): observer 1.55x the
    // floor, 6-state MEKF 1.48x, 9-state MEKF 1.49x, 9-state with the live
    // calibration 1.44x, the orbit-harmonic one with it (the default)
    // 1.34x, the default blended with the calibration filter's attitude
    // 1.29x (seed 2 x, 0.0878″): the bar of 1.3x is met by the
    // blend alone, and narrowly.
    for ratio in worst_ratio {
        assert!(ratio < 2.2, "{worst_ratio:?}");
    }
    let (unblended, blended) = (worst_ratio[4], worst_ratio[5]);
    assert!(blended < unblended, "{worst_ratio:?}");
    assert!(blended <= 1.3, "{worst_ratio:?}");
}

fn print_nees(name: &str, phase: &str, stats: &NeesStats) {
    let r = stats.report();
    for (class, f) in [
        ("attitude astro", r.attitude_astro),
        ("attitude inertial", r.attitude_inertial),
        ("bias astro", r.bias_astro),
        ("bias inertial", r.bias_inertial),
    ] {
        match f {
            Some(f) => println!(
                "{name} {phase} {class}: NEES mean {:.2} over {} outputs; {:.2?} over {} 30-s samples, 95 % bounds {:.2?}, inside {:?}",
                f.mean_all, f.outputs, f.mean, f.samples, f.bounds_95, f.inside
            ),
            None => println!("{name} {phase} {class}: no outputs"),
        }
    }
}

fn grid_mean_and_bounds(accumulator: &NeesAccumulator) -> (f64, [f64; 2]) {
    let f = accumulator.report().unwrap();
    (f.mean.unwrap(), f.bounds_95.unwrap())
}

/// Issue 10: the mean NEES of each estimator's own σ lies inside its χ² 95 %
/// bounds on the paper scenario (seeds 1-3 pooled), per phase and class
/// (attitude and bias, astro-corrected and inertial-only).
///
/// Bounds (derivation in `sim/src/nees.rs`): ε = Σ_k (e_k/σ_k)² of one
/// output is χ²(3) when the covariance is honest. Outputs are 8 Hz but the
/// attitude error is correlated over ≈ 10-20 s (ρ ≤ 0.2 at 30 s, so ρ² ≤
/// 0.04 for ε), so only the outputs nearest a fixed 30-s grid of run time
/// count as independent samples: with n of them the mean is χ²(3n)/n and its
/// bounds are the 2.5 %/97.5 % quantiles of χ²(3n) over n. A grid fixed in
/// time, not "30 s after the last sample", so that the first outputs after
/// each maneuver are not preferentially picked.
///
/// What makes the σ honest: the observer reports the error covariance of
/// the filter as it runs, not its gains' design covariance
/// (`src/estimator/attitude/observer_error_covariance.rs`); the residual
/// calibration error enters per axis from the calibration's own σ
/// (`src/estimator/imu/turn_error.rs`); the bias forecast's slope error is
/// charged while b̂ follows it (without it the post-calibration bias NEES
/// was 4.4, 11-17 in the first 10 s after a maneuver); the attitude σ is the
/// variance at the output's time of validity through the output filter
/// (`src/estimator/output/output_covariance.rs`); the bias σ includes the
/// scale/misalignment error the bias estimate absorbed.
///
/// Found (30-s grid, seeds 1-3 pooled; before this model in brackets):
/// observer pre-cal attitude astro 4.00 in [1.98, 4.23] (3.19), bias 2.34
/// (0.65); post-cal attitude astro 2.84 in [2.61, 3.41] (2.44), inertial
/// 4.05 in [1.78, 4.54] (0.55), bias astro 3.01 (0.87), inertial 1.99 (1.01).
/// The MEKF reports the error covariance of the filter as it runs, with the
/// residual calibration and (6-state) the thermal bias ramp as consider
/// parameters (`src/estimator/mekf/consider_covariance.rs`); the figures
/// with the per-axis variances it reported before in brackets.
/// MEKF 6-state (σ_u 3e-4): pre-cal attitude 2.13 (4.34), bias 2.52
/// (2.39); post-cal attitude astro 2.79 (3.23), inertial 4.41 (5.10), bias
/// astro 2.58 (3.23), inertial 3.01 (3.00). MEKF 9-state (σ_u 1e-4):
/// pre-cal attitude 2.28 (4.16), bias 2.51 (2.39); post-cal attitude astro
/// 2.91 (3.29), inertial 4.22 (4.23), bias astro 2.88 (3.71), inertial 2.80
/// (2.33). One is off its bounds and pinned in `NOT_CONSISTENT`. (6-state
/// bias astro 2.55, 9-state attitude astro 2.90 and bias astro 2.79 before
/// successive calibrations were carried as nested estimates,
/// `ConsiderCovariance::replace_calibration`.)
///
/// `cargo test -p ads-gateway --test estimator_sim nees -- --nocapture`
#[test]
fn nees_lies_inside_its_chi_square_bounds_for_both_estimators() {
    let variants = [
        ("observer", EstimatorConfig::paper()),
        ("mekf 6-state, sigma_u 3e-4", mekf_config(3e-4, false)),
        ("mekf 9-state, sigma_u 1e-4", mekf_config(1e-4, true)),
        ("mekf default", EstimatorConfig::default()),
        ("mekf default, blended (w 0.5)", blended_default()),
    ];
    // (variant, phase, class, pinned range of the mean): the classes that
    // are not consistent yet, pinned within ~2x of the figure found.
    const NOT_CONSISTENT: &[(&str, &str, &str, (f64, f64))] = &[
        // today: 2.58 against [2.61, 3.41] estimator alone (2.90, inside,
        // through the bus, `scripts/paper-figures`, where the bias
        // quantisation enters error and σ alike): the bias σ is ~7 % high
        // (2.55 before nested calibrations). About a third of its variance is the lag
        // behind the thermal ramp the error covariance considers at
        // `compensation.error_bias_ramp_arcsec_per_s2` = 4e-5″/s² per axis, above the
        // ≈ 3.5e-5 RMS of the scenario's sinusoid over its 1800 s (at 3.5e-5
        // the bus figure was 3.17, but the inertial attitude 4.71,
        // out of [1.78, 4.54]; the key is left as configured).
        (
            "mekf 6-state, sigma_u 3e-4",
            "post-cal",
            "bias astro",
            (2.2, 2.9),
        ),
        // today: the default (12-state orbit harmonic, the calibration
        // judged every second) 2.53 against [2.61, 3.41] estimator alone
        // (2.66, inside, through the bus, `scripts/paper-figures`): its bias
        // σ ~8 % high, as the 6-state filter's (README "Observer or MEKF";
        // over seeds 4-8 and 9041 through the bus, `scripts/floor-gap` row
        // 1g, the pooled figure is below its bounds too).
        ("mekf default", "post-cal", "bias astro", (2.2, 2.9)),
        // The blend changes the attitude and its σ, not the bias: 2.53 as
        // the default's. Its pre-calibration attitude is 2.34 in [1.98,
        // 4.23] with the blend's own σ (1.08 with the MEKF's).
        (
            "mekf default, blended (w 0.5)",
            "post-cal",
            "bias astro",
            (2.2, 2.9),
        ),
    ];
    let mut failures = Vec::new();
    for (name, config) in variants {
        let mut pre = NeesStats::default();
        let mut post = NeesStats::default();
        for seed in 1..=3 {
            let r = run_with(seed, config.clone());
            pre.merge(&r.pre.nees);
            post.merge(&r.post.nees);
        }
        print_nees(name, "pre-cal", &pre);
        print_nees(name, "post-cal", &post);
        for (phase, stats) in [("pre-cal", &pre), ("post-cal", &post)] {
            for (class, accumulator) in [
                ("attitude astro", &stats.attitude_astro),
                ("attitude inertial", &stats.attitude_inertial),
                ("bias astro", &stats.bias_astro),
                ("bias inertial", &stats.bias_inertial),
            ] {
                // No inertial-only output before the first calibration: the
                // calibration phase has no maneuver.
                if accumulator.report().is_none() {
                    continue;
                }
                let (mean, [low, high]) = grid_mean_and_bounds(accumulator);
                let known = NOT_CONSISTENT
                    .iter()
                    .find(|(v, p, c, _)| *v == name && *p == phase && *c == class);
                match known {
                    Some((_, _, _, (lo, hi))) => assert!(
                        (*lo..=*hi).contains(&mean),
                        "{name} {phase} {class}: {mean:.2} off its pinned range"
                    ),
                    None if !(low..=high).contains(&mean) => failures.push(format!(
                        "{name} {phase} {class} NEES {mean:.2} outside [{low:.2}, {high:.2}]"
                    )),
                    None => {}
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
