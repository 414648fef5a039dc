//! The shipped scenarios: they parse, every field is documented, and
//! paper.toml has what the estimator's acceptance figures need (issue 4):
//! a calibration phase of scans below 1 deg/s with varied rate directions,
//! then ≥ 60° maneuvers at up to 5 deg/s about ≥ 3 axes, ≥ 60 s apart.

#![allow(clippy::unwrap_used)]

mod common;

use ads_sim::simulation::Simulation;
use ads_sim::units::DEG;
use common::{scenario, scenario_path};
use nalgebra::{Matrix3, Vector3};

#[test]
fn shipped_scenarios_parse_and_build() {
    for name in [
        "paper.toml",
        "quick.toml",
        "coning.toml",
        "full-gyro.toml",
        "thermal-alignment.toml",
    ] {
        let sim = Simulation::new(scenario(name)).unwrap();
        assert!(sim.duration() > 0.0, "{name}");
    }
    assert!(scenario("quick.toml").scenario.duration_s <= 120.0);
    approx::assert_abs_diff_eq!(scenario("paper.toml").scenario.duration_s, 1800.0);
}

fn keys(value: &toml::Value, prefix: &str, out: &mut Vec<String>) {
    if let toml::Value::Table(table) = value {
        for (k, v) in table {
            out.push(k.clone());
            keys(v, &format!("{prefix}{k}."), out);
        }
    }
    if let toml::Value::Array(items) = value {
        for item in items {
            keys(item, prefix, out);
        }
    }
}

#[test]
fn every_field_is_documented_in_the_readme() {
    let readme = std::fs::read_to_string(scenario_path("README.md")).unwrap();
    let mut names = Vec::new();
    for file in [
        "paper.toml",
        "quick.toml",
        "coning.toml",
        "full-gyro.toml",
        "thermal-alignment.toml",
    ] {
        let value = toml::Value::try_from(&scenario(file).scenario).unwrap();
        keys(&value, "", &mut names);
    }
    // Segment fields not used by the shipped files.
    names.extend(["rate_knots", "turn_rate_knots", "target_q_inertial_to_body"].map(String::from));
    names.sort();
    names.dedup();
    for name in names {
        // A field is `name` in a table row, a section `[name]` / `[imu.name]` in a heading.
        let documented = readme.contains(&format!("`{name}`"))
            || readme.contains(&format!("{name}]`"))
            || readme.contains(&format!("{name}]]`"));
        assert!(
            documented,
            "field `{name}` is not documented in sim/scenarios/README.md"
        );
    }
}

/// Intervals [a, b] of run time (sampled every `dt`) where `pred` holds.
fn intervals(sim: &Simulation, dt: f64, pred: impl Fn(f64) -> bool) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = None;
    let steps = (sim.duration() / dt) as u64;
    for i in 0..=steps {
        let t = i as f64 * dt;
        match (pred(t), start) {
            (true, None) => start = Some(t),
            (false, Some(a)) => {
                out.push((a, t));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(a) = start {
        out.push((a, sim.duration()));
    }
    out
}

#[test]
fn paper_scenario_has_a_calibration_phase_then_large_fast_maneuvers() {
    let sim = Simulation::new(scenario("paper.toml")).unwrap();
    let rate = |t: f64| sim.truth(t).omega_body.norm();
    let dt = 0.05;
    let fast = intervals(&sim, dt, |t| rate(t) >= 1.0 * DEG);

    // Calibration phase: everything before the first maneuver, ≥ 600 s,
    // below 1 deg/s, with rate directions spanning all three axes.
    let calibration_end = fast[0].0;
    assert!(
        calibration_end >= 600.0,
        "calibration phase ends at {calibration_end} s"
    );
    let mut scatter = Matrix3::zeros();
    let mut informative = 0.0;
    for i in 0..(calibration_end / dt) as u64 {
        let w = sim.truth(i as f64 * dt).omega_body;
        if w.norm() > 0.3 * DEG {
            let e = w.normalize();
            scatter += e * e.transpose();
            informative += dt;
        }
    }
    let eigen = (scatter / (informative / dt)).symmetric_eigenvalues();
    let smallest = eigen.iter().cloned().fold(f64::INFINITY, f64::min);
    println!("calibration: {informative:.0} s above 0.3 deg/s, rate-direction scatter eigenvalues {eigen:?}");
    // Each direction holds at least 15 % and at most 60 % of the scatter of
    // the unit rate vectors (isotropic would be 33 % each).
    let largest = eigen.iter().cloned().fold(0.0, f64::max);
    assert!(informative >= 500.0);
    assert!(
        smallest > 0.15 && largest < 0.6,
        "rate directions do not span 3-D well: {eigen:?}"
    );

    // Maneuvers: ≥ 60°, peak ≤ 5 deg/s, accel bounded, ≥ 60 s apart, ≥ 3 axes.
    let mut axes: Vec<Vector3<f64>> = Vec::new();
    let mut peak_overall: f64 = 0.0;
    for (i, &(a, b)) in fast.iter().enumerate() {
        let qa = sim.truth(a).q_inertial_to_body;
        let qb = sim.truth(b).q_inertial_to_body;
        let (axis, angle) = (qa.inverse() * qb).axis_angle().unwrap();
        let peak = (0..=200)
            .map(|k| rate(a + (b - a) * f64::from(k) / 200.0))
            .fold(0.0, f64::max);
        println!(
            "maneuver {}: {a:.1}..{b:.1} s, {:.1} deg of which above 1 deg/s, peak {:.3} deg/s",
            i + 1,
            angle / DEG,
            peak / DEG
        );
        assert!(
            angle >= 50.0 * DEG,
            "maneuver {} turns only {} deg above 1 deg/s",
            i + 1,
            angle / DEG
        );
        assert!(peak <= 5.0 * DEG + 1e-12);
        peak_overall = peak_overall.max(peak);
        if let Some(&(_, previous_end)) = i.checked_sub(1).and_then(|j| fast.get(j)) {
            assert!(
                a - previous_end >= 60.0,
                "maneuver {} starts {} s after the previous one",
                i + 1,
                a - previous_end
            );
        }
        axes.push(axis.into_inner());
    }
    assert!(fast.len() >= 3);
    assert!(
        (peak_overall - 5.0 * DEG).abs() < 1e-9,
        "no maneuver reaches 5 deg/s"
    );
    let distinct = axes.iter().enumerate().filter(|(i, a)| {
        axes[..*i]
            .iter()
            .all(|b| a.dot(b).abs() < (20.0 * DEG).cos())
    });
    assert!(distinct.count() >= 3, "fewer than three maneuver axes");

    // Bounded angular acceleration everywhere.
    let max_accel = (0..(sim.duration() / dt) as u64)
        .map(|i| sim.truth(i as f64 * dt).omega_dot_body.norm())
        .fold(0.0, f64::max);
    println!(
        "max |angular acceleration| = {:.4} deg/s^2",
        max_accel / DEG
    );
    assert!(max_accel <= 1.0 * DEG * (1.0 + 1e-9));
}

#[test]
fn paper_scenario_bias_stays_within_one_arcsec_per_second() {
    let sim = Simulation::new(scenario("paper.toml")).unwrap();
    let s = scenario("paper.toml").scenario;
    assert!(s.imu.scale_error.abs() <= 0.01);
    for i in 0..=1800 {
        let b = sim.bias.value(f64::from(i)) / ads_sim::units::ARCSEC;
        assert!(b.amax() <= 1.0, "bias {b:?} at {i} s");
    }
}

/// nadir.toml (issue 11): orbital-frame pointing with ±30° roll/pitch survey
/// slews below the tracker's lock rate and never an inertial hold.
#[test]
fn nadir_scenario_never_holds_inertially_and_keeps_the_tracker_locked() {
    let sim = Simulation::new(scenario("nadir.toml")).unwrap();
    let orbit = ads_sim::orbit::CircularOrbit::new(&sim.scenario().orbit);
    let n = orbit.mean_motion();
    let rate_at = |t: f64| sim.trajectory.state(t).omega_body.norm();
    let (mut slowest, mut fastest) = (f64::INFINITY, 0.0f64);
    let (mut max_roll, mut max_pitch) = (0.0f64, 0.0f64);
    let mut t = 0.0;
    while t <= sim.duration() {
        let w = rate_at(t);
        slowest = slowest.min(w);
        fastest = fastest.max(w);
        let r = sim.truth(t).roll_yaw_pitch_orbital;
        max_roll = max_roll.max(r[0].abs());
        max_pitch = max_pitch.max(r[2].abs());
        t += 0.25;
    }
    // |ω| ≥ n (0.0608 deg/s) except where a pitch slew's rate crosses the
    // orbit rate about the same axis: never a hold of the calibration's kind
    // (|ω| < 0.01 deg/s for 10 s); the longest such crossing is ~0.1 s.
    let quiet = intervals(&sim, 0.01, |t| rate_at(t) < 0.01 * DEG);
    let longest = quiet.iter().map(|(a, b)| b - a).fold(0.0, f64::max);
    println!("nadir: longest |w| < 0.01 deg/s: {longest:.3} s");
    assert!(longest < 0.2, "quiet for {longest} s");
    assert!(slowest < n, "the pitch slews cross the orbit rate");
    assert!(fastest < 2.0 * DEG, "fastest {} deg/s", fastest / DEG);
    assert!(fastest > 1.9 * DEG, "fastest {} deg/s", fastest / DEG);
    approx::assert_abs_diff_eq!(max_roll / DEG, 30.0, epsilon = 1e-6);
    approx::assert_abs_diff_eq!(max_pitch / DEG, 30.0, epsilon = 1e-6);
    let summary = ads_sim::truth_files::star_summary(&sim);
    assert_eq!(summary.invalid, 0);
}
