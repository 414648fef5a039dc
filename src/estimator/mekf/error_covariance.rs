//! The MEKF error covariance P (12×12) of x = (δθ, δβ, δα, δβ_c), all in the
//! body frame: δθ in rad, δβ in rad/s, δα (bias rate) in rad/s², δβ_c (the
//! centre the orbit-harmonic bias oscillates about) in rad/s. Rows and
//! columns 0..3 are the attitude, 3..6 the bias, 6..9 the bias rate, 9..12
//! the centre (Markley & Crassidis 2014, §6.2.4, with the bias-rate and
//! centre states added). With no bias-rate uncertainty and no
//! bias-acceleration noise the δα block stays zero and the filter is the
//! 6-state one of Lefferts, Markley & Shuster; with the random-walk bias
//! model the δβ_c block stays zero (nothing drives it, its prior is 0) and
//! the filter is the 9-state one, to the bit: the zero rows and columns come
//! last, so every product only appends exact zeros to its sums.

use nalgebra::{Matrix3, SMatrix, Vector3};

/// Size of the error state.
pub const STATES: usize = 12;
/// A matrix of the error state.
pub type StateMatrix = SMatrix<f64, STATES, STATES>;
/// First row of the bias centre δβ_c.
pub const CENTRE: usize = 9;

/// The error covariance of the MEKF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MekfCovariance {
    /// P, blocks (δθ, δβ, δα, δβ_c).
    pub p: StateMatrix,
    /// The centre δβ_c is a state (the orbit-harmonic model): bias variance
    /// added from outside moves it with δβ.
    pub bias_centre: bool,
}

impl MekfCovariance {
    /// Uncorrelated, isotropic initial uncertainty (rad, rad/s), no bias rate.
    pub fn new(attitude_sigma: f64, bias_sigma: f64) -> MekfCovariance {
        MekfCovariance::with_bias_rate(attitude_sigma, bias_sigma, 0.0)
    }

    /// The same with an initial bias-rate σ (rad/s²).
    pub fn with_bias_rate(
        attitude_sigma: f64,
        bias_sigma: f64,
        bias_rate_sigma: f64,
    ) -> MekfCovariance {
        let mut p = StateMatrix::zeros();
        for k in 0..3 {
            p[(k, k)] = attitude_sigma * attitude_sigma;
            p[(k + 3, k + 3)] = bias_sigma * bias_sigma;
            p[(k + 6, k + 6)] = bias_rate_sigma * bias_rate_sigma;
        }
        MekfCovariance {
            p,
            bias_centre: false,
        }
    }

    /// The attitude block P_θθ (rad²).
    pub fn attitude_block(&self) -> Matrix3<f64> {
        self.p.fixed_view::<3, 3>(0, 0).into_owned()
    }

    /// σ of δθ per body axis (rad).
    pub fn attitude_sigma_body(&self) -> Vector3<f64> {
        Vector3::from_fn(|k, _| self.p[(k, k)].max(0.0).sqrt())
    }

    /// σ of δβ per body axis (rad/s).
    pub fn bias_sigma_body(&self) -> Vector3<f64> {
        Vector3::from_fn(|k, _| self.p[(k + 3, k + 3)].max(0.0).sqrt())
    }

    /// Add variance per body axis (rad²) to the attitude: the residual
    /// calibration error of a turn, which lands on the axes it moves
    /// ([`crate::estimator::imu::turn_error`]).
    pub fn add_attitude_variance_per_axis(&mut self, variance: &Vector3<f64>) {
        for k in 0..3 {
            self.p[(k, k)] += variance[k].max(0.0);
        }
    }

    /// Add variance per body axis (rad²/s²) to the bias. With the centre
    /// state it is a step of the whole bias, centre included (an apparent
    /// bias of the calibration error, a forecast's or a re-initialisation's
    /// error: none of them oscillates), so δβ_c takes it fully correlated.
    pub fn add_bias_variance_per_axis(&mut self, variance: &Vector3<f64>) {
        for k in 0..3 {
            let v = variance[k].max(0.0);
            self.p[(k + 3, k + 3)] += v;
            if self.bias_centre {
                let (b, c) = (k + 3, k + CENTRE);
                self.p[(c, c)] += v;
                self.p[(b, c)] += v;
                self.p[(c, b)] += v;
            }
        }
    }

    /// Variance per body axis of the step an attitude update of noise
    /// r (rad², isotropic) makes in the bias estimate: the diagonal of
    /// P_βθ(P_θθ + rI)⁻¹P_θβ (rad²/s²); zeros if singular.
    pub fn bias_step_variance(&self, r: f64) -> Vector3<f64> {
        let p_tt = self.p.fixed_view::<3, 3>(0, 0).into_owned();
        let p_bt = self.p.fixed_view::<3, 3>(3, 0).into_owned();
        let Some(s_inv) = (p_tt + Matrix3::identity() * r).try_inverse() else {
            return Vector3::zeros();
        };
        (p_bt * s_inv * p_bt.transpose()).diagonal()
    }

    /// The orbit-harmonic model's prior: the bias centre β_c is the bias
    /// less its oscillation s = β − β_c, whose σ per axis is
    /// `oscillation_sigma` (rad/s) independent of δβ, so P_cc = σ_β² + σ_s²
    /// and P_βc = σ_β² (a centre known no better than the bias, and the
    /// bias known no better than its own prior).
    pub fn with_bias_centre(mut self, oscillation_sigma: f64) -> MekfCovariance {
        for k in 0..3 {
            let bias = self.p[(k + 3, k + 3)];
            self.p[(k + CENTRE, k + CENTRE)] = bias + oscillation_sigma * oscillation_sigma;
            self.p[(k + 3, k + CENTRE)] = bias;
            self.p[(k + CENTRE, k + 3)] = bias;
        }
        self.bias_centre = true;
        self
    }

    /// σ of δα per body axis (rad/s²).
    pub fn bias_rate_sigma_body(&self) -> Vector3<f64> {
        Vector3::from_fn(|k, _| self.p[(k + 6, k + 6)].max(0.0).sqrt())
    }

    /// Re-initialisation of the attitude from the star tracker: attitude σ
    /// reset, bias, bias-rate and centre blocks kept, the attitude's
    /// correlations dropped.
    pub fn reset_attitude(&mut self, attitude_sigma: f64) {
        let bias = self.p.fixed_view::<9, 9>(3, 3).into_owned();
        self.p.fill(0.0);
        for k in 0..3 {
            self.p[(k, k)] = attitude_sigma * attitude_sigma;
        }
        self.p.fixed_view_mut::<9, 9>(3, 3).copy_from(&bias);
    }

    /// Rounding makes ΦPΦᵀ drift from symmetry; keep it exact.
    pub fn symmetrise(&mut self) {
        self.p = (self.p + self.p.transpose()) * 0.5;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn reset_keeps_the_bias_block_and_drops_correlations() {
        let mut cov = MekfCovariance::new(2.0, 3.0);
        cov.p[(0, 4)] = 0.5;
        cov.p[(4, 0)] = 0.5;
        cov.p[(3, 4)] = 0.25;
        cov.p[(4, 3)] = 0.25;
        cov.reset_attitude(1.0);
        assert_eq!(cov.attitude_sigma_body(), Vector3::new(1.0, 1.0, 1.0));
        assert_eq!(cov.bias_sigma_body(), Vector3::new(3.0, 3.0, 3.0));
        assert_eq!(cov.p[(0, 4)], 0.0);
        assert_eq!(cov.p[(3, 4)], 0.25);
    }

    /// With the centre state a bias step moves the centre with it (the
    /// oscillation δβ − δβ_c keeps its variance), and a reset keeps both.
    #[test]
    fn bias_steps_move_the_centre_with_the_bias() {
        let mut cov = MekfCovariance::new(1.0, 2.0).with_bias_centre(0.5);
        let oscillation =
            |c: &MekfCovariance| c.p[(3, 3)] + c.p[(CENTRE, CENTRE)] - 2.0 * c.p[(3, CENTRE)];
        assert_eq!(oscillation(&cov), 0.25);
        cov.add_bias_variance_per_axis(&Vector3::repeat(9.0));
        assert_eq!(cov.bias_sigma_body(), Vector3::repeat(13f64.sqrt()));
        assert_eq!(oscillation(&cov), 0.25);
        cov.reset_attitude(3.0);
        assert_eq!(cov.p[(CENTRE, CENTRE)], 13.25);
        assert_eq!(cov.p[(3, CENTRE)], 13.0);
        // Without it nothing lands there.
        let mut plain = MekfCovariance::new(1.0, 2.0);
        plain.add_bias_variance_per_axis(&Vector3::repeat(9.0));
        assert_eq!(plain.p.fixed_view::<3, STATES>(CENTRE, 0).norm(), 0.0);
    }

    #[test]
    fn added_variances_land_on_their_blocks_and_never_subtract() {
        let mut cov = MekfCovariance::new(0.0, 0.0);
        cov.add_attitude_variance_per_axis(&Vector3::repeat(4.0));
        cov.add_bias_variance_per_axis(&Vector3::repeat(9.0));
        cov.add_bias_variance_per_axis(&Vector3::repeat(-1.0));
        assert_eq!(cov.attitude_sigma_body(), Vector3::new(2.0, 2.0, 2.0));
        assert_eq!(cov.bias_sigma_body(), Vector3::new(3.0, 3.0, 3.0));
    }
}
