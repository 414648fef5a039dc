//! The calibration filter (an MEKF augmented with the gyro calibration,
//! `estimator::calibration::augmented_filter`, `calibration.method =
//! "filter"`) through the core, on the simulator's paper scenario, on its
//! scans without holds, and with a full gyro matrix. Figures:
//! `cargo test -p ads-gateway --test estimator_calibration_filter -- --nocapture`.
#![allow(clippy::unwrap_used)]

mod sim_events;

use ads_gateway::estimator::calibration::augmented_filter::CalibrationFilter;
use ads_gateway::estimator::calibration::filter_input::FilterInput;
use ads_gateway::estimator::calibration::gyro_model::{from_row_major, GyroMatrix, GyroModel};
use ads_gateway::estimator::config::{CalibrationMethod, EstimatorConfig};
use ads_gateway::estimator::imu::compensation::Compensation;
use ads_gateway::estimator::types::Calibration;
use ads_gateway::units::ARCSEC;
use ads_sim::simulation::Simulation;
use nalgebra::{Matrix3, Vector3};
use sim_events::*;

fn truth(sim: &Simulation) -> (Vector3<f64>, f64) {
    (
        Vector3::from(sim.scenario().imu.misalignment_arcsec) * ARCSEC,
        sim.scenario().imu.scale_error,
    )
}

/// Δ error (arcsec), m error (%), and Δ error in units of its reported σ.
fn errors(c: &Calibration, sim: &Simulation) -> (Vector3<f64>, f64, Vector3<f64>) {
    let (delta, m) = truth(sim);
    let error = Vector3::from(c.misalignment) - delta;
    let sigma = Vector3::from(c.uncertainty.unwrap().misalignment_sigma);
    (
        error / ARCSEC,
        (c.scale_error - m) * 100.0,
        error.component_div(&sigma),
    )
}

/// Issue 11's must-show on paper.toml seeds 1-3: alignment ≤ 0.1″ per axis
/// and scale ≤ 0.00005 % at the end of the run, more than one calibration
/// accepted, errors consistent with the reported σ.
#[test]
fn paper_scenario_calibrates_near_the_information_limit_repeatedly() {
    for seed in 1..=3 {
        let sim = load("paper.toml", seed);
        let accepted = calibrations(&sim, EstimatorConfig::paper(), &Matrix3::identity());
        for c in &accepted {
            let (e, m, z) = errors(c, &sim);
            let u = c.uncertainty.unwrap();
            println!(
                "seed {seed} #{} at {:.0} s: Δ error {e:.3?}″ ({z:.1?} σ), σ {:.3?}″, m error {m:.6} % (σ {:.6} %), worst σ {:.3}″",
                c.count,
                c.accepted_at - sim.vehicle_start_us() as f64 * 1e-6,
                Vector3::from(u.misalignment_sigma) / ARCSEC,
                u.scale_error_sigma * 100.0,
                u.worst_sigma / ARCSEC
            );
        }
        // Found: 4 accepted per seed (σ_worst 0.5″ → halved three times).
        assert!(accepted.len() >= 3, "{}", accepted.len());
        let (e, m, z) = errors(accepted.last().unwrap(), &sim);
        // today (seeds 1-3): worst axis 0.039″, scale ≤ 0.00002 % (`cargo test -p ads-gateway
        // --test estimator_calibration_filter -- --nocapture`).
        assert!(e.iter().all(|v| v.abs() <= 0.08), "{e:?}");
        assert!(m.abs() <= 0.00004, "{m}");
        // Consistent σ: found |z| ≤ 1.2.
        assert!(z.iter().all(|v| v.abs() <= 3.0), "{z:?}");
    }
}

/// Calibration progress before the first acceptance (what
/// `ADS_CalibLive` 1 sends): the filter's σ_worst starts at its largest
/// prior σ, only falls (a constant calibration: P_cc has no process noise
/// and every update shrinks it), crosses the observability limit before
/// the first acceptance, and is no longer reported once a calibration is
/// in use.
#[test]
fn calibration_progress_falls_from_the_prior_to_the_first_acceptance() {
    let sim = load("paper.toml", 1);
    let config = EstimatorConfig::paper();
    let prior = config
        .compensation
        .scale_sigma_uncalibrated
        .max(config.compensation.misalignment_sigma_uncalibrated_arcsec * ARCSEC);
    let limit = config.calibration.filter_max_sigma_arcsec * ARCSEC;
    let mut est = estimator_for(&sim, config);
    let mut trace = Vec::new();
    let mut accepted = None;
    for (t, event) in events(&sim) {
        match event {
            Event::Imu(s) => est.handle_imu(s),
            Event::Star(m) => est.handle_star(m),
        }
        if let Some(c) = est.poll_calibration() {
            accepted = Some((t, c));
            break;
        }
        while est.poll_output().is_some() {}
        trace.push(est.calibration_progress().unwrap());
    }
    let (t_accept, c) = accepted.unwrap();
    let accepted_worst = c.uncertainty.unwrap().worst_sigma;
    let first = trace.first().unwrap();
    approx::assert_relative_eq!(first.worst_sigma, prior, max_relative = 1e-12);
    for pair in trace.windows(2) {
        assert!(
            pair[1].worst_sigma <= pair[0].worst_sigma * (1.0 + 1e-9),
            "{:?}",
            pair
        );
    }
    assert!(trace
        .iter()
        .all(|p| p.observable == (p.worst_sigma <= limit)));
    let at_100s = trace[trace.len() * 100 / t_accept as usize].worst_sigma;
    let last = trace.last().unwrap();
    println!(
        "progress: σ_worst {:.1}″ at the start, {:.2}″ near 100 s, {:.3}″ just before the first acceptance ({t_accept:.1} s), accepted with {:.3}″; observable for {} events before it",
        first.worst_sigma / ARCSEC,
        at_100s / ARCSEC,
        last.worst_sigma / ARCSEC,
        accepted_worst / ARCSEC,
        trace.iter().filter(|p| p.observable).count()
    );
    assert!(accepted_worst <= limit && accepted_worst <= last.worst_sigma * (1.0 + 1e-9));
    // today (seed 1): 1190.9″ at the start, 3.28″ near 100 s, 0.452″ at 220 s (`cargo test -p ads-gateway
    // --test estimator_calibration_filter progress -- --nocapture`).
    assert!(
        (1.6..=6.6).contains(&(at_100s / ARCSEC)),
        "{}",
        at_100s / ARCSEC
    );
    assert_eq!(est.calibration_progress(), None);
}

/// Scans without a hold: the paper's method (bias frozen during a hold)
/// never calibrates; the filter does, because it estimates the bias; with
/// its bias frozen at the start (prior σ and random walk ≈ 0) it is far off.
#[test]
fn without_holds_only_an_estimated_bias_calibrates() {
    let sim = scans_without_holds(1);
    let mut quest = EstimatorConfig::paper();
    quest.calibration.method = CalibrationMethod::Quest;
    assert!(calibrations(&sim, quest, &Matrix3::identity()).is_empty());
    let accepted = calibrations(&sim, EstimatorConfig::paper(), &Matrix3::identity());
    let (e, m, _) = errors(accepted.last().unwrap(), &sim);
    println!(
        "no holds, filter: {} accepted, Δ error {e:.3?}″, m error {m:.6} %",
        accepted.len()
    );
    // today: worst axis 0.128″, 0.00008 % at 600 s (`cargo test -p ads-gateway --test
    // estimator_calibration_filter -- --nocapture`).
    assert!(e.iter().all(|v| v.abs() <= 0.26), "{e:?}");
    assert!(m.abs() <= 0.00015, "{m}");

    let config = EstimatorConfig::paper();
    let mut frozen = config.calibration_filter_tuning();
    frozen.initial_bias_sigma = 1e-6 * ARCSEC;
    frozen.noise.rate_random_walk = 1e-9 * ARCSEC;
    let mut input = FilterInput::new(
        CalibrationFilter::new(GyroModel::Paper, frozen, &config.star_tracker.star_heads()),
        sim.scenario().imu.period_s,
    );
    for (_, event) in events(&sim) {
        match event {
            Event::Imu(s) => input.push_imu(s.tov, &s.dtheta_g),
            Event::Star(m) if m.valid => input.push_star(m.tov, m.head, &m.q_inertial_to_sensor),
            Event::Star(_) => {}
        }
    }
    let (delta, _) = truth(&sim);
    let frozen_error = (input.filter.gyro().misalignment - delta) / ARCSEC;
    println!("no holds, bias frozen: Δ error {frozen_error:.3?}″");
    // Found: worst axis ≈ 10× the estimated-bias figure.
    assert!(
        frozen_error.amax() >= 3.0 * e.amax(),
        "{frozen_error:?} vs {e:?}"
    );
}

/// The full model (9 parameters) on paper.toml seed 1 with per-axis scale
/// errors and non-orthogonality added: M = (I + D + L)(1 + m)S^Δ.
#[test]
fn full_model_recovers_per_axis_scale_and_nonorthogonality() {
    let sim = load("paper.toml", 1);
    let (delta, m) = truth(&sim);
    let d = Vector3::new(200e-6, -150e-6, 100e-6);
    let abc = Vector3::new(10.0, -8.0, 6.0) * ARCSEC;
    let mut extra = Matrix3::identity() + Matrix3::from_diagonal(&d);
    extra[(1, 0)] = abc.x;
    extra[(2, 0)] = abc.y;
    extra[(2, 1)] = abc.z;

    let mut full = EstimatorConfig::paper();
    full.calibration.gyro_model = GyroModel::Full;
    let accepted = calibrations(&sim, full, &extra);
    let last = accepted.last().unwrap();
    let estimate = GyroMatrix {
        model: GyroModel::Full,
        inverse: from_row_major(&last.gyro_matrix.unwrap())
            .try_inverse()
            .unwrap(),
        ..GyroMatrix::identity(GyroModel::Full)
    }
    .decompose();
    let scale_error_ppm = (estimate.scale_per_axis - d.map(|s| (1.0 + m) * (1.0 + s) - 1.0)) * 1e6;
    let nonorthogonality_error = (estimate.nonorthogonality - abc) / ARCSEC;
    let misalignment_error = (estimate.misalignment - delta) / ARCSEC;
    println!(
        "full model: {} accepted; per-axis scale error {scale_error_ppm:.3?} ppm, non-orthogonality error {nonorthogonality_error:.3?}″, Δ error {misalignment_error:.3?}″",
        accepted.len()
    );
    // Found: ≤ 0.3 ppm and ≤ 0.1″.
    assert!(
        scale_error_ppm.iter().all(|v| v.abs() <= 1.0),
        "{scale_error_ppm:?}"
    );
    assert!(
        nonorthogonality_error.iter().all(|v| v.abs() <= 0.3),
        "{nonorthogonality_error:?}"
    );

    // The paper model on the same data cannot represent D and L: run its
    // filter alone and look at what it leaves, M̂ − M.
    let mut input = FilterInput::new(
        CalibrationFilter::new(
            GyroModel::Paper,
            EstimatorConfig::paper().calibration_filter_tuning(),
            &EstimatorConfig::paper().star_tracker.star_heads(),
        ),
        sim.scenario().imu.period_s,
    );
    for (_, event) in events_with(&sim, &extra) {
        match event {
            Event::Imu(s) => input.push_imu(s.tov, &s.dtheta_g),
            Event::Star(m) if m.valid => input.push_star(m.tov, m.head, &m.q_inertial_to_sensor),
            Event::Star(_) => {}
        }
    }
    let truth_matrix = extra * (1.0 + m) * Compensation::misalignment_matrix(&delta);
    let left = input.filter.gyro().g_from_body() - truth_matrix;
    let paper_accepted = calibrations(&sim, EstimatorConfig::paper(), &extra).len();
    println!(
        "paper model on the full-model data: M̂ − M (ppm) {:.1}, largest {:.1} ppm; inputs {:?}; calibrations accepted in the core {paper_accepted}",
        left * 1e6,
        left.amax() * 1e6,
        input.counts
    );
    // Found: 305 ppm, of the size of D and L; its χ² gate refuses 1547 of
    // 1630 measurements and the core accepts no calibration.
    assert!(left.amax() >= 50e-6, "{}", left.amax());
}

/// The in-use calibration against the true Δ(t) on a 1-s grid from the
/// first acceptance to the end of the run: RMS per axis (arcsec).
fn in_use_tracking_rms(accepted: &[Calibration], sim: &Simulation) -> Vector3<f64> {
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    let mut sum = Vector3::<f64>::zeros();
    let mut samples = 0.0;
    let mut k = 0;
    let Some(first) = accepted.first() else {
        return Vector3::repeat(f64::INFINITY);
    };
    let mut t = (first.accepted_at - start).ceil();
    while t < sim.duration() {
        while k + 1 < accepted.len() && accepted[k + 1].accepted_at - start <= t {
            k += 1;
        }
        let e = (Vector3::from(accepted[k].misalignment) - sim.imu.misalignment_at(t)) / ARCSEC;
        sum += e.component_mul(&e);
        samples += 1.0;
        t += 1.0;
    }
    (sum / samples).map(f64::sqrt)
}

/// Each accepted calibration's Δ error against the true Δ at its
/// acceptance, in units of its own reported σ: the largest |z|.
fn worst_z_at_acceptance(accepted: &[Calibration], sim: &Simulation) -> f64 {
    let start = sim.vehicle_start_us() as f64 * 1e-6;
    accepted
        .iter()
        .map(|c| {
            let e = Vector3::from(c.misalignment) - sim.imu.misalignment_at(c.accepted_at - start);
            e.component_div(&Vector3::from(c.uncertainty.unwrap().misalignment_sigma))
                .amax()
        })
        .fold(0.0, f64::max)
}

/// The tuning for a thermally drifting Δ (README, "Calibration in flight"):
/// σ_c = 0.03″/√s, k = 1.2 (scripts/calibration-figures uses the same).
fn drift_config() -> EstimatorConfig {
    let mut config = EstimatorConfig::paper();
    config
        .calibration
        .filter_parameter_random_walk_arcsec_per_sqrt_s = 0.03;
    config.calibration.filter_improvement_factor = 1.2;
    config
}

/// Issue 11 item 3 on thermal-alignment.toml (Δ drifting by (3, 2, 4)″ over
/// an orbit): with the parameter random walk the calibration in use follows
/// Δ(t); with σ_c = 0 (a constant calibration) it lags by about an arcsecond.
#[test]
fn a_thermally_drifting_alignment_is_tracked_only_with_the_parameter_random_walk() {
    for seed in 1..=3 {
        let sim = load("thermal-alignment.toml", seed);
        let tracked = calibrations(&sim, drift_config(), &Matrix3::identity());
        let rms = in_use_tracking_rms(&tracked, &sim);
        let z = worst_z_at_acceptance(&tracked, &sim);
        let constant = calibrations(&sim, EstimatorConfig::paper(), &Matrix3::identity());
        let constant_rms = in_use_tracking_rms(&constant, &sim);
        let sigmas = tracked
            .iter()
            .flat_map(|c| c.uncertainty.unwrap().misalignment_sigma)
            .map(|s| s / ARCSEC);
        let (sigma_min, sigma_max) = sigmas.fold((f64::INFINITY, 0.0_f64), |(lo, hi), s| {
            (lo.min(s), hi.max(s))
        });
        println!(
            "thermal seed {seed}: sigma_c 0.03: {} accepted, Δ σ {sigma_min:.3}-{sigma_max:.3}″, in-use RMS {rms:.3?}″, worst |z| at acceptance {z:.2}; sigma_c 0: {} accepted, in-use RMS {constant_rms:.3?}″",
            tracked.len(),
            constant.len()
        );
        // Found (seeds 1-3): 12 accepted, in-use RMS ≤ 0.51″ worst axis,
        // |z| ≤ 2.2 at acceptance; σ_c = 0: RMS 1.23-1.26″ worst axis.
        assert!(tracked.len() >= 8, "{}", tracked.len());
        assert!(rms.amax() <= 0.8, "{rms:?}");
        assert!(z <= 3.0, "{z}");
        assert!(constant_rms.amax() >= 0.9, "{constant_rms:?}");
    }
}

/// nadir.toml (no inertial hold): the calibration in use at the end against
/// the Cramér–Rao bound at the time it was accepted (its last maneuver is
/// at ~1220 s: comparing it with the bound at 1800 s charges it with
/// information that came after it). Its own σ sits just above the bound and
/// its errors are consistent with that σ.
#[test]
fn nadir_calibration_sits_at_its_bound_at_acceptance() {
    for seed in 1..=3 {
        let sim = load("nadir.toml", seed);
        let accepted = calibrations(&sim, EstimatorConfig::paper(), &Matrix3::identity());
        let last = accepted.last().unwrap();
        let t_accept = last.accepted_at - sim.vehicle_start_us() as f64 * 1e-6;
        let mut file = scenario_file("nadir.toml", seed);
        file.scenario.duration_s = t_accept;
        let bound = ads_sim::bound::calibration_bound(&Simulation::new(file).unwrap());
        let crlb = Vector3::from(bound.alignment_sigma_arcsec);
        let sigma = Vector3::from(last.uncertainty.unwrap().misalignment_sigma) / ARCSEC;
        let (e, _, z) = errors(last, &sim);
        println!(
            "nadir seed {seed}: accepted at {t_accept:.0} s, Δ error {e:.3?}″, σ {sigma:.3?}″ = {:.2?} × CRLB {crlb:.3?}″, error / CRLB {:.2?}, z {z:.2?}",
            sigma.component_div(&crlb),
            e.abs().component_div(&crlb)
        );
        // Found (seeds 1-3, accepted at 1220 s): σ = 1.13-1.16 × CRLB;
        // |z| ≤ 1.8; error / CRLB ≤ 2.06 (2.08 with the bus's 0.01″ steps).
        assert!(
            sigma
                .component_div(&crlb)
                .iter()
                .all(|r| (1.0..=1.5).contains(r)),
            "{sigma:?} vs {crlb:?}"
        );
        assert!(z.iter().all(|v| v.abs() <= 3.0), "{z:?}");
    }
}

/// The filter alone on every valid measurement of `sim` (what the bound
/// counts), with bias random walk `rate_random_walk` (rad/s^1.5); its
/// state after the events up to `t_snap` (run time, s) and at the end.
fn filter_alone(sim: &Simulation, rate_random_walk: f64, t_snap: f64) -> [FilterInput; 2] {
    let config = EstimatorConfig::paper();
    let mut tuning = config.calibration_filter_tuning();
    tuning.noise.rate_random_walk = rate_random_walk;
    let mut input = FilterInput::new(
        CalibrationFilter::new(GyroModel::Paper, tuning, &config.star_tracker.star_heads()),
        sim.scenario().imu.period_s,
    );
    let mut snapshot = None;
    for (t, event) in events(sim) {
        if snapshot.is_none() && t >= t_snap {
            snapshot = Some(input.clone());
        }
        match event {
            Event::Imu(s) => input.push_imu(s.tov, &s.dtheta_g),
            Event::Star(m) if m.valid => input.push_star(m.tov, m.head, &m.q_inertial_to_sensor),
            Event::Star(_) => {}
        }
    }
    [snapshot.unwrap(), input]
}

/// Δ error (arcsec) and its σ (arcsec) of a filter's estimate.
fn filter_errors(input: &FilterInput, sim: &Simulation) -> (Vector3<f64>, Vector3<f64>) {
    let (delta, _) = truth(sim);
    let p = input.filter.parameter_covariance();
    (
        (input.filter.gyro().misalignment - delta) / ARCSEC,
        Vector3::new(p[(0, 0)], p[(1, 1)], p[(2, 2)]).map(f64::sqrt) / ARCSEC,
    )
}

/// Where nadir.toml's calibration information goes (issue 11): the core
/// loses no valid star measurement to the calibration filter (the observer
/// refuses none, the filter's own χ² gate a few), so the excess of the
/// filter's σ over the bound is its bias random walk, tuned above the
/// sensor's: with the scenario's own σ_u (1e-4″/s^1.5, what the bound
/// assumes) σ meets the bound. Also the end-of-run view: the filter's
/// estimate at 1800 s (no acceptance takes it) against the end-of-run bound.
/// `ADS_NADIR_SEEDS=1-9` runs seeds 1 to 9 (default 1-3).
#[test]
fn nadir_filter_sigma_meets_the_bound_with_the_sensors_bias_walk() {
    let last_seed = match std::env::var("ADS_NADIR_SEEDS").as_deref() {
        Ok("1-9") => 9,
        _ => 3,
    };
    // Per tuning and view (at acceptance, at the end): (z², (error/CRLB)²,
    // axes beyond 2× the bound), pooled over seeds and axes.
    let mut pooled = [[(0.0, 0.0, 0); 2]; 2];
    for seed in 1..=last_seed {
        let sim = load("nadir.toml", seed);
        let mut est = estimator_for(&sim, EstimatorConfig::paper());
        let last = run_to_last_calibration(&mut est, &sim);
        let stats = est.stats();
        // Every measurement is valid on nadir.toml (below 2°/s): each one
        // initialises, is fused or is gated by the rate (and then still fed
        // to the filter).
        assert_eq!(stats.star_rejected_total(), 0, "{stats:?}");
        assert_eq!(
            stats.star_initialisations + stats.star_fused + stats.star_gated_maneuver,
            stats.star_received
        );
        let t_accept = last.unwrap().accepted_at - sim.vehicle_start_us() as f64 * 1e-6;
        let bound_at = |t: f64| {
            let mut file = scenario_file("nadir.toml", seed);
            file.scenario.duration_s = t;
            ads_sim::bound::calibration_bound(&Simulation::new(file).unwrap())
        };
        let (at_accept, at_end) = (bound_at(t_accept), bound_at(sim.duration()));
        let crlb_accept = Vector3::from(at_accept.alignment_sigma_arcsec);
        let crlb_end = Vector3::from(at_end.alignment_sigma_arcsec);
        let walk = sim.scenario().imu.bias.random_walk_arcsec_s_per_sqrt_s * ARCSEC;
        let default_walk = EstimatorConfig::paper()
            .calibration_filter_tuning()
            .noise
            .rate_random_walk;
        for (tuning, (name, rate_random_walk)) in
            [("default σ_u", default_walk), ("sensor's σ_u", walk)]
                .into_iter()
                .enumerate()
        {
            let [at, end] = filter_alone(&sim, rate_random_walk, t_accept);
            let (e, sigma) = filter_errors(&at, &sim);
            let (e_end, sigma_end) = filter_errors(&end, &sim);
            let ratio = sigma.component_div(&crlb_accept);
            println!(
                "nadir seed {seed}, {name}: at {t_accept:.0} s σ {sigma:.4?}″ = {ratio:.3?} × CRLB, error / CRLB {:.2?}, z {:.2?}; at the end error {e_end:.3?}″ = {:.2?} × end CRLB {crlb_end:.4?}″, z {:.2?}; inputs {:?}",
                e.abs().component_div(&crlb_accept),
                e.component_div(&sigma),
                e_end.abs().component_div(&crlb_end),
                e_end.component_div(&sigma_end),
                end.counts
            );
            for (view, (e, sigma, crlb)) in [(e, sigma, crlb_accept), (e_end, sigma_end, crlb_end)]
                .into_iter()
                .enumerate()
            {
                let p = &mut pooled[tuning][view];
                p.0 += e.component_div(&sigma).norm_squared();
                p.1 += e.component_div(&crlb).norm_squared();
                p.2 += e
                    .abs()
                    .component_div(&crlb)
                    .iter()
                    .filter(|r| **r > 2.0)
                    .count();
            }
            assert_eq!(end.counts.late + end.counts.gaps, 0, "{:?}", end.counts);
            // today: the default 1.13-1.15 × CRLB, the sensor's σ_u 0.999-1.000 ×;
            // `cargo test -p ads-gateway --test estimator_calibration_filter
            // nadir_filter -- --nocapture`.
            let range = if tuning == 1 { 0.9..=1.05 } else { 1.05..=1.3 };
            assert!(ratio.iter().all(|r| range.contains(r)), "{name}: {ratio:?}");
        }
    }
    let axes = 3.0 * last_seed as f64;
    for (name, views) in ["default σ_u", "sensor's σ_u"].iter().zip(pooled) {
        for (view, (z2, r2, beyond)) in ["at acceptance", "at the end"].iter().zip(views) {
            println!(
                "nadir seeds 1-{last_seed}, {name}, {view}: RMS z {:.2}, RMS error / CRLB {:.2}, {beyond} of {axes} axes beyond 2× CRLB",
                (z2 / axes).sqrt(),
                (r2 / axes).sqrt()
            );
        }
    }
}
