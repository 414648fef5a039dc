//! 1σ of the full gyro model's per-axis scale factors and non-orthogonality
//! (the split of [`GyroMatrix::decompose`]) from the calibration filter's
//! covariance of c = vec(N̂), N̂ = M̂⁻¹ row-major (index 3i + j), to first
//! order at the estimate.
//!
//! Derivation. N M = I gives δM = −M̂ δN M̂. Write M̂ = T̂R̂ and perturb both
//! factors, M̂ + δM = (T̂ + δT)(I + δK)R̂ with δT lower triangular and δK
//! skew: to first order X := T̂⁻¹ δM R̂ᵀ = Λ + δK, Λ = T̂⁻¹δT lower
//! triangular. The strict upper part of X is δK's, so
//! Λ_ii = X_ii and Λ_ij = X_ij + X_ji (i > j), and δT = T̂Λ. Then
//! δs_i = δT_ii and, for a = T_yx/T_xx (b = T_zx/T_xx, c = T_zy/T_yy),
//! δa = δT_yx/T_xx − T_yx δT_xx/T_xx².
//!
//! Near M̂ = I this is δs_i = −δN_ii, δa = −(δN_yx + δN_xy),
//! δb = −(δN_zx + δN_xz), δc = −(δN_zy + δN_yz): σ_a² = P₃₃ + P₁₁ + 2P₁₃,
//! etc. The exact linearisation at M̂ differs from it by terms of order
//! |M̂ − I| (the scale factor m, up to 5 %), which is why it is used.

use nalgebra::{Matrix3, SMatrix};

use super::gyro_model::{factors_of, GyroMatrix, PARAMETERS};
use crate::estimator::types::GyroMatrixSigma;

/// ∂(s_x, s_y, s_z, a, b, c)/∂c at the estimate `gyro` (module docs); the
/// identity's if T̂ is singular (it cannot be: the state keeps M̂ within a
/// few per mille of I).
pub fn decomposition_jacobian(gyro: &GyroMatrix) -> SMatrix<f64, 6, PARAMETERS> {
    let m = gyro.g_from_body();
    let (t, r) = factors_of(&m);
    let t_inverse = t.try_inverse().unwrap_or_else(Matrix3::identity);
    let mut jacobian = SMatrix::<f64, 6, PARAMETERS>::zeros();
    for k in 0..PARAMETERS {
        let mut dn = Matrix3::zeros();
        dn[(k / 3, k % 3)] = 1.0;
        let x = t_inverse * (-m * dn * m) * r.transpose();
        let lambda = Matrix3::from_fn(|i, j| match i.cmp(&j) {
            std::cmp::Ordering::Equal => x[(i, i)],
            std::cmp::Ordering::Greater => x[(i, j)] + x[(j, i)],
            std::cmp::Ordering::Less => 0.0,
        });
        let dt = t * lambda;
        let ratio = |i: usize, j: usize| {
            dt[(i, j)] / t[(j, j)] - t[(i, j)] * dt[(j, j)] / t[(j, j)].powi(2)
        };
        let column = [
            dt[(0, 0)],
            dt[(1, 1)],
            dt[(2, 2)],
            ratio(1, 0),
            ratio(2, 0),
            ratio(2, 1),
        ];
        for (row, value) in column.into_iter().enumerate() {
            jacobian[(row, k)] = value;
        }
    }
    jacobian
}

/// σ of the per-axis scale factors and of the non-orthogonality (rad) from
/// the covariance `p` of c: √diag(J P Jᵀ).
pub fn decomposition_sigma(
    gyro: &GyroMatrix,
    p: &SMatrix<f64, PARAMETERS, PARAMETERS>,
) -> GyroMatrixSigma {
    let j = decomposition_jacobian(gyro);
    let covariance = j * p * j.transpose();
    let sigma = |row: usize| covariance[(row, row)].max(0.0).sqrt();
    GyroMatrixSigma {
        scale_per_axis: [sigma(0), sigma(1), sigma(2)],
        nonorthogonality: [sigma(3), sigma(4), sigma(5)],
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::estimator::calibration::gyro_model::GyroModel;
    use crate::estimator::imu::compensation::Compensation;
    use crate::units::ARCSEC;
    use nalgebra::Vector3;

    /// full-gyro.toml's matrix: m = 0.005, D = (300, −200, 450) ppm,
    /// L = (12, −25, 18)″, and a Δ of tens of arcseconds.
    fn full_gyro_estimate() -> GyroMatrix {
        let mut t =
            Matrix3::identity() + Matrix3::from_diagonal(&Vector3::new(3e-4, -2e-4, 4.5e-4));
        t[(1, 0)] = 12.0 * ARCSEC;
        t[(2, 0)] = -25.0 * ARCSEC;
        t[(2, 1)] = 18.0 * ARCSEC;
        let delta = Vector3::new(20.0, -15.0, 30.0) * ARCSEC;
        let m = t * 1.005 * Compensation::misalignment_matrix(&delta);
        GyroMatrix {
            model: GyroModel::Full,
            inverse: m.try_inverse().unwrap(),
            ..GyroMatrix::identity(GyroModel::Full)
        }
    }

    fn parts(g: &GyroMatrix) -> [f64; 6] {
        let d = g.decompose();
        let (s, n) = (d.scale_per_axis, d.nonorthogonality);
        [s.x, s.y, s.z, n.x, n.y, n.z]
    }

    /// The Jacobian against central differences of decompose() of N̂
    /// perturbed element by element.
    #[test]
    fn jacobian_matches_decompose_of_perturbed_matrices() {
        let base = full_gyro_estimate();
        let j = decomposition_jacobian(&base);
        let h = 1e-6;
        let mut worst: f64 = 0.0;
        for k in 0..PARAMETERS {
            let (mut plus, mut minus) = (base, base);
            plus.inverse[(k / 3, k % 3)] += h;
            minus.inverse[(k / 3, k % 3)] -= h;
            let (p, m) = (parts(&plus), parts(&minus));
            for row in 0..6 {
                let numeric = (p[row] - m[row]) / (2.0 * h);
                worst = worst.max((numeric - j[(row, k)]).abs());
            }
        }
        let near_identity = decomposition_jacobian(&GyroMatrix::identity(GyroModel::Full));
        eprintln!(
            "worst |numeric − analytic| {worst:e}; near-identity formula off by {:e}",
            (j - near_identity).amax()
        );
        // today: 2.2e-10, the rounding of the differences; the near-identity
        // formula is off by 1.1e-2 here, ≈ (1 + m)² − 1 (cargo test -p
        // ads-gateway --lib decomposition_sigma -- --nocapture).
        assert!(worst < 5e-10, "worst |numeric − analytic| {worst:e}");
    }

    /// At M̂ = I the Jacobian is the near-identity formula of the module docs.
    #[test]
    fn at_the_identity_it_is_the_simple_formula() {
        let j = decomposition_jacobian(&GyroMatrix::identity(GyroModel::Full));
        let mut expected = SMatrix::<f64, 6, PARAMETERS>::zeros();
        for (row, columns) in [&[0][..], &[4], &[8], &[3, 1], &[6, 2], &[7, 5]]
            .into_iter()
            .enumerate()
        {
            for &k in columns {
                expected[(row, k)] = -1.0;
            }
        }
        assert!((j - expected).amax() < 1e-15, "{j}");
        // σ_a² = P₃₃ + P₁₁ + 2P₁₃ there.
        let mut p = SMatrix::<f64, PARAMETERS, PARAMETERS>::identity() * 4e-12;
        p[(1, 3)] = 1e-12;
        p[(3, 1)] = 1e-12;
        let sigma = decomposition_sigma(&GyroMatrix::identity(GyroModel::Full), &p);
        assert!((sigma.nonorthogonality[0] - 10e-12f64.sqrt()).abs() < 1e-18);
        assert!((sigma.scale_per_axis[1] - 2e-6).abs() < 1e-18);
    }
}
