//! The truth attitude trajectory: Λ(t), ω(t) and ε(t) = ω̇(t) in closed form.
//!
//! The run is a sequence of segments. Within a segment starting at t_j with
//! attitude Λ_j the attitude is the composition of two rotations about fixed
//! body axes e1 (the "scan" axis) and e2 (the "turn" axis):
//!
//!   Λ(t) = Λ_j ∘ exp(e1 α(τ)/2) ∘ exp(e2 β(τ)/2),  τ = t − t_j,
//!
//! with α, β smooth scalar profiles ([`RateProfile`]). Differentiating with
//! Λ̇ = ½ Λ ∘ ω (ω in the body basis B) gives exactly
//!
//!   ω  = R(B)ᵀ e1 α̇ + e2 β̇,                    B = exp(e2 β/2),
//!   ω̇  = R(B)ᵀ e1 α̈ − α̇ β̇ e2 × R(B)ᵀ e1 + e2 β̈,
//!
//! so attitude, rate and angular acceleration are exact at any instant, not
//! the output of a numerical integrator. This one form covers all the
//! paper's motions (§5, Fig. 5): inertial hold (α = β = 0), scanning routes
//! whose rate vector turns (α̇, β̇ ≠ 0: ω sweeps a cone about e2), rest-to-rest
//! eigenaxis maneuvers (β = 0, ramp–coast–ramp α̇), general spline guidance,
//! and classical coning: Λ₀ ∘ C̃ ∘ exp(ẑΩt/2) ∘ C ∘ exp(−ẑΩt/2) with
//! C = exp(x̂θ/2) equals Λ₀ ∘ exp(e1 Ωt/2) ∘ exp(−ẑ Ωt/2) with e1 = R(C)ᵀẑ.
//!
//! Orbital-frame pointing fits the same form: the orbital frame O turns
//! about the fixed orbit normal ĥ at the mean motion n, so a body at a fixed
//! attitude Q relative to O is Λ(t) = Λ_O(t_j)∘exp(ĥ_O n τ/2)∘Q =
//! Λ_j ∘ exp(e1 n τ/2) with e1 = R(Λ_j)ᵀ ĥ (ĥ in the body at the segment
//! start), and a survey slew about a body axis e2 relative to O adds
//! exp(e2 β(τ)/2) on the right: exactly the two-rotation form with α̇ = n.
//!
//! Joins between segments are checked for continuity of ω and ω̇ (C² attitude).
//! After the last segment its profiles continue at their end rates (a segment
//! ending at rest therefore becomes an inertial hold).
//! The breakpoints (segment starts and profile knots) are exposed so that
//! quadrature never straddles a jump of the jerk.

use nalgebra::{Unit, UnitQuaternion, Vector3};

use crate::orbit::CircularOrbit;
use crate::rate_profile::{ProfileError, ProfileState, RateProfile, SMOOTHSTEP_PEAK_SLOPE};
use crate::scenario::{FieldError, Scenario, SegmentConfig};
use crate::units::DEG;

/// Largest jump of ω (rad/s) or ω̇ (rad/s²) accepted at a join.
const JOIN_TOLERANCE: f64 = 1e-9;

/// The exact truth at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthState {
    /// Λ: inertial basis I → body basis B (`transform_vector(v_body)` = v_inertial).
    pub q_inertial_to_body: UnitQuaternion<f64>,
    /// ω of B with respect to I, in B (rad/s).
    pub omega_body: Vector3<f64>,
    /// ε = dω/dt, in B (rad/s²).
    pub omega_dot_body: Vector3<f64>,
}

/// One segment in closed form.
#[derive(Debug, Clone, PartialEq)]
struct Segment {
    t_start: f64,
    q_start: UnitQuaternion<f64>,
    axis: Unit<Vector3<f64>>,
    profile: RateProfile,
    turn_axis: Unit<Vector3<f64>>,
    turn: RateProfile,
}

impl Segment {
    fn duration(&self) -> f64 {
        self.profile.duration()
    }

    fn state(&self, tau: f64) -> TruthState {
        compose(
            &self.q_start,
            &self.axis,
            &self.profile.state(tau),
            &self.turn_axis,
            &self.turn.state(tau),
        )
    }
}

/// Λ₀ ∘ exp(e1 α/2) ∘ exp(e2 β/2) with its exact ω and ω̇.
fn compose(
    q_start: &UnitQuaternion<f64>,
    e1: &Unit<Vector3<f64>>,
    a: &ProfileState,
    e2: &Unit<Vector3<f64>>,
    b: &ProfileState,
) -> TruthState {
    let q_a = UnitQuaternion::from_axis_angle(e1, a.angle);
    let q_b = UnitQuaternion::from_axis_angle(e2, b.angle);
    // R(B)ᵀ e1: the scan axis seen in the body after the turn rotation.
    let e1_body = q_b.inverse_transform_vector(e1);
    let e2v = e2.into_inner();
    TruthState {
        q_inertial_to_body: q_start * q_a * q_b,
        omega_body: e1_body * a.rate + e2v * b.rate,
        omega_dot_body: e1_body * a.accel - e2v.cross(&e1_body) * (a.rate * b.rate) + e2v * b.accel,
    }
}

/// The whole truth trajectory of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    segments: Vec<Segment>,
    /// All segment starts and profile knots (run time, s), sorted, unique.
    breakpoints: Vec<f64>,
}

fn unit_axis(v: &[f64; 3], field: &str) -> Result<Unit<Vector3<f64>>, FieldError> {
    let v = Vector3::from(*v);
    let norm = v.norm();
    if norm.is_finite() && norm > 1e-9 {
        Ok(Unit::new_normalize(v))
    } else {
        Err(FieldError::new(
            field,
            format!("must be a nonzero finite vector (got {v:?})"),
        ))
    }
}

fn unit_quaternion(q: &[f64; 4], field: &str) -> Result<UnitQuaternion<f64>, FieldError> {
    let raw = nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]);
    let norm = raw.norm();
    if norm.is_finite() && (norm - 1.0).abs() < 1e-6 {
        Ok(UnitQuaternion::from_quaternion(raw))
    } else {
        Err(FieldError::new(
            field,
            format!("must be a unit quaternion [w, x, y, z] (norm {norm})"),
        ))
    }
}

fn positive(value: f64, field: &str) -> Result<f64, FieldError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(FieldError::new(
            field,
            format!("must be a finite number > 0 (got {value})"),
        ))
    }
}

fn knots_rad(knots: &[[f64; 2]]) -> Vec<(f64, f64)> {
    knots.iter().map(|k| (k[0], k[1] * DEG)).collect()
}

/// Ramp–coast–ramp profile sweeping `angle` (signed, rad) with peak rate
/// `peak` and |accel| ≤ `accel`; the peak is lowered when the angle is too
/// small to reach it (then there is no coast).
pub fn slew_profile(angle: f64, peak: f64, accel: f64) -> Result<RateProfile, ProfileError> {
    let theta = angle.abs();
    // Ramp time to reach w at peak acceleration: T_r = h'max·w/a; the two
    // ramps together sweep w·T_r, the coast w·T_c.
    let full_ramp_angle = SMOOTHSTEP_PEAK_SLOPE * peak * peak / accel;
    let (w, ramp, coast) = if theta >= full_ramp_angle {
        let ramp = SMOOTHSTEP_PEAK_SLOPE * peak / accel;
        (peak, ramp, theta / peak - ramp)
    } else {
        let w = (theta * accel / SMOOTHSTEP_PEAK_SLOPE).sqrt();
        (w, SMOOTHSTEP_PEAK_SLOPE * w / accel, 0.0)
    };
    let w = w.copysign(angle);
    let knots: Vec<(f64, f64)> = if coast > 0.0 {
        vec![
            (0.0, 0.0),
            (ramp, w),
            (ramp + coast, w),
            (2.0 * ramp + coast, 0.0),
        ]
    } else {
        vec![(0.0, 0.0), (ramp, w), (2.0 * ramp, 0.0)]
    };
    RateProfile::from_knots(&knots)
}

impl Trajectory {
    /// Build the trajectory of a scenario's maneuver plan.
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, FieldError> {
        let orbit = CircularOrbit::new(&scenario.orbit);
        let orbital = OrbitalMotion {
            normal_inertial: orbit.normal_inertial(),
            mean_motion: orbit.mean_motion(),
        };
        let mut q = match &scenario.initial_q_orbital_to_body {
            Some(q_orbital_to_body) => {
                let q_ob = unit_quaternion(q_orbital_to_body, "initial_q_orbital_to_body")?;
                orbit.q_inertial_to_orbital(scenario.time.vehicle_start_s) * q_ob
            }
            None => unit_quaternion(
                &scenario.initial_q_inertial_to_body,
                "initial_q_inertial_to_body",
            )?,
        };
        let mut t = 0.0;
        let mut segments: Vec<Segment> = Vec::with_capacity(scenario.segments.len());
        let count = scenario.segments.len();
        for (index, config) in scenario.segments.iter().enumerate() {
            let label = format!("segment #{} ({})", index + 1, kind_name(config));
            let is_last = index + 1 == count;
            let remaining = scenario.duration_s - t;
            let segment = build_segment(config, &label, t, q, is_last, remaining, &orbital)?;
            if let Some(previous) = segments.last() {
                check_join(previous, &segment, &label)?;
            }
            t += segment.duration();
            q = segment.state(segment.duration()).q_inertial_to_body;
            segments.push(segment);
        }
        if segments.is_empty() {
            return Err(FieldError::new(
                "segment",
                "at least one [[segment]] is required",
            ));
        }
        let mut breakpoints: Vec<f64> = segments
            .iter()
            .flat_map(|s| {
                let t0 = s.t_start;
                s.profile
                    .knot_times()
                    .iter()
                    .chain(s.turn.knot_times())
                    .map(move |k| t0 + k)
                    .collect::<Vec<_>>()
            })
            .collect();
        breakpoints.sort_by(f64::total_cmp);
        breakpoints.dedup();
        Ok(Self {
            segments,
            breakpoints,
        })
    }

    /// Exact truth at run time `t` (s).
    pub fn state(&self, t: f64) -> TruthState {
        let after = self.segments.partition_point(|s| s.t_start <= t);
        let segment = &self.segments[after.saturating_sub(1)];
        segment.state(t - segment.t_start)
    }

    /// Breakpoints strictly inside (a, b): split quadrature intervals here.
    pub fn breakpoints_within(&self, a: f64, b: f64) -> &[f64] {
        let lo = self.breakpoints.partition_point(|&x| x <= a);
        let hi = self.breakpoints.partition_point(|&x| x < b);
        &self.breakpoints[lo..hi.max(lo)]
    }

    /// End of the planned segments (run time, s).
    pub fn plan_end(&self) -> f64 {
        self.segments
            .last()
            .map_or(0.0, |s| s.t_start + s.duration())
    }

    /// Start times of the segments (run time, s).
    pub fn segment_starts(&self) -> Vec<f64> {
        self.segments.iter().map(|s| s.t_start).collect()
    }

    /// Upper bound of |ω| (rad/s) over the plan: sum of the profiles' peaks.
    pub fn rate_bound(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| s.profile.peak_rate() + s.turn.peak_rate())
            .fold(0.0, f64::max)
    }
}

fn kind_name(config: &SegmentConfig) -> &'static str {
    match config {
        SegmentConfig::Hold { .. } => "hold",
        SegmentConfig::Scan { .. } => "scan",
        SegmentConfig::Slew { .. } => "slew",
        SegmentConfig::Spline { .. } => "spline",
        SegmentConfig::Coning { .. } => "coning",
        SegmentConfig::OrbitalHold { .. } => "orbital_hold",
        SegmentConfig::OrbitalSlew { .. } => "orbital_slew",
    }
}

/// How the orbital frame turns: about `normal_inertial` (unit, fixed) at
/// `mean_motion` (rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
struct OrbitalMotion {
    normal_inertial: Vector3<f64>,
    mean_motion: f64,
}

impl OrbitalMotion {
    /// e1 = the orbit normal in the body at `q_start`, and α̇ = n over `duration`.
    fn following(
        &self,
        q_start: &UnitQuaternion<f64>,
        duration: f64,
    ) -> Result<(Unit<Vector3<f64>>, RateProfile), ProfileError> {
        let normal_body =
            Unit::new_normalize(q_start.inverse_transform_vector(&self.normal_inertial));
        Ok((
            normal_body,
            RateProfile::constant(self.mean_motion, duration)?,
        ))
    }
}

/// The duration of a hold-like segment: given, or to the end for the last one.
fn hold_duration(
    duration_s: Option<f64>,
    field: &str,
    is_last: bool,
    remaining: f64,
) -> Result<f64, FieldError> {
    match duration_s {
        Some(d) => positive(d, field),
        None if is_last => Ok(if remaining > 0.0 { remaining } else { 1.0 }),
        None => Err(FieldError::new(
            field,
            "only the last segment may omit duration_s (it then lasts to the end)",
        )),
    }
}

fn z_axis() -> Unit<Vector3<f64>> {
    Vector3::z_axis()
}

fn build_segment(
    config: &SegmentConfig,
    label: &str,
    t_start: f64,
    q_start: UnitQuaternion<f64>,
    is_last: bool,
    remaining: f64,
    orbital: &OrbitalMotion,
) -> Result<Segment, FieldError> {
    let field = |name: &str| format!("{label}.{name}");
    let profile_error = |name: &str, e: ProfileError| FieldError::new(field(name), e.to_string());
    let still = |duration: f64| RateProfile::ramp_hold_ramp(0.0, 0.25 * duration, duration);
    let (axis, profile, turn_axis, turn) = match config {
        SegmentConfig::Hold { duration_s } => {
            let duration = hold_duration(*duration_s, &field("duration_s"), is_last, remaining)?;
            let p = still(duration).map_err(|e| profile_error("duration_s", e))?;
            (Vector3::x_axis(), p.clone(), z_axis(), p)
        }
        SegmentConfig::OrbitalHold { duration_s } => {
            let duration = hold_duration(*duration_s, &field("duration_s"), is_last, remaining)?;
            let (normal, p) = orbital
                .following(&q_start, duration)
                .map_err(|e| profile_error("duration_s", e))?;
            let tp = still(duration).map_err(|e| profile_error("duration_s", e))?;
            (normal, p, z_axis(), tp)
        }
        SegmentConfig::OrbitalSlew {
            axis,
            angle_deg,
            peak_rate_deg_s,
            max_accel_deg_s2,
        } => {
            let peak = positive(*peak_rate_deg_s, &field("peak_rate_deg_s"))? * DEG;
            let accel = positive(*max_accel_deg_s2, &field("max_accel_deg_s2"))? * DEG;
            if !angle_deg.is_finite() || angle_deg.abs() < 1e-6 {
                return Err(FieldError::new(
                    field("angle_deg"),
                    format!("must be finite and nonzero (got {angle_deg})"),
                ));
            }
            let axis = unit_axis(axis, &field("axis"))?;
            let tp = slew_profile(angle_deg * DEG, peak, accel)
                .map_err(|e| profile_error("peak_rate_deg_s", e))?;
            let (normal, p) = orbital
                .following(&q_start, tp.duration())
                .map_err(|e| profile_error("peak_rate_deg_s", e))?;
            (normal, p, axis, tp)
        }
        SegmentConfig::Scan {
            duration_s,
            axis,
            rate_deg_s,
            turn_axis,
            turn_rate_deg_s,
            ramp_s,
        } => {
            let duration = positive(*duration_s, &field("duration_s"))?;
            let ramp = positive(*ramp_s, &field("ramp_s"))?;
            if 2.0 * ramp > duration {
                return Err(FieldError::new(
                    field("ramp_s"),
                    format!("two ramps of {ramp} s do not fit in duration_s = {duration}"),
                ));
            }
            let axis = unit_axis(axis, &field("axis"))?;
            let turn_axis = match turn_axis {
                Some(a) => unit_axis(a, &field("turn_axis"))?,
                None => z_axis(),
            };
            for (v, name) in [
                (*rate_deg_s, "rate_deg_s"),
                (*turn_rate_deg_s, "turn_rate_deg_s"),
            ] {
                if !v.is_finite() {
                    return Err(FieldError::new(
                        field(name),
                        format!("must be finite (got {v})"),
                    ));
                }
            }
            let p = RateProfile::ramp_hold_ramp(rate_deg_s * DEG, ramp, duration)
                .map_err(|e| profile_error("ramp_s", e))?;
            let tp = RateProfile::ramp_hold_ramp(turn_rate_deg_s * DEG, ramp, duration)
                .map_err(|e| profile_error("ramp_s", e))?;
            (axis, p, turn_axis, tp)
        }
        SegmentConfig::Slew {
            axis,
            angle_deg,
            target_q_inertial_to_body,
            peak_rate_deg_s,
            max_accel_deg_s2,
        } => {
            let peak = positive(*peak_rate_deg_s, &field("peak_rate_deg_s"))? * DEG;
            let accel = positive(*max_accel_deg_s2, &field("max_accel_deg_s2"))? * DEG;
            let (axis, angle) = match (axis, angle_deg, target_q_inertial_to_body) {
                (Some(axis), Some(angle), None) => {
                    if !angle.is_finite() || angle.abs() < 1e-6 {
                        return Err(FieldError::new(
                            field("angle_deg"),
                            format!("must be finite and nonzero (got {angle})"),
                        ));
                    }
                    (unit_axis(axis, &field("axis"))?, angle * DEG)
                }
                (None, None, Some(target)) => {
                    let target = unit_quaternion(target, &field("target_q_inertial_to_body"))?;
                    eigenaxis_to(&q_start, &target).ok_or_else(|| {
                        FieldError::new(
                            field("target_q_inertial_to_body"),
                            "is the attitude already held there",
                        )
                    })?
                }
                _ => return Err(FieldError::new(
                    label.to_string(),
                    "a slew needs either `axis` and `angle_deg`, or `target_q_inertial_to_body`",
                )),
            };
            let p = slew_profile(angle, peak, accel)
                .map_err(|e| profile_error("peak_rate_deg_s", e))?;
            let duration = p.duration();
            let tp = still(duration).map_err(|e| profile_error("peak_rate_deg_s", e))?;
            (axis, p, z_axis(), tp)
        }
        SegmentConfig::Spline {
            axis,
            rate_knots,
            turn_axis,
            turn_rate_knots,
        } => {
            let axis = unit_axis(axis, &field("axis"))?;
            let p = RateProfile::from_knots(&knots_rad(rate_knots))
                .map_err(|e| profile_error("rate_knots", e))?;
            let turn_axis = match turn_axis {
                Some(a) => unit_axis(a, &field("turn_axis"))?,
                None => z_axis(),
            };
            let tp = match turn_rate_knots {
                Some(k) => RateProfile::from_knots(&knots_rad(k))
                    .map_err(|e| profile_error("turn_rate_knots", e))?,
                None => RateProfile::constant(0.0, p.duration())
                    .map_err(|e| profile_error("rate_knots", e))?,
            };
            if (tp.duration() - p.duration()).abs() > 1e-9 {
                return Err(FieldError::new(
                    field("turn_rate_knots"),
                    format!(
                        "must end at the same time as rate_knots ({} s, not {} s)",
                        p.duration(),
                        tp.duration()
                    ),
                ));
            }
            (axis, p, turn_axis, tp)
        }
        SegmentConfig::Coning {
            duration_s,
            half_angle_deg,
            cone_rate_deg_s,
        } => {
            let duration = positive(*duration_s, &field("duration_s"))?;
            let theta = half_angle_deg * DEG;
            if !theta.is_finite() || theta.abs() >= std::f64::consts::FRAC_PI_2 {
                return Err(FieldError::new(
                    field("half_angle_deg"),
                    format!("must be in (-90, 90) (got {half_angle_deg})"),
                ));
            }
            if !cone_rate_deg_s.is_finite() {
                return Err(FieldError::new(field("cone_rate_deg_s"), "must be finite"));
            }
            let omega = cone_rate_deg_s * DEG;
            // e1 = R(C)ᵀ ẑ = (0, sin θ, cos θ) for C = exp(x̂ θ/2).
            let e1 = Unit::new_normalize(Vector3::new(0.0, theta.sin(), theta.cos()));
            let p = RateProfile::constant(omega, duration)
                .map_err(|e| profile_error("duration_s", e))?;
            let tp = RateProfile::constant(-omega, duration)
                .map_err(|e| profile_error("duration_s", e))?;
            (e1, p, z_axis(), tp)
        }
    };
    Ok(Segment {
        t_start,
        q_start,
        axis,
        profile,
        turn_axis,
        turn,
    })
}

/// Axis and angle (≤ π) of the body rotation taking `from` to `to`:
/// to = from ∘ exp(axis·angle/2).
fn eigenaxis_to(
    from: &UnitQuaternion<f64>,
    to: &UnitQuaternion<f64>,
) -> Option<(Unit<Vector3<f64>>, f64)> {
    let mut relative = from.inverse() * to;
    if relative.w < 0.0 {
        relative = UnitQuaternion::from_quaternion(-relative.into_inner());
    }
    relative.axis_angle().filter(|(_, angle)| *angle > 1e-9)
}

fn check_join(previous: &Segment, next: &Segment, label: &str) -> Result<(), FieldError> {
    let end = previous.state(previous.duration());
    let start = next.state(0.0);
    let rate_jump = (end.omega_body - start.omega_body).norm();
    let accel_jump = (end.omega_dot_body - start.omega_dot_body).norm();
    if rate_jump > JOIN_TOLERANCE || accel_jump > JOIN_TOLERANCE {
        return Err(FieldError::new(
            label.to_string(),
            format!(
                "starts with a jump of {:.6} deg/s in rate and {:.6} deg/s² in angular \
                 acceleration from the previous segment's end (the truth must be C²; \
                 coning is only allowed first)",
                rate_jump / DEG,
                accel_jump / DEG
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::orbit::CircularOrbit;
    use crate::scenario::ScenarioFile;
    use approx::assert_abs_diff_eq;
    use std::path::Path;

    fn trajectory(segments: &str) -> Trajectory {
        let text = format!("name = \"t\"\nduration_s = 400\n{segments}");
        let file = ScenarioFile::parse(&text, Path::new("t.toml")).unwrap();
        Trajectory::from_scenario(&file.scenario).unwrap()
    }

    fn mixed() -> Trajectory {
        trajectory(
            r#"
[[segment]]
kind = "scan"
duration_s = 100
axis = [1, 0.2, 0]
rate_deg_s = 0.8
turn_axis = [0, 0.3, 1]
turn_rate_deg_s = 0.4
ramp_s = 10
[[segment]]
kind = "slew"
axis = [0, 1, 0]
angle_deg = 90
peak_rate_deg_s = 5
max_accel_deg_s2 = 1
[[segment]]
kind = "spline"
axis = [1, 1, 1]
rate_knots = [[0, 0], [5, 1], [20, 1], [30, -0.5], [40, 0]]
turn_axis = [1, 0, 0]
turn_rate_knots = [[0, 0], [10, 0.3], [40, 0]]
[[segment]]
kind = "hold"
"#,
        )
    }

    /// Body rate from the attitude alone: ω = 2 vec(Λ̃ ∘ Λ̇), Λ̇ by central difference.
    fn rate_from_attitude(traj: &Trajectory, t: f64) -> Vector3<f64> {
        let h = 1e-4;
        let q = traj.state(t).q_inertial_to_body.into_inner();
        let qp = traj.state(t + h).q_inertial_to_body.into_inner();
        let qm = traj.state(t - h).q_inertial_to_body.into_inner();
        let dq = (qp - qm) / (2.0 * h);
        (q.conjugate() * dq).vector() * 2.0
    }

    #[test]
    fn rate_is_the_derivative_of_the_attitude() {
        let traj = mixed();
        for &t in &[3.0, 47.3, 99.0, 105.0, 121.7, 140.0, 150.0, 163.0, 190.0] {
            let omega = traj.state(t).omega_body;
            let numeric = rate_from_attitude(&traj, t);
            assert_abs_diff_eq!((omega - numeric).norm(), 0.0, epsilon = 1e-9);
        }
    }

    const NADIR_PLAN: &str = r#"initial_q_orbital_to_body = [1, 0, 0, 0]
[[segment]]
kind = "orbital_hold"
duration_s = 50
[[segment]]
kind = "orbital_slew"
axis = [1, 0, 0]
angle_deg = 30
peak_rate_deg_s = 1.9
max_accel_deg_s2 = 0.5
[[segment]]
kind = "orbital_hold"
duration_s = 40
[[segment]]
kind = "orbital_slew"
axis = [0, 0, 1]
angle_deg = -30
peak_rate_deg_s = 1.5
max_accel_deg_s2 = 0.5
[[segment]]
kind = "orbital_hold"
"#;

    fn nadir() -> (Trajectory, CircularOrbit, f64) {
        let text = format!("name = \"t\"\nduration_s = 400\n{NADIR_PLAN}");
        let file = ScenarioFile::parse(&text, Path::new("t.toml")).unwrap();
        let s = &file.scenario;
        let traj = Trajectory::from_scenario(s).unwrap();
        (traj, CircularOrbit::new(&s.orbit), s.time.vehicle_start_s)
    }

    /// Roll, yaw, pitch (deg) of the body relative to O at run time t.
    fn orbital_angles_deg(
        traj: &Trajectory,
        orbit: &CircularOrbit,
        start: f64,
        t: f64,
    ) -> [f64; 3] {
        let q_io = orbit.q_inertial_to_orbital(start + t);
        crate::orbit::roll_yaw_pitch_312(&q_io, &traj.state(t).q_inertial_to_body)
            .map(f64::to_degrees)
    }

    #[test]
    fn orbital_pointing_follows_the_orbital_frame_and_slews_relative_to_it() {
        let (traj, orbit, start) = nadir();
        let starts = traj.segment_starts();
        let ends = [starts[1], starts[2], starts[3], starts[4], 400.0];
        // Within each orbital hold the attitude relative to O is constant,
        // and each survey slew ends at its angle relative to O.
        let expected: [[f64; 3]; 5] = [
            [0.0, 0.0, 0.0],
            [30.0, 0.0, 0.0],
            [30.0, 0.0, 0.0],
            [30.0, 0.0, -30.0],
            [30.0, 0.0, -30.0],
        ];
        let mut worst: f64 = 0.0;
        for (k, (&a, &b)) in starts.iter().zip(&ends).enumerate() {
            if k % 2 == 1 {
                continue; // a slew
            }
            for q in 0..=10 {
                let t = a + (b - a) * f64::from(q) / 10.0;
                let got = orbital_angles_deg(&traj, &orbit, start, t);
                let want = expected[k];
                // The second slew is a pitch about the rolled body z, so the
                // 3-1-2 angles of roll-then-pitch: compare the rotation instead.
                let q_want =
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), want[0].to_radians())
                        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), want[2].to_radians());
                let q_got = orbit.q_inertial_to_orbital(start + t).inverse()
                    * traj.state(t).q_inertial_to_body;
                worst = worst.max(q_got.angle_to(&q_want));
                if k < 3 {
                    assert_abs_diff_eq!(got[0], want[0], epsilon = 1e-9);
                }
            }
        }
        // Achieved 7.7e-16 rad: rounding only (the form is exact).
        println!("attitude relative to O: worst {worst:.3e} rad");
        assert!(worst < 1e-14, "attitude relative to O off by {worst:e} rad");
        // The body turns at the orbit rate (0.0608 deg/s at 700 km) in the holds.
        let rate = traj.state(20.0).omega_body.norm().to_degrees();
        assert_abs_diff_eq!(rate, orbit.mean_motion().to_degrees(), epsilon = 1e-12);
        assert_abs_diff_eq!(rate, 0.0608, epsilon = 1e-4);
        assert!(traj.rate_bound().to_degrees() < 2.0);
    }

    #[test]
    fn orbital_rate_and_acceleration_are_the_derivatives() {
        let (traj, _, _) = nadir();
        let h = 1e-5;
        for &t in &[3.0, 51.0, 57.3, 70.0, 95.0, 131.0, 140.2, 150.0, 300.0] {
            let s = traj.state(t);
            assert_abs_diff_eq!(
                (s.omega_body - rate_from_attitude(&traj, t)).norm(),
                0.0,
                epsilon = 1e-9
            );
            let numeric = (traj.state(t + h).omega_body - traj.state(t - h).omega_body) / (2.0 * h);
            assert_abs_diff_eq!((s.omega_dot_body - numeric).norm(), 0.0, epsilon = 1e-8);
        }
    }

    #[test]
    fn orbital_segments_join_only_where_the_rate_is_the_orbit_rate() {
        let text = "name = \"t\"\nduration_s = 100\ninitial_q_orbital_to_body = [1, 0, 0, 0]\n[[segment]]\nkind = \"orbital_hold\"\nduration_s = 10\n[[segment]]\nkind = \"hold\"\n";
        let msg = ScenarioFile::parse(text, Path::new("t.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("segment #2 (hold)") && msg.contains("jump"),
            "{msg}"
        );
        let both = "name = \"t\"\nduration_s = 10\ninitial_q_orbital_to_body = [1, 0, 0, 0]\ninitial_q_inertial_to_body = [0, 1, 0, 0]\n[[segment]]\nkind = \"orbital_hold\"\n";
        let msg = ScenarioFile::parse(both, Path::new("t.toml"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("initial_q_inertial_to_body"), "{msg}");
    }

    #[test]
    fn angular_acceleration_is_the_derivative_of_the_rate() {
        let traj = mixed();
        let h = 1e-5;
        for &t in &[3.0, 47.3, 99.0, 105.0, 121.7, 150.0, 163.0] {
            let s = traj.state(t);
            let numeric = (traj.state(t + h).omega_body - traj.state(t - h).omega_body) / (2.0 * h);
            assert_abs_diff_eq!((s.omega_dot_body - numeric).norm(), 0.0, epsilon = 1e-10);
        }
    }

    #[test]
    fn slew_reaches_its_angle_at_its_peak_rate() {
        let traj = mixed();
        let starts = traj.segment_starts();
        let (t0, t1) = (starts[1], starts[2]);
        let q0 = traj.state(t0).q_inertial_to_body;
        let q1 = traj.state(t1).q_inertial_to_body;
        let (axis, angle) = (q0.inverse() * q1).axis_angle().unwrap();
        assert_abs_diff_eq!(angle, 90.0 * DEG, epsilon = 1e-12);
        assert_abs_diff_eq!(
            (axis.into_inner() - Vector3::y()).norm(),
            0.0,
            epsilon = 1e-12
        );
        let peak = (0..=1000)
            .map(|i| {
                traj.state(t0 + (t1 - t0) * f64::from(i) / 1000.0)
                    .omega_body
                    .norm()
            })
            .fold(0.0, f64::max);
        assert_abs_diff_eq!(peak, 5.0 * DEG, epsilon = 1e-9);
    }

    #[test]
    fn slew_profile_lowers_the_peak_for_small_angles() {
        // 10° at 5 deg/s and 1 deg/s² cannot reach the peak: w = sqrt(θ a / h'max).
        let p = slew_profile(10.0 * DEG, 5.0 * DEG, 1.0 * DEG).unwrap();
        assert_abs_diff_eq!(p.total_angle(), 10.0 * DEG, epsilon = 1e-15);
        assert_abs_diff_eq!(
            p.peak_rate(),
            (10.0 / SMOOTHSTEP_PEAK_SLOPE).sqrt() * DEG,
            epsilon = 1e-15
        );
        assert_abs_diff_eq!(p.peak_accel(), 1.0 * DEG, epsilon = 1e-15);
        let n = slew_profile(-120.0 * DEG, 5.0 * DEG, 1.0 * DEG).unwrap();
        assert_abs_diff_eq!(n.total_angle(), -120.0 * DEG, epsilon = 1e-14);
        assert_abs_diff_eq!(n.peak_accel(), 1.0 * DEG, epsilon = 1e-15);
    }

    #[test]
    fn slew_to_target_arrives_there() {
        let target = UnitQuaternion::from_euler_angles(0.4, -1.1, 2.0);
        let c = target.into_inner();
        let traj = trajectory(&format!(
            "[[segment]]\nkind = \"slew\"\ntarget_q_inertial_to_body = [{}, {}, {}, {}]\npeak_rate_deg_s = 4\nmax_accel_deg_s2 = 0.5\n",
            c.w, c.i, c.j, c.k
        ));
        let q_end = traj.state(traj.plan_end() + 5.0).q_inertial_to_body;
        assert_abs_diff_eq!(q_end.angle_to(&target), 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(traj.state(traj.plan_end() + 5.0).omega_body.norm(), 0.0);
    }

    #[test]
    fn coning_matches_the_classical_closed_form() {
        let (theta, rate) = (0.7 * DEG, 90.0 * DEG);
        let traj = trajectory(
            "initial_q_inertial_to_body = [0.5, 0.5, -0.5, 0.5]\n[[segment]]\nkind = \"coning\"\nduration_s = 400\nhalf_angle_deg = 0.7\ncone_rate_deg_s = 90\n",
        );
        let q0 = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.5, 0.5, -0.5, 0.5));
        let c = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), theta);
        for i in 0..=400 {
            let t = f64::from(i) * 0.987;
            let a = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rate * t);
            let closed = q0 * c.inverse() * a * c * a.inverse();
            let s = traj.state(t);
            assert_abs_diff_eq!(s.q_inertial_to_body.angle_to(&closed), 0.0, epsilon = 1e-11);
            let (st, ct) = theta.sin_cos();
            let w = Vector3::new(-st * (rate * t).sin(), st * (rate * t).cos(), ct - 1.0) * rate;
            assert_abs_diff_eq!((s.omega_body - w).norm(), 0.0, epsilon = 1e-14);
        }
    }

    #[test]
    fn a_jump_in_rate_between_segments_is_rejected() {
        let text = "name = \"t\"\nduration_s = 100\n[[segment]]\nkind = \"hold\"\nduration_s = 10\n[[segment]]\nkind = \"coning\"\nduration_s = 10\nhalf_angle_deg = 1\ncone_rate_deg_s = 10\n";
        let msg = ScenarioFile::parse(text, Path::new("t.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("segment #2 (coning)") && msg.contains("jump"),
            "{msg}"
        );
    }

    #[test]
    fn rate_to_rate_spline_joins_are_accepted() {
        let traj = trajectory(
            "[[segment]]\nkind = \"spline\"\naxis = [0, 0, 1]\nrate_knots = [[0, 0], [10, 2]]\n[[segment]]\nkind = \"spline\"\naxis = [0, 0, 2]\nrate_knots = [[0, 2], [10, 2], [20, 0]]\n",
        );
        assert_abs_diff_eq!(traj.state(10.0).omega_body.z, 2.0 * DEG, epsilon = 1e-15);
        assert_eq!(traj.breakpoints_within(0.0, 100.0), &[10.0, 20.0, 30.0]);
    }

    #[test]
    fn slew_needs_axis_and_angle_or_target() {
        let text = "name = \"t\"\nduration_s = 100\n[[segment]]\nkind = \"slew\"\naxis = [1, 0, 0]\npeak_rate_deg_s = 1\nmax_accel_deg_s2 = 1\n";
        let msg = ScenarioFile::parse(text, Path::new("t.toml"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("segment #1 (slew)"), "{msg}");
    }
}
