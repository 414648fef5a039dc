//! The gyro model the calibration filter estimates, and how its parameters
//! enter the compensated rate.
//!
//! The IMU measures ω_m = M(ω + b) in G (paper eq. 1 generalised). Two
//! parametrisations of M:
//!
//! - [`GyroModel::Paper`]: M = (1 + m)S^Δ, S^Δ = exp([Δ×]) (paper eq. 1), four
//!   parameters c = (Δ, m);
//! - [`GyroModel::Full`]: M a general 3×3 matrix (Pittelkau 2001: per-axis
//!   scale factors, non-orthogonality and misalignment, nine parameters).
//!   The filter estimates its inverse N = M⁻¹ element by element,
//!   c = vec(N) row-major, because the compensated rate ω̂ = N̂ω_m − b̂ is
//!   linear in N.
//!
//! Rate error of the estimate, first order (δx = estimate − truth, ω̂ ≈ ω):
//! δω = δN·ω_m − δb, which is
//! - Paper: δN·ω_m ≈ −[δΔ×]ω − δm·ω = [ω×]δΔ − δm·ω;
//! - Full: row i of δN times ω_m: ∂δω_i/∂N_ij = ω_m,j.
//!
//! [`GyroModel::rate_jacobian`] returns ∂δω/∂c (3 × `PARAMETERS`, unused
//! columns zero) for the filter's Φ.
//!
//! Reporting the full model: M̂ = T·R with T lower triangular and R a
//! rotation (an RQ decomposition, [`GyroMatrix::decompose`]), which is the
//! simulator's M = (1 + m)(I + D + L)S^Δ with T = (1 + m)(I + D + L): the
//! per-axis scale (1 + m)(1 + s_i) − 1 = T_ii − 1, the non-orthogonality
//! a/(1 + s_x) = T_yx/T_xx, b/(1 + s_x) = T_zx/T_xx, c/(1 + s_y) = T_zy/T_yy
//! (reported as a, b, c: the factors differ from 1 by ppm), and Δ = log R.

use crate::estimator::attitude::rotation::rotation_vector_from_quaternion;
use crate::estimator::imu::compensation::Compensation;
use nalgebra::{Matrix3, Rotation3, SMatrix, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Calibration parameters the filter can carry: the full model's nine.
pub const PARAMETERS: usize = 9;

/// Which gyro model the calibration estimates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GyroModel {
    /// The paper's scalar scale factor and misalignment (4 parameters).
    #[default]
    Paper,
    /// A general 3×3 gyro matrix (9 parameters: per-axis scale,
    /// non-orthogonality and misalignment).
    Full,
}

impl GyroModel {
    /// Number of calibration parameters in the filter state.
    pub fn parameter_count(self) -> usize {
        match self {
            GyroModel::Paper => 4,
            GyroModel::Full => PARAMETERS,
        }
    }

    /// ∂δω/∂c at the compensated rate `omega_body` and measured rate
    /// `omega_measured_g` (module docs).
    pub fn rate_jacobian(
        self,
        omega_body: &Vector3<f64>,
        omega_measured_g: &Vector3<f64>,
    ) -> SMatrix<f64, 3, PARAMETERS> {
        let mut g = SMatrix::<f64, 3, PARAMETERS>::zeros();
        match self {
            GyroModel::Paper => {
                g.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&omega_body.cross_matrix());
                g.fixed_view_mut::<3, 1>(0, 3).copy_from(&-omega_body);
            }
            GyroModel::Full => {
                for i in 0..3 {
                    for j in 0..3 {
                        g[(i, 3 * i + j)] = omega_measured_g[j];
                    }
                }
            }
        }
        g
    }
}

/// The current estimate of the gyro matrix, in the model's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroMatrix {
    /// Which parameters are estimated.
    pub model: GyroModel,
    /// Paper model: Δ (rad).
    pub misalignment: Vector3<f64>,
    /// Paper model: m.
    pub scale_error: f64,
    /// Full model: N̂ = M̂⁻¹, body from G.
    pub inverse: Matrix3<f64>,
}

/// The full matrix split as the simulator's model writes it (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroDecomposition {
    /// T_ii − 1 = (1 + m)(1 + s_i) − 1 per axis.
    pub scale_per_axis: Vector3<f64>,
    /// [a, b, c] (rad): y toward x, z toward x, z toward y.
    pub nonorthogonality: Vector3<f64>,
    /// Δ of the rotation part (rad).
    pub misalignment: Vector3<f64>,
}

impl GyroMatrix {
    /// No error: M = I.
    pub fn identity(model: GyroModel) -> GyroMatrix {
        GyroMatrix {
            model,
            misalignment: Vector3::zeros(),
            scale_error: 0.0,
            inverse: Matrix3::identity(),
        }
    }

    /// N̂: the compensation's linear part, G → body.
    pub fn body_from_g(&self) -> Matrix3<f64> {
        match self.model {
            GyroModel::Paper => {
                Compensation::misalignment_matrix(&self.misalignment).transpose()
                    / (1.0 + self.scale_error)
            }
            GyroModel::Full => self.inverse,
        }
    }

    /// M̂ = N̂⁻¹, G from body; identity if N̂ is singular (it cannot be:
    /// the parameters stay within a few per mille of I).
    pub fn g_from_body(&self) -> Matrix3<f64> {
        match self.model {
            GyroModel::Paper => {
                Compensation::misalignment_matrix(&self.misalignment) * (1.0 + self.scale_error)
            }
            GyroModel::Full => self.inverse.try_inverse().unwrap_or_else(Matrix3::identity),
        }
    }

    /// Apply the filter's error estimate: c ← c − δc.
    pub fn correct(&mut self, error: &SMatrix<f64, PARAMETERS, 1>) {
        match self.model {
            GyroModel::Paper => {
                self.misalignment -= error.fixed_rows::<3>(0).into_owned();
                self.scale_error -= error[3];
            }
            GyroModel::Full => {
                for i in 0..3 {
                    for j in 0..3 {
                        self.inverse[(i, j)] -= error[3 * i + j];
                    }
                }
            }
        }
    }

    /// The parameter vector c (unused entries zero).
    pub fn parameters(&self) -> SMatrix<f64, PARAMETERS, 1> {
        let mut c = SMatrix::<f64, PARAMETERS, 1>::zeros();
        match self.model {
            GyroModel::Paper => {
                c.fixed_rows_mut::<3>(0).copy_from(&self.misalignment);
                c[3] = self.scale_error;
            }
            GyroModel::Full => {
                for i in 0..3 {
                    for j in 0..3 {
                        c[3 * i + j] = self.inverse[(i, j)];
                    }
                }
            }
        }
        c
    }

    /// The paper-model view of any estimate: Δ and m of the closest
    /// (1 + m)S^Δ (m from the mean diagonal of T, Δ from R).
    pub fn paper_view(&self) -> (Vector3<f64>, f64) {
        match self.model {
            GyroModel::Paper => (self.misalignment, self.scale_error),
            GyroModel::Full => {
                let d = self.decompose();
                (d.misalignment, d.scale_per_axis.mean())
            }
        }
    }

    /// The factors (T, R) of M̂ = T·R ([`factors_of`]).
    pub fn factors(&self) -> (Matrix3<f64>, Matrix3<f64>) {
        factors_of(&self.g_from_body())
    }

    /// M̂ = T·R split into the simulator's parameters ([`decompose_matrix`]).
    pub fn decompose(&self) -> GyroDecomposition {
        decompose_matrix(&self.g_from_body())
    }
}

/// The factors (T, R) of a gyro matrix M = T·R (G from body; module docs),
/// by a QR decomposition of Mᵀ = Q·U: T = Uᵀ, R = Qᵀ, signs fixed so that
/// T has a positive diagonal.
pub fn factors_of(m: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let qr = m.transpose().qr();
    let (mut q, mut u) = (qr.q(), qr.r());
    for k in 0..3 {
        if u[(k, k)] < 0.0 {
            u.row_mut(k).neg_mut();
            q.column_mut(k).neg_mut();
        }
    }
    (u.transpose(), q.transpose())
}

/// A gyro matrix M (G from body, as the state file and truth.json hold it)
/// split into the simulator's parameters: M = T·R, per-axis scale
/// T_ii − 1, non-orthogonality from T's lower triangle, misalignment R.
pub fn decompose_matrix(m: &Matrix3<f64>) -> GyroDecomposition {
    let (t, r) = factors_of(m);
    let r = Rotation3::from_matrix_unchecked(r);
    GyroDecomposition {
        scale_per_axis: Vector3::new(t[(0, 0)], t[(1, 1)], t[(2, 2)]).add_scalar(-1.0),
        nonorthogonality: Vector3::new(
            t[(1, 0)] / t[(0, 0)],
            t[(2, 0)] / t[(0, 0)],
            t[(2, 1)] / t[(1, 1)],
        ),
        // Through a quaternion: the angle from acos(trace) loses 1e-12 rad.
        misalignment: rotation_vector_from_quaternion(&UnitQuaternion::from_rotation_matrix(&r)),
    }
}

/// A matrix as rows (the state file's and truth.json's layout).
pub fn to_row_major(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)]))
}

/// The inverse of [`to_row_major`].
pub fn from_row_major(rows: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| rows[i][j])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::units::ARCSEC;
    use approx::assert_abs_diff_eq;

    /// The simulator's M = (1 + m)(I + D + L)S^Δ.
    fn simulator_matrix(
        m: f64,
        d: Vector3<f64>,
        abc: Vector3<f64>,
        delta: Vector3<f64>,
    ) -> Matrix3<f64> {
        let mut t = Matrix3::identity() + Matrix3::from_diagonal(&d);
        t[(1, 0)] = abc.x;
        t[(2, 0)] = abc.y;
        t[(2, 1)] = abc.z;
        t * (1.0 + m) * Compensation::misalignment_matrix(&delta)
    }

    #[test]
    fn decomposition_recovers_the_simulators_parameters() {
        let (m, d) = (0.005, Vector3::new(2e-4, -1e-4, 3e-4));
        let abc = Vector3::new(10.0, -5.0, 8.0) * ARCSEC;
        let delta = Vector3::new(20.0, -15.0, 30.0) * ARCSEC;
        let full = GyroMatrix {
            model: GyroModel::Full,
            inverse: simulator_matrix(m, d, abc, delta).try_inverse().unwrap(),
            ..GyroMatrix::identity(GyroModel::Full)
        };
        let parts = full.decompose();
        let expected_scale = d.map(|s| (1.0 + m) * (1.0 + s) - 1.0);
        assert_abs_diff_eq!(parts.scale_per_axis, expected_scale, epsilon = 1e-14);
        // T_yx/T_xx = a/(1 + s_x), T_zx/T_xx = b/(1 + s_x), T_zy/T_yy = c/(1 + s_y).
        let expected_abc = Vector3::new(
            abc.x / (1.0 + d.x),
            abc.y / (1.0 + d.x),
            abc.z / (1.0 + d.y),
        );
        assert_abs_diff_eq!(parts.nonorthogonality, expected_abc, epsilon = 1e-14);
        assert_abs_diff_eq!(parts.misalignment, delta, epsilon = 1e-14);
    }

    #[test]
    fn paper_and_full_give_the_same_compensation_for_the_paper_model() {
        let paper = GyroMatrix {
            model: GyroModel::Paper,
            misalignment: Vector3::new(1e-4, -2e-4, 5e-5),
            scale_error: 0.004,
            inverse: Matrix3::identity(),
        };
        let full = GyroMatrix {
            model: GyroModel::Full,
            inverse: paper.body_from_g(),
            ..paper
        };
        assert_abs_diff_eq!(full.g_from_body(), paper.g_from_body(), epsilon = 1e-15);
        let (delta, m) = full.paper_view();
        // Found 3e-13 rad (6e-8″): the rounding of QR and the inverse.
        assert_abs_diff_eq!(delta, paper.misalignment, epsilon = 1e-12);
        assert!((m - 0.004).abs() < 1e-13);
    }

    /// The Jacobian against a finite difference of ω̂ = N̂ω_m − b̂.
    #[test]
    fn rate_jacobian_is_the_derivative_of_the_compensated_rate() {
        let omega_m = Vector3::new(0.01, -0.004, 0.007);
        for model in [GyroModel::Paper, GyroModel::Full] {
            let mut base = GyroMatrix::identity(model);
            base.scale_error = 0.003;
            let omega = base.body_from_g() * omega_m;
            let g = model.rate_jacobian(&omega, &omega_m);
            for k in 0..model.parameter_count() {
                let mut step = SMatrix::<f64, PARAMETERS, 1>::zeros();
                step[k] = -1e-7; // correct() subtracts: +1e-7 on c_k
                let mut moved = base;
                moved.correct(&step);
                let numeric = (moved.body_from_g() * omega_m - omega) / 1e-7;
                // First order at |Δ| = 0, m = 0.003: the relative error ≈ m.
                assert_abs_diff_eq!(numeric, g.column(k).into_owned(), epsilon = 1e-4);
            }
        }
    }
}
