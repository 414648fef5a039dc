//! A small, exact truth for the estimator tests: a slowly turning body rate
//! with closed-form attitude and exact IMU increments, the paper's sensor
//! model (ω_m = (1 + m)S^Δ(ω + b), white increment noise, star tracker
//! Λ_m = Λ ∘ exp(n/2)), and an event list in bus-arrival order.
#![allow(dead_code, clippy::unwrap_used)]

use ads_gateway::estimator::attitude::rotation::{
    quaternion_from_rotation_vector, rotation_vector_from_quaternion,
};
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::{
    AttitudeOutput, ImuSample, ImuStatus, MissingAxes, StarMeasurement,
};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use ads_gateway::units::ARCSEC;
pub const T_Q: f64 = 1.0 / 128.0;

/// Λ(t) = exp(e1·α t) ∘ exp(e2·β t): a rotation about e1 (inertial) composed
/// with a spin about e2 (body); ω(t) = R(e2, −βt) e1 α + e2 β turns slowly.
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    pub q0: UnitQuaternion<f64>,
    pub e1: Vector3<f64>,
    pub alpha: f64,
    pub e2: Vector3<f64>,
    pub beta: f64,
}

impl Truth {
    /// |ω| ≈ 0.5 deg/s with a direction turning at 0.4 deg/s.
    pub fn slowly_turning() -> Truth {
        Truth {
            q0: quaternion_from_rotation_vector(&Vector3::new(0.3, -1.2, 0.5)),
            e1: Vector3::new(0.0, 0.6, 0.8),
            alpha: 0.3f64.to_radians(),
            e2: Vector3::new(1.0, 0.0, 0.0),
            beta: 0.4f64.to_radians(),
        }
    }

    /// A constant rate about a fixed axis (α = 0).
    pub fn constant_rate(omega_body: Vector3<f64>) -> Truth {
        let rate = omega_body.norm();
        Truth {
            q0: quaternion_from_rotation_vector(&Vector3::new(0.3, -1.2, 0.5)),
            e1: Vector3::z(),
            alpha: 0.0,
            e2: if rate > 0.0 {
                omega_body / rate
            } else {
                Vector3::x()
            },
            beta: rate,
        }
    }

    pub fn attitude(&self, t: f64) -> UnitQuaternion<f64> {
        self.q0
            * quaternion_from_rotation_vector(&(self.e1 * self.alpha * t))
            * quaternion_from_rotation_vector(&(self.e2 * self.beta * t))
    }

    pub fn omega_body(&self, t: f64) -> Vector3<f64> {
        rotate_about(&self.e1, &self.e2, -self.beta * t) * self.alpha + self.e2 * self.beta
    }

    /// ∫₀ᵗ ω dt in closed form.
    fn omega_integral(&self, t: f64) -> Vector3<f64> {
        let v = self.e1;
        let k = self.e2;
        let parallel = k * k.dot(&v);
        let perpendicular = v - parallel;
        let (s, c) = if self.beta == 0.0 {
            (t, 0.0)
        } else {
            (
                (self.beta * t).sin() / self.beta,
                (1.0 - (self.beta * t).cos()) / self.beta,
            )
        };
        (parallel * t + perpendicular * s - k.cross(&perpendicular) * c) * self.alpha
            + k * self.beta * t
    }

    /// ∫ ω over (t − T_q, t], exact.
    pub fn increment_body(&self, t: f64) -> Vector3<f64> {
        self.omega_integral(t) - self.omega_integral(t - T_Q)
    }
}

/// Anything with a closed-form attitude, rate and exact IMU increments.
pub trait Motion {
    fn attitude(&self, t: f64) -> UnitQuaternion<f64>;
    fn omega_body(&self, t: f64) -> Vector3<f64>;
    /// ∫ ω over (t − T_q, t], exact.
    fn increment_body(&self, t: f64) -> Vector3<f64>;
}

impl Motion for Truth {
    fn attitude(&self, t: f64) -> UnitQuaternion<f64> {
        Truth::attitude(self, t)
    }
    fn omega_body(&self, t: f64) -> Vector3<f64> {
        Truth::omega_body(self, t)
    }
    fn increment_body(&self, t: f64) -> Vector3<f64> {
        Truth::increment_body(self, t)
    }
}

/// Legs of constant body rate, each starting where the previous ended
/// (rate steps at the joins; the increments are still exact integrals).
#[derive(Debug, Clone)]
pub struct Legs {
    pub q0: UnitQuaternion<f64>,
    /// (start time, rate in B); the first starts at 0, the last lasts forever.
    legs: Vec<(f64, Vector3<f64>)>,
    /// Attitude at each leg's start.
    starts: Vec<UnitQuaternion<f64>>,
}

impl Legs {
    pub fn new(q0: UnitQuaternion<f64>, pieces: &[(f64, Vector3<f64>)]) -> Legs {
        let mut legs = Vec::new();
        let mut starts = Vec::new();
        let mut t = 0.0;
        let mut q = q0;
        for &(duration, omega) in pieces {
            legs.push((t, omega));
            starts.push(q);
            q *= quaternion_from_rotation_vector(&(omega * duration));
            t += duration;
        }
        legs.push((t, Vector3::zeros()));
        starts.push(q);
        Legs { q0, legs, starts }
    }

    /// Times at which the rate steps.
    pub fn join_times(&self) -> Vec<f64> {
        self.legs.iter().skip(1).map(|l| l.0).collect()
    }

    fn leg_at(&self, t: f64) -> usize {
        self.legs
            .iter()
            .rposition(|(start, _)| *start <= t)
            .unwrap_or(0)
    }

    /// ∫₀ᵗ ω dt (rates are constant per leg, so this is exact).
    fn omega_integral(&self, t: f64) -> Vector3<f64> {
        let mut sum = Vector3::zeros();
        for (i, &(start, omega)) in self.legs.iter().enumerate() {
            if t <= start {
                break;
            }
            let end = self.legs.get(i + 1).map_or(f64::INFINITY, |l| l.0);
            sum += omega * (t.min(end) - start);
        }
        sum
    }
}

impl Motion for Legs {
    fn attitude(&self, t: f64) -> UnitQuaternion<f64> {
        let i = self.leg_at(t);
        let (start, omega) = self.legs[i];
        self.starts[i] * quaternion_from_rotation_vector(&(omega * (t - start)))
    }
    fn omega_body(&self, t: f64) -> Vector3<f64> {
        self.legs[self.leg_at(t)].1
    }
    fn increment_body(&self, t: f64) -> Vector3<f64> {
        // Within one leg the rotation vector of the increment is ω·dt; across
        // a join the increment (an integral of ω) is the sum of the pieces.
        self.omega_integral(t) - self.omega_integral(t - T_Q)
    }
}

/// R(k, θ)v by Rodrigues' formula.
fn rotate_about(v: &Vector3<f64>, k: &Vector3<f64>, theta: f64) -> Vector3<f64> {
    v * theta.cos() + k.cross(v) * theta.sin() + k * k.dot(v) * (1.0 - theta.cos())
}

/// The paper's sensor errors.
#[derive(Debug, Clone, Copy)]
pub struct Sensors {
    pub scale_error: f64,
    pub misalignment: Vector3<f64>,
    /// b^g in B (rad/s), constant.
    pub bias_body: Vector3<f64>,
    pub gyro_noise: f64,
    pub star_noise: f64,
    /// First star-tracker time of validity and period (s), off the IMU grid.
    pub star_first: f64,
    pub star_period: f64,
    pub star_latency: f64,
    pub imu_latency: f64,
}

impl Default for Sensors {
    fn default() -> Self {
        Sensors {
            scale_error: 0.0,
            misalignment: Vector3::zeros(),
            bias_body: Vector3::new(0.8, -0.5, 0.3) * ARCSEC,
            gyro_noise: 0.001 * ARCSEC,
            star_noise: 0.33 * ARCSEC,
            star_first: 0.3137,
            star_period: 1.0,
            star_latency: 0.05,
            imu_latency: 0.001,
        }
    }
}

impl Sensors {
    pub fn s_delta(&self) -> Matrix3<f64> {
        *Rotation3::from_scaled_axis(self.misalignment).matrix()
    }

    /// The bias as it appears in the measured rate, (1 + m)S^Δ b, in G.
    pub fn apparent_bias_g(&self) -> Vector3<f64> {
        self.s_delta() * self.bias_body * (1.0 + self.scale_error)
    }
}

pub fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

pub fn gaussian3(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng))
}

#[derive(Debug, Clone, Copy)]
pub enum Event {
    Imu(ImuSample),
    Star(StarMeasurement),
}

/// Sensor events in bus-arrival order over [0, duration).
pub fn events(
    truth: &impl Motion,
    sensors: &Sensors,
    duration: f64,
    seed: u64,
) -> Vec<(f64, Event)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut list = Vec::new();
    let s_delta = sensors.s_delta();
    let count = (duration / T_Q) as u64;
    for seq in 1..=count {
        let t = seq as f64 * T_Q;
        let true_increment = truth.increment_body(t);
        let measured =
            s_delta * (true_increment + sensors.bias_body * T_Q) * (1.0 + sensors.scale_error)
                + gaussian3(&mut rng) * sensors.gyro_noise;
        list.push((
            t + sensors.imu_latency,
            Event::Imu(ImuSample {
                seq,
                tov: t,
                dtheta_g: measured,
                status: ImuStatus::Ok,
                missing: MissingAxes::None,
            }),
        ));
    }
    let mut t = sensors.star_first;
    while t < duration {
        let noise = gaussian3(&mut rng) * sensors.star_noise;
        list.push((
            t + sensors.star_latency,
            Event::Star(StarMeasurement {
                head: 0,
                tov: t,
                q_inertial_to_sensor: truth.attitude(t) * quaternion_from_rotation_vector(&noise),
                valid: true,
                num_stars: 10,
            }),
        ));
        t += sensors.star_period;
    }
    list.sort_by(|a, b| a.0.total_cmp(&b.0));
    list
}

/// The bias-forecast scenario: the paper's sensors with a perfect
/// calibration, `quiet_s` astro-corrected at 0.05 deg/s, `maneuver_s` at
/// 1.5 deg/s (star tracker refused), then 60 s quiet again; a gyro bias
/// ramp of `bias_slope` (rad/s²) on every axis added to the increments
/// (∫ ḃ t dt over each, (1 + m)S^Δ = I). The truth and the events.
pub fn bias_ramp_maneuver(
    quiet_s: f64,
    maneuver_s: f64,
    bias_slope: f64,
    seed: u64,
) -> (Legs, Vec<(f64, Event)>) {
    let quiet = Vector3::new(0.0, 0.05f64.to_radians(), 0.0);
    let fast = Vector3::new(1.5f64.to_radians(), 0.0, 0.0);
    let truth = Legs::new(
        UnitQuaternion::from_euler_angles(0.2, -0.4, 1.1),
        &[(quiet_s, quiet), (maneuver_s, fast), (100.0, quiet)],
    );
    let mut list = events(
        &truth,
        &Sensors::default(),
        quiet_s + maneuver_s + 60.0,
        seed,
    );
    for (_, event) in list.iter_mut() {
        if let Event::Imu(sample) = event {
            let t_mid = sample.tov - 0.5 * T_Q;
            sample.dtheta_g += Vector3::repeat(bias_slope * t_mid * T_Q);
        }
    }
    (truth, list)
}

/// Feed one event.
pub fn feed(estimator: &mut Estimator, event: &Event) {
    match event {
        Event::Imu(sample) => estimator.handle_imu(*sample),
        Event::Star(measurement) => estimator.handle_star(*measurement),
    }
}

/// Run all events and collect the outputs.
pub fn run(estimator: &mut Estimator, events: &[(f64, Event)]) -> Vec<AttitudeOutput> {
    let mut outputs = Vec::new();
    for (_, event) in events {
        feed(estimator, event);
        while let Some(output) = estimator.poll_output() {
            outputs.push(output);
        }
    }
    outputs
}

/// Body-frame attitude error (estimate minus truth) as a rotation vector (rad).
pub fn attitude_error(truth: &impl Motion, output: &AttitudeOutput) -> Vector3<f64> {
    rotation_vector_from_quaternion(
        &(truth.attitude(output.tov).inverse() * output.q_inertial_to_body),
    )
}

/// Per-axis RMS (arcsec) of the attitude error over outputs with tov in [from, to).
pub fn attitude_rms_arcsec(
    truth: &impl Motion,
    outputs: &[AttitudeOutput],
    from: f64,
    to: f64,
) -> Vector3<f64> {
    let mut sum = Vector3::zeros();
    let mut n = 0.0;
    for o in outputs.iter().filter(|o| o.tov >= from && o.tov < to) {
        let e = attitude_error(truth, o);
        sum += e.component_mul(&e);
        n += 1.0;
    }
    (sum / n).map(f64::sqrt) / ARCSEC
}

/// Per-axis RMS (arcsec/s) of the bias error (estimate minus the apparent bias).
pub fn bias_rms_arcsec_s(
    sensors: &Sensors,
    outputs: &[AttitudeOutput],
    from: f64,
    to: f64,
) -> Vector3<f64> {
    let truth = sensors.apparent_bias_g();
    let mut sum = Vector3::zeros();
    let mut n = 0.0;
    for o in outputs.iter().filter(|o| o.tov >= from && o.tov < to) {
        let e = o.bias_g - truth;
        sum += e.component_mul(&e);
        n += 1.0;
    }
    (sum / n).map(f64::sqrt) / ARCSEC
}

/// A quiet hold (to freeze the bias), then 0.5 deg/s scanning legs in
/// eight directions, a hold, and the legs back: the calibration scenario.
pub fn calibration_legs() -> Legs {
    let rate = 0.5f64.to_radians();
    let directions = [
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(1.0, 1.0, 0.0),
        Vector3::new(0.0, -1.0, 1.0),
        Vector3::new(-1.0, 0.0, 1.0),
        Vector3::new(1.0, -1.0, -1.0),
        Vector3::new(-1.0, 1.0, -1.0),
    ];
    let mut pieces = vec![(40.0, Vector3::zeros())];
    for d in directions {
        pieces.push((50.0, d.normalize() * rate));
    }
    pieces.push((40.0, Vector3::zeros()));
    for d in directions.iter().rev() {
        pieces.push((30.0, d.normalize() * -rate));
    }
    Legs::new(
        quaternion_from_rotation_vector(&Vector3::new(0.2, 0.4, -0.9)),
        &pieces,
    )
}
