//! QUEST solution of Wahba's problem (Shuster & Oh 1981), used by the off-line
//! alignment of the paper §4 ("the alignment problem is solved on the values of
//! units ê^a in basis A and the units ê^g in basis G using QUEST algorithm").
//!
//! Wahba's problem: given unit vectors b_i measured in a "body" basis and the
//! same directions r_i known in a "reference" basis, with weights w_i > 0, find
//! the orthogonal attitude matrix A minimising Σ w_i |b_i − A r_i|². With the
//! attitude profile matrix B = Σ w_i b_i r_iᵀ, z = Σ w_i b_i × r_i, S = B + Bᵀ,
//! σ = tr B, Davenport's matrix
//!
//! ```text
//!     K = | S − σI   z |      (Shuster's vector-first quaternion layout)
//!         | zᵀ       σ |
//! ```
//! has the optimal quaternion as the eigenvector of its largest eigenvalue
//! λ_max. QUEST finds λ_max by Newton–Raphson on the characteristic equation
//! λ⁴ − (a + b)λ² − cλ + (ab + cσ − d) = 0 with a = σ² − κ, b = σ² + zᵀz,
//! c = Δ + zᵀSz, d = zᵀS²z, κ = tr adj S, Δ = det S, starting from λ₀ = Σ w_i,
//! and then the eigenvector analytically: α = λ² − σ² + κ, β = λ − σ,
//! γ = (λ + σ)α − Δ, X = (αI + βS + S²)z, q̄ = (X, γ)/|(X, γ)| (this is the
//! Gibbs/Rodrigues solution Y = X/γ written so that γ → 0 is harmless).
//!
//! Near 180° γ → 0 and X → 0 together, so the eigenvector is lost in rounding.
//! We use Shuster's method of sequential rotations: the reference basis is
//! rotated by 180° about x, y or z (which only flips the signs of two columns
//! of B), and of the four candidates the one with the largest |γ| is solved.
//! (X, γ) is a column of adj(λ_max I − K) = Π_{j≠max}(λ_max − λ_j)·q̄q̄ᵀ, so
//! |γ| ∝ q₄² and the chosen candidate always has |q₄| ≥ ½: no 180° case remains.
//!
//! Frame convention ([`crate::estimator::types`]): the result is returned as the Hamilton
//! quaternion `q_reference_to_body` with
//! `q_reference_to_body.transform_vector(&v_body) = v_reference`, i.e. its
//! rotation matrix is Aᵀ. Shuster's q̄ = (q, q₄) with
//! A(q̄) = (q₄² − |q|²)I + 2qqᵀ − 2q₄[q×] is exactly the Hamilton (q₄, q) of Aᵀ.
//!
//! The accumulator [`AttitudeProfile`] holds only sufficient statistics (B, the
//! reference scatter Σ w r rᵀ, Σ w, the count): fixed size, no allocation, so
//! the calibration can feed it for hours. [`Conditioning`] reports the
//! eigenvalue gap λ_max − λ₂ of K (zero when the attitude is not unique, e.g.
//! all vectors parallel) and the smallest eigenvalue of the scatter matrix
//! (zero when the directions span less than 3-D), both divided by Σ w.
//!
//! ```
//! use ads_gateway::estimator::calibration::quest::AttitudeProfile;
//! use nalgebra::{UnitQuaternion, Vector3};
//!
//! let q_reference_to_body = UnitQuaternion::from_scaled_axis(Vector3::new(0.1, -0.2, 0.3));
//! let mut profile = AttitudeProfile::new();
//! for r in [Vector3::x(), Vector3::y(), Vector3::new(1.0, 1.0, 1.0).normalize()] {
//!     let b = q_reference_to_body.inverse_transform_vector(&r);
//!     profile.add(&b, &r, 1.0).unwrap();
//! }
//! let solution = profile.solve().unwrap();
//! assert!(solution.q_reference_to_body.angle_to(&q_reference_to_body) < 1e-12);
//! ```

use nalgebra::{Matrix3, Matrix4, Quaternion, SymmetricEigen, UnitQuaternion, Vector3};

/// Newton–Raphson iteration limit; well-conditioned data converges in 2–4.
const MAX_NEWTON_ITERATIONS: u32 = 100;

/// Below this relative eigenvalue gap (λ_max − λ₂)/Σw the attitude is not
/// determined by the data (parallel vectors); solving is refused.
pub const DEGENERATE_RELATIVE_GAP: f64 = 1e-10;

/// Why Wahba's problem could not be solved.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum QuestError {
    #[error("no vector pairs")]
    /// No vector pair accumulated.
    NoObservations,
    #[error("non-finite vector or weight")]
    /// A non-finite vector or weight.
    NonFinite,
    #[error("zero-length vector")]
    /// A zero-length vector.
    ZeroVector,
    #[error("weight {0} is not positive")]
    /// A weight ≤ 0.
    NonPositiveWeight(f64),
    /// λ_max is (numerically) a multiple eigenvalue: the attitude is not unique.
    #[error("degenerate geometry: relative eigenvalue gap {relative_gap:e}")]
    Degenerate {
        /// (λ_max − λ_2)/λ_max.
        relative_gap: f64,
    },
    #[error("Newton-Raphson on the characteristic equation did not converge")]
    /// Newton–Raphson did not converge.
    NotConverged,
}

/// The solution of Wahba's problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuestSolution {
    /// `q_reference_to_body.transform_vector(&v_body) = v_reference`.
    pub q_reference_to_body: UnitQuaternion<f64>,
    /// Largest eigenvalue of K.
    pub lambda_max: f64,
    /// Wahba loss at the optimum, ½ Σ w|b − A r|² = Σ w − λ_max (≥ 0 up to rounding).
    pub loss: f64,
    /// Newton–Raphson iterations used (0 for the q-method).
    pub iterations: u32,
    /// Axis (0 = x, 1 = y, 2 = z) of the 180° sequential rotation used, if any.
    pub sequential_rotation_axis: Option<usize>,
}

impl QuestSolution {
    /// The attitude matrix A of Wahba's problem: b = A r.
    pub fn attitude_matrix(&self) -> Matrix3<f64> {
        self.q_reference_to_body
            .to_rotation_matrix()
            .matrix()
            .transpose()
    }
}

/// How well the data determine the attitude (all figures divided by Σ w, so
/// they are dimensionless and independent of how many pairs were added).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditioning {
    /// (λ_max − λ₂)/Σw of K, in [0, 2]; 0 = attitude not unique.
    pub relative_eigen_gap: f64,
    /// Smallest eigenvalue of Σ w r rᵀ / Σ w, in [0, 1/3]; 1/3 = isotropic
    /// directions, 0 = all directions in one plane (or one line).
    pub min_scatter_eigenvalue: f64,
    /// Largest eigenvalue of K divided by Σw (1 for exact data).
    pub relative_lambda_max: f64,
}

/// Sufficient statistics of a set of weighted vector pairs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeProfile {
    /// B = Σ w b rᵀ.
    profile: Matrix3<f64>,
    /// Σ w r rᵀ (reference directions).
    reference_scatter: Matrix3<f64>,
    total_weight: f64,
    count: u64,
}

impl Default for AttitudeProfile {
    fn default() -> Self {
        Self::new()
    }
}

impl AttitudeProfile {
    /// An empty profile.
    pub fn new() -> Self {
        Self {
            profile: Matrix3::zeros(),
            reference_scatter: Matrix3::zeros(),
            total_weight: 0.0,
            count: 0,
        }
    }

    /// Adds one pair; both vectors are normalised here, so any length > 0 will do.
    pub fn add(
        &mut self,
        body: &Vector3<f64>,
        reference: &Vector3<f64>,
        weight: f64,
    ) -> Result<(), QuestError> {
        if !(body.iter().all(|c| c.is_finite())
            && reference.iter().all(|c| c.is_finite())
            && weight.is_finite())
        {
            return Err(QuestError::NonFinite);
        }
        if weight <= 0.0 {
            return Err(QuestError::NonPositiveWeight(weight));
        }
        let (body_norm, reference_norm) = (body.norm(), reference.norm());
        if body_norm == 0.0 || reference_norm == 0.0 {
            return Err(QuestError::ZeroVector);
        }
        let b = body / body_norm;
        let r = reference / reference_norm;
        self.profile += weight * b * r.transpose();
        self.reference_scatter += weight * r * r.transpose();
        self.total_weight += weight;
        self.count += 1;
        Ok(())
    }

    /// Adds all pairs of another profile (e.g. one calibration session to another).
    pub fn merge(&mut self, other: &AttitudeProfile) {
        self.profile += other.profile;
        self.reference_scatter += other.reference_scatter;
        self.total_weight += other.total_weight;
        self.count += other.count;
    }

    /// Forget every pair.
    pub fn clear(&mut self) {
        *self = Self::new();
    }

    /// The attitude profile matrix B = Σ w b rᵀ.
    pub fn attitude_profile_matrix(&self) -> &Matrix3<f64> {
        &self.profile
    }

    /// Σ w r rᵀ over the reference directions.
    pub fn reference_scatter(&self) -> &Matrix3<f64> {
        &self.reference_scatter
    }

    /// Σw.
    pub fn total_weight(&self) -> f64 {
        self.total_weight
    }

    /// Pairs accumulated.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Davenport's K (Shuster layout: vector part first, scalar last).
    pub fn davenport_matrix(&self) -> Matrix4<f64> {
        davenport_matrix(&self.profile)
    }

    /// Eigen-decomposition based conditioning figures (fixed-size, no allocation).
    pub fn conditioning(&self) -> Result<Conditioning, QuestError> {
        if self.count == 0 || self.total_weight <= 0.0 {
            return Err(QuestError::NoObservations);
        }
        let k_eigen = SymmetricEigen::new(self.davenport_matrix());
        let (largest, second) = two_largest(k_eigen.eigenvalues.as_slice());
        let scatter_eigen = SymmetricEigen::new(self.reference_scatter);
        let min_scatter = scatter_eigen
            .eigenvalues
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        Ok(Conditioning {
            relative_eigen_gap: (largest - second) / self.total_weight,
            min_scatter_eigenvalue: min_scatter.max(0.0) / self.total_weight,
            relative_lambda_max: largest / self.total_weight,
        })
    }

    /// QUEST: Newton–Raphson for λ_max, analytic eigenvector, sequential
    /// rotations against the 180° singularity. Refuses degenerate data.
    pub fn solve(&self) -> Result<QuestSolution, QuestError> {
        let conditioning = self.conditioning()?;
        if conditioning.relative_eigen_gap < DEGENERATE_RELATIVE_GAP {
            return Err(QuestError::Degenerate {
                relative_gap: conditioning.relative_eigen_gap,
            });
        }
        let invariants = ProfileInvariants::of(&self.profile);
        let (lambda_max, iterations) = newton_lambda_max(&invariants, self.total_weight)?;

        let mut best: Option<(f64, Option<usize>, Vector3<f64>)> = None;
        for axis in [None, Some(0), Some(1), Some(2)] {
            let rotated = rotate_reference_by_half_turn(&self.profile, axis);
            let (x, gamma) = gibbs_numerator(&ProfileInvariants::of(&rotated), lambda_max);
            if best.as_ref().is_none_or(|(g, _, _)| gamma.abs() > g.abs()) {
                best = Some((gamma, axis, x));
            }
        }
        let Some((gamma, axis, x)) = best else {
            return Err(QuestError::NotConverged);
        };
        let norm = (gamma * gamma + x.norm_squared()).sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            return Err(QuestError::NotConverged);
        }
        // Hamilton (q₄, q) of Aᵀ for the (possibly rotated) reference basis.
        let q_rotated_reference_to_body = UnitQuaternion::from_quaternion(Quaternion::new(
            gamma / norm,
            x.x / norm,
            x.y / norm,
            x.z / norm,
        ));
        let q_reference_to_body = half_turn(axis) * q_rotated_reference_to_body;
        Ok(QuestSolution {
            q_reference_to_body,
            lambda_max,
            loss: self.total_weight - lambda_max,
            iterations,
            sequential_rotation_axis: axis,
        })
    }

    /// Davenport's q-method: the eigenvector of K's largest eigenvalue by a
    /// symmetric eigen-decomposition. Slower than [`Self::solve`], no special
    /// cases; the reference the QUEST tests compare with.
    pub fn solve_q_method(&self) -> Result<QuestSolution, QuestError> {
        if self.count == 0 || self.total_weight <= 0.0 {
            return Err(QuestError::NoObservations);
        }
        let eigen = SymmetricEigen::new(self.davenport_matrix());
        let values = eigen.eigenvalues.as_slice();
        let (largest, second) = two_largest(values);
        let relative_gap = (largest - second) / self.total_weight;
        if relative_gap < DEGENERATE_RELATIVE_GAP {
            return Err(QuestError::Degenerate { relative_gap });
        }
        let mut index = 0;
        for (i, value) in values.iter().enumerate() {
            if *value > values[index] {
                index = i;
            }
        }
        let v = eigen.eigenvectors.column(index);
        let q_reference_to_body =
            UnitQuaternion::from_quaternion(Quaternion::new(v[3], v[0], v[1], v[2]));
        Ok(QuestSolution {
            q_reference_to_body,
            lambda_max: largest,
            loss: self.total_weight - largest,
            iterations: 0,
            sequential_rotation_axis: None,
        })
    }
}

/// Convenience: solves Wahba's problem for a slice of (body, reference, weight).
pub fn solve_wahba(
    pairs: &[(Vector3<f64>, Vector3<f64>, f64)],
) -> Result<QuestSolution, QuestError> {
    let mut profile = AttitudeProfile::new();
    for (body, reference, weight) in pairs {
        profile.add(body, reference, *weight)?;
    }
    profile.solve()
}

fn davenport_matrix(b: &Matrix3<f64>) -> Matrix4<f64> {
    let s = b + b.transpose();
    let sigma = b.trace();
    let z = cross_vector(b);
    let mut k = Matrix4::zeros();
    k.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(s - Matrix3::identity() * sigma));
    k.fixed_view_mut::<3, 1>(0, 3).copy_from(&z);
    k.fixed_view_mut::<1, 3>(3, 0).copy_from(&z.transpose());
    k[(3, 3)] = sigma;
    k
}

/// z = Σ w b × r = (B₂₃ − B₃₂, B₃₁ − B₁₃, B₁₂ − B₂₁).
fn cross_vector(b: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        b[(1, 2)] - b[(2, 1)],
        b[(2, 0)] - b[(0, 2)],
        b[(0, 1)] - b[(1, 0)],
    )
}

fn two_largest(values: &[f64]) -> (f64, f64) {
    let mut largest = f64::NEG_INFINITY;
    let mut second = f64::NEG_INFINITY;
    for &v in values {
        if v > largest {
            second = largest;
            largest = v;
        } else if v > second {
            second = v;
        }
    }
    (largest, second)
}

/// The scalars QUEST needs from B.
struct ProfileInvariants {
    s: Matrix3<f64>,
    z: Vector3<f64>,
    sigma: f64,
    kappa: f64,
    delta: f64,
}

impl ProfileInvariants {
    fn of(b: &Matrix3<f64>) -> Self {
        let s = b + b.transpose();
        let adjugate_trace = s[(1, 1)] * s[(2, 2)] - s[(1, 2)] * s[(2, 1)] + s[(0, 0)] * s[(2, 2)]
            - s[(0, 2)] * s[(2, 0)]
            + s[(0, 0)] * s[(1, 1)]
            - s[(0, 1)] * s[(1, 0)];
        Self {
            s,
            z: cross_vector(b),
            sigma: b.trace(),
            kappa: adjugate_trace,
            delta: s.determinant(),
        }
    }
}

/// Largest root of the characteristic equation, Newton–Raphson from Σw.
fn newton_lambda_max(inv: &ProfileInvariants, total_weight: f64) -> Result<(f64, u32), QuestError> {
    let sz = inv.s * inv.z;
    let a = inv.sigma * inv.sigma - inv.kappa;
    let b = inv.sigma * inv.sigma + inv.z.norm_squared();
    let c = inv.delta + inv.z.dot(&sz);
    let d = sz.norm_squared();
    let constant = a * b + c * inv.sigma - d;
    let mut lambda = total_weight;
    for iteration in 1..=MAX_NEWTON_ITERATIONS {
        let l2 = lambda * lambda;
        let f = (l2 - (a + b)) * l2 - c * lambda + constant;
        let df = 4.0 * l2 * lambda - 2.0 * (a + b) * lambda - c;
        if df == 0.0 || !df.is_finite() {
            return Err(QuestError::NotConverged);
        }
        let step = f / df;
        lambda -= step;
        if step.abs() <= 4.0 * f64::EPSILON * total_weight {
            return Ok((lambda, iteration));
        }
    }
    Err(QuestError::NotConverged)
}

/// (X, γ) with X = (αI + βS + S²)z, γ = (λ + σ)α − Δ.
fn gibbs_numerator(inv: &ProfileInvariants, lambda: f64) -> (Vector3<f64>, f64) {
    let alpha = lambda * lambda - inv.sigma * inv.sigma + inv.kappa;
    let beta = lambda - inv.sigma;
    let gamma = (lambda + inv.sigma) * alpha - inv.delta;
    let sz = inv.s * inv.z;
    let x = alpha * inv.z + beta * sz + inv.s * sz;
    (x, gamma)
}

/// B for the reference basis turned by 180° about `axis`: r' = R r, B' = B R
/// with R = diag(±1) (+1 on the axis), i.e. two columns change sign.
fn rotate_reference_by_half_turn(b: &Matrix3<f64>, axis: Option<usize>) -> Matrix3<f64> {
    let mut rotated = *b;
    if let Some(axis) = axis {
        for column in 0..3 {
            if column != axis {
                for row in 0..3 {
                    rotated[(row, column)] = -rotated[(row, column)];
                }
            }
        }
    }
    rotated
}

/// q with q.transform_vector(v_rotated) = v_reference for the half turn above.
fn half_turn(axis: Option<usize>) -> UnitQuaternion<f64> {
    match axis {
        None => UnitQuaternion::identity(),
        Some(i) => {
            let mut v = Vector3::zeros();
            v[i] = 1.0;
            UnitQuaternion::from_quaternion(Quaternion::from_parts(0.0, v))
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::PI;

    fn random_unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
        loop {
            let v = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                return v / n;
            }
        }
    }

    fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(random_unit(rng) * rng.random_range(0.0..PI))
    }

    /// Exact pairs b = A r for the given attitude.
    fn exact_profile(
        q_reference_to_body: &UnitQuaternion<f64>,
        references: &[Vector3<f64>],
    ) -> AttitudeProfile {
        let mut profile = AttitudeProfile::new();
        for (i, r) in references.iter().enumerate() {
            let b = q_reference_to_body.inverse_transform_vector(r);
            profile.add(&b, r, 1.0 + i as f64).unwrap();
        }
        profile
    }

    #[test]
    fn exact_data_recovers_attitude_below_1e_9_rad() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..200 {
            let q_true = random_rotation(&mut rng);
            let references: Vec<_> = (0..4).map(|_| random_unit(&mut rng)).collect();
            let solution = exact_profile(&q_true, &references).solve().unwrap();
            assert!(solution.q_reference_to_body.angle_to(&q_true) < 1e-9);
            assert_abs_diff_eq!(solution.loss, 0.0, epsilon = 1e-12);
        }
    }

    #[test]
    fn attitude_matrix_maps_reference_to_body() {
        let q_true = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, 0.5, -0.7));
        let references = [Vector3::x(), Vector3::y(), Vector3::z()];
        let solution = exact_profile(&q_true, &references).solve().unwrap();
        let a = solution.attitude_matrix();
        for r in references {
            let b = q_true.inverse_transform_vector(&r);
            assert_abs_diff_eq!(a * r, b, epsilon = 1e-12);
        }
    }

    #[test]
    fn noisy_data_agrees_with_q_method_optimum() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let noise = 1e-3;
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let q_true = random_rotation(&mut rng);
            let mut profile = AttitudeProfile::new();
            for _ in 0..6 {
                let r = random_unit(&mut rng);
                let perturbation = random_unit(&mut rng) * noise;
                let b = q_true.inverse_transform_vector(&r) + perturbation;
                profile.add(&b, &r, rng.random_range(0.5..2.0)).unwrap();
            }
            let quest = profile.solve().unwrap();
            let q_method = profile.solve_q_method().unwrap();
            let disagreement = quest
                .q_reference_to_body
                .angle_to(&q_method.q_reference_to_body);
            worst = worst.max(disagreement);
            assert_abs_diff_eq!(quest.lambda_max, q_method.lambda_max, epsilon = 1e-12);
            // The noisy optimum is not the truth, but it is close to it.
            assert!(quest.q_reference_to_body.angle_to(&q_true) < 20.0 * noise);
        }
        eprintln!("worst QUEST vs q-method disagreement {worst:e} rad");
        assert!(
            worst < 1e-10,
            "worst QUEST vs q-method disagreement {worst:e} rad"
        );
    }

    #[test]
    fn optimum_is_a_minimum_of_the_wahba_loss() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let q_true = random_rotation(&mut rng);
        let mut pairs = Vec::new();
        for _ in 0..5 {
            let r = random_unit(&mut rng);
            let b = q_true.inverse_transform_vector(&r) + random_unit(&mut rng) * 1e-2;
            pairs.push((b.normalize(), r, 1.0));
        }
        let solution = solve_wahba(&pairs).unwrap();
        let loss = |q: &UnitQuaternion<f64>| -> f64 {
            pairs
                .iter()
                .map(|(b, r, w)| 0.5 * w * (b - q.inverse_transform_vector(r)).norm_squared())
                .sum()
        };
        let optimum = loss(&solution.q_reference_to_body);
        assert_abs_diff_eq!(optimum, solution.loss, epsilon = 1e-12);
        for _ in 0..100 {
            let nudge = UnitQuaternion::from_scaled_axis(random_unit(&mut rng) * 1e-4);
            assert!(loss(&(solution.q_reference_to_body * nudge)) > optimum);
        }
    }

    #[test]
    fn near_and_at_180_degrees() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let references: Vec<_> = (0..3).map(|_| random_unit(&mut rng)).collect();
        let angles_deg: [f64; 3] = [179.999, 179.999_999, 180.0];
        for axis in [
            Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            Vector3::new(1.0, -2.0, 0.5).normalize(),
        ] {
            for angle_deg in angles_deg {
                let q_true = UnitQuaternion::from_scaled_axis(axis * angle_deg.to_radians());
                let solution = exact_profile(&q_true, &references).solve().unwrap();
                let error = solution.q_reference_to_body.angle_to(&q_true);
                assert!(
                    error < 1e-9,
                    "{angle_deg} deg about {axis:?}: error {error:e}"
                );
            }
        }
    }

    #[test]
    fn half_turn_is_solved_through_a_sequential_rotation() {
        let q_true = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, PI));
        let references = [Vector3::x(), Vector3::y(), Vector3::new(0.0, 1.0, 1.0)];
        let solution = exact_profile(&q_true, &references).solve().unwrap();
        assert!(solution.sequential_rotation_axis.is_some());
        assert!(solution.q_reference_to_body.angle_to(&q_true) < 1e-12);
    }

    #[test]
    fn all_vectors_parallel_is_a_typed_error() {
        let q_true = UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 0.2, 0.3));
        let r = Vector3::new(1.0, 2.0, 3.0).normalize();
        let references = [r, r, r * 2.0];
        let profile = exact_profile(&q_true, &references);
        assert!(matches!(
            profile.solve(),
            Err(QuestError::Degenerate { .. })
        ));
        assert!(matches!(
            profile.solve_q_method(),
            Err(QuestError::Degenerate { .. })
        ));
        let conditioning = profile.conditioning().unwrap();
        assert!(conditioning.relative_eigen_gap < DEGENERATE_RELATIVE_GAP);
        assert_abs_diff_eq!(conditioning.min_scatter_eigenvalue, 0.0, epsilon = 1e-12);
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let mut profile = AttitudeProfile::new();
        assert_eq!(profile.solve(), Err(QuestError::NoObservations));
        let v = Vector3::x();
        assert_eq!(
            profile.add(&Vector3::new(f64::NAN, 0.0, 0.0), &v, 1.0),
            Err(QuestError::NonFinite)
        );
        assert_eq!(
            profile.add(&Vector3::zeros(), &v, 1.0),
            Err(QuestError::ZeroVector)
        );
        assert_eq!(
            profile.add(&v, &v, 0.0),
            Err(QuestError::NonPositiveWeight(0.0))
        );
        assert_eq!(profile.count(), 0);
    }

    #[test]
    fn conditioning_of_orthogonal_triad_is_isotropic() {
        let references = [Vector3::x(), Vector3::y(), Vector3::z()];
        let mut profile = AttitudeProfile::new();
        for r in references {
            profile.add(&r, &r, 1.0).unwrap();
        }
        let conditioning = profile.conditioning().unwrap();
        assert_abs_diff_eq!(
            conditioning.min_scatter_eigenvalue,
            1.0 / 3.0,
            epsilon = 1e-12
        );
        assert_abs_diff_eq!(conditioning.relative_lambda_max, 1.0, epsilon = 1e-12);
        // K for B = I: eigenvalues 3 (q₄) and −1 (three times): gap 4 / Σw(=3).
        assert_abs_diff_eq!(conditioning.relative_eigen_gap, 4.0 / 3.0, epsilon = 1e-12);
    }

    #[test]
    fn merging_profiles_equals_adding_all_pairs() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut all = AttitudeProfile::new();
        let mut first = AttitudeProfile::new();
        let mut second = AttitudeProfile::new();
        for i in 0..10 {
            let (b, r) = (random_unit(&mut rng), random_unit(&mut rng));
            all.add(&b, &r, 1.0).unwrap();
            if i < 5 { &mut first } else { &mut second }
                .add(&b, &r, 1.0)
                .unwrap();
        }
        first.merge(&second);
        assert_eq!(first.count(), all.count());
        assert_abs_diff_eq!(
            *first.attitude_profile_matrix(),
            *all.attitude_profile_matrix(),
            epsilon = 1e-14
        );
    }
}
