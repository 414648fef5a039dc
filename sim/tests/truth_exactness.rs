//! The truth is exact: integrating its body rate reproduces its attitude over
//! the whole paper scenario, and the coning truth is the classical closed form.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use ads_sim::scenario::ScenarioFile;
use ads_sim::simulation::Simulation;
use ads_sim::trajectory::Trajectory;
use ads_sim::units::{rad_to_arcsec, DEG};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

fn scenario(name: &str) -> ScenarioFile {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    ScenarioFile::load(&path).unwrap()
}

/// Λ̇ = ½ Λ ∘ (0, ω).
fn derivative(q: &Quaternion<f64>, omega: &Vector3<f64>) -> Quaternion<f64> {
    q * Quaternion::from_imag(*omega) * 0.5
}

/// One classical RK4 step of the quaternion kinematics from t to t + h.
fn rk4_step(traj: &Trajectory, q: Quaternion<f64>, t: f64, h: f64) -> Quaternion<f64> {
    let w = |s: f64| traj.state(s).omega_body;
    let k1 = derivative(&q, &w(t));
    let k2 = derivative(&(q + k1 * (0.5 * h)), &w(t + 0.5 * h));
    let k3 = derivative(&(q + k2 * (0.5 * h)), &w(t + 0.5 * h));
    let k4 = derivative(&(q + k3 * h), &w(t + h));
    let next = q + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    next / next.norm()
}

/// Integrate ω from Λ(0) on a grid of step `h` that also stops at every
/// breakpoint; returns the largest angle between the integrated and the
/// closed-form attitude (rad), checked every `check_every` s.
fn integration_error(traj: &Trajectory, duration: f64, h: f64, check_every: f64) -> f64 {
    let mut grid: Vec<f64> = (0..=(duration / h).round() as u64)
        .map(|k| k as f64 * h)
        .collect();
    grid.extend_from_slice(traj.breakpoints_within(0.0, duration));
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    let mut q = traj.state(0.0).q_inertial_to_body.into_inner();
    let mut worst: f64 = 0.0;
    let mut next_check = check_every;
    for pair in grid.windows(2) {
        q = rk4_step(traj, q, pair[0], pair[1] - pair[0]);
        if pair[1] >= next_check - 1e-12 {
            next_check += check_every;
            let closed = traj.state(pair[1]).q_inertial_to_body;
            worst = worst.max(closed.angle_to(&UnitQuaternion::new_unchecked(q)));
        }
    }
    worst
}

#[test]
fn integrating_the_rate_reproduces_the_attitude_over_the_paper_run() {
    let file = scenario("paper.toml");
    let sim = Simulation::new(file).unwrap();
    let error = integration_error(&sim.trajectory, sim.duration(), 1.0 / 128.0, 1.0);
    let arcsec = rad_to_arcsec(error);
    println!("paper.toml: max |RK4(omega) - closed form| over 1800 s = {arcsec:.3e} arcsec");
    assert!(arcsec < 1e-3, "{arcsec:e} arcsec");
}

#[test]
fn integrating_the_coning_rate_reproduces_the_attitude() {
    let sim = Simulation::new(scenario("coning.toml")).unwrap();
    // 1-Hz coning: 512 steps per cone period.
    let error = integration_error(&sim.trajectory, sim.duration(), 1.0 / 512.0, 1.0);
    let arcsec = rad_to_arcsec(error);
    println!("coning.toml: max |RK4(omega) - closed form| over 300 s = {arcsec:.3e} arcsec");
    assert!(arcsec < 1e-3, "{arcsec:e} arcsec");
}

#[test]
fn coning_truth_is_the_classical_closed_form() {
    let sim = Simulation::new(scenario("coning.toml")).unwrap();
    let (theta, rate) = (0.2 * DEG, 360.0 * DEG);
    let c = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), theta);
    let q0 = sim.trajectory.state(0.0).q_inertial_to_body;
    let mut worst_attitude: f64 = 0.0;
    let mut worst_rate: f64 = 0.0;
    for i in 0..=30_000 {
        let t = f64::from(i) * 0.01;
        let a = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rate * t);
        let closed = q0 * c.inverse() * a * c * a.inverse();
        let (s, co) = theta.sin_cos();
        let omega = Vector3::new(-s * (rate * t).sin(), s * (rate * t).cos(), co - 1.0) * rate;
        let state = sim.trajectory.state(t);
        worst_attitude = worst_attitude.max(state.q_inertial_to_body.angle_to(&closed));
        worst_rate = worst_rate.max((state.omega_body - omega).norm());
    }
    println!(
        "coning: closed form vs trajectory: attitude {:.3e} arcsec, rate {:.3e} arcsec/s",
        rad_to_arcsec(worst_attitude),
        rad_to_arcsec(worst_rate)
    );
    assert!(rad_to_arcsec(worst_attitude) < 1e-6);
    assert!(rad_to_arcsec(worst_rate) < 1e-6);
    // The constant z rate that the x-y coning cancels in the attitude.
    assert!((rad_to_arcsec(sim.trajectory.state(3.7).omega_body.z) + 7.9).abs() < 0.05);
}

#[test]
fn increment_quadrature_matches_a_finer_rule_over_the_paper_run() {
    use ads_sim::quadrature::GaussLegendre;
    let sim = Simulation::new(scenario("paper.toml")).unwrap();
    let fine = GaussLegendre::new(16);
    let imu = &sim.imu;
    let mut worst: f64 = 0.0;
    // Every 5th sample of the 1800 s (46 080 samples, all segment kinds).
    for n in (1..=sim.imu_sample_count()).step_by(5) {
        let (a, b) = (imu.sample_time(n - 1), imu.sample_time(n));
        // Reference: 16 points on each quarter of every breakpoint-free piece.
        let mut cuts: Vec<f64> = sim.trajectory.breakpoints_within(a, b).to_vec();
        cuts.extend((1..4).map(|q| a + (b - a) * f64::from(q) / 4.0));
        cuts.sort_by(f64::total_cmp);
        let body = Vector3::from(fine.integrate_piecewise(a, b, &cuts, |t| {
            let w = sim.trajectory.state(t).omega_body;
            [w.x, w.y, w.z]
        }));
        let reference = imu.s_delta * (body + sim.bias.integral(a, b)) * imu.scale;
        let got = imu.exact_increment(&sim.trajectory, &sim.bias, n);
        worst = worst.max(rad_to_arcsec((got - reference).amax()));
    }
    println!("paper.toml: worst |8-point GL - 4x16-point GL| per increment = {worst:.3e} arcsec");
    assert!(worst < 1e-6, "{worst:e} arcsec");
}
