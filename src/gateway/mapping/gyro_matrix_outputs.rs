//! The names of the full gyro model's calibration frames (defaults:
//! `ADS_Calibration_AxisScale`, `_NonOrthogonality`, `_AxisScaleSigma`,
//! `_NonOrthSigma` in `dbc/ads.dbc`): the per-axis scale factors and the
//! non-orthogonality of M̂ = T·R
//! ([`crate::estimator::calibration::gyro_model::GyroMatrix::decompose`])
//! and their 1σ, which with the paper view's Δ̂ and m̂ rebuild M̂. A DBC
//! without `ADS_Calibration_AxisScale` gets none of them, so a bus definition
//! written before them keeps working.

use serde::{Deserialize, Serialize};

use super::outputs::{output_message, OutputMessage, ANGLE, PLAIN};
use super::{MappingError, Resolver};

names_struct!(
    /// Per-axis scale factors relative to the paper view's m̂.
    AxisScaleNames, "ADS_Calibration_AxisScale" {
        valid = "ADS_AxisScaleValid", scale_x = "ADS_AxisScaleX", scale_y = "ADS_AxisScaleY",
        scale_z = "ADS_AxisScaleZ"
    }
);
names_struct!(
    /// Non-orthogonality [a, b, c].
    NonOrthogonalityNames, "ADS_Calibration_NonOrthogonality" {
        valid = "ADS_NonOrthValid", a = "ADS_NonOrthA", b = "ADS_NonOrthB", c = "ADS_NonOrthC"
    }
);
names_struct!(
    /// 1σ of the per-axis scale factors.
    AxisScaleSigmaNames, "ADS_Calibration_AxisScaleSigma" {
        valid = "ADS_AxisScaleSigmaValid", sigma_x = "ADS_AxisScaleSigmaX",
        sigma_y = "ADS_AxisScaleSigmaY", sigma_z = "ADS_AxisScaleSigmaZ"
    }
);
names_struct!(
    /// 1σ of the non-orthogonality.
    NonOrthogonalitySigmaNames, "ADS_Calibration_NonOrthSigma" {
        valid = "ADS_NonOrthSigmaValid", sigma_a = "ADS_NonOrthSigmaA",
        sigma_b = "ADS_NonOrthSigmaB", sigma_c = "ADS_NonOrthSigmaC"
    }
);

/// The names of the full gyro model's four frames.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GyroMatrixNames {
    pub axis_scale: AxisScaleNames,
    pub nonorthogonality: NonOrthogonalityNames,
    pub axis_scale_sigma: AxisScaleSigmaNames,
    pub nonorthogonality_sigma: NonOrthogonalitySigmaNames,
}

/// The four frames checked against a database; each is valid, then three
/// values (x, y, z or a, b, c).
#[derive(Debug, Clone)]
pub struct GyroMatrixMessages {
    pub axis_scale: OutputMessage,
    pub nonorthogonality: OutputMessage,
    pub axis_scale_sigma: OutputMessage,
    pub nonorthogonality_sigma: OutputMessage,
}

const KEY: &str = "outputs.gyro_matrix";

/// One "valid + three values" message under `{KEY}.{part}`.
fn valid_and_three(
    r: &Resolver,
    part: &str,
    (message, e2e): (&str, &super::E2eNames),
    names: [(&str, &str); 4],
    unit: (&'static str, super::outputs::Convert),
) -> Result<OutputMessage, MappingError> {
    let [valid, x, y, z] = names;
    output_message(
        r,
        &format!("{KEY}.{part}"),
        message,
        e2e,
        &[
            (valid.0, valid.1, PLAIN),
            (x.0, x.1, unit),
            (y.0, y.1, unit),
            (z.0, z.1, unit),
        ],
    )
}

impl GyroMatrixNames {
    /// None when the DBC lacks the axis-scale message; otherwise all four
    /// must resolve.
    pub(super) fn resolve(&self, r: &Resolver) -> Result<Option<GyroMatrixMessages>, MappingError> {
        if r.db.message_by_name(&self.axis_scale.message).is_none() {
            return Ok(None);
        }
        let (s, n) = (&self.axis_scale, &self.nonorthogonality);
        let (ss, ns) = (&self.axis_scale_sigma, &self.nonorthogonality_sigma);
        Ok(Some(GyroMatrixMessages {
            axis_scale: valid_and_three(
                r,
                "axis_scale",
                (&s.message, &s.e2e),
                [
                    ("valid", &s.valid),
                    ("scale_x", &s.scale_x),
                    ("scale_y", &s.scale_y),
                    ("scale_z", &s.scale_z),
                ],
                PLAIN,
            )?,
            nonorthogonality: valid_and_three(
                r,
                "nonorthogonality",
                (&n.message, &n.e2e),
                [("valid", &n.valid), ("a", &n.a), ("b", &n.b), ("c", &n.c)],
                ANGLE,
            )?,
            axis_scale_sigma: valid_and_three(
                r,
                "axis_scale_sigma",
                (&ss.message, &ss.e2e),
                [
                    ("valid", &ss.valid),
                    ("sigma_x", &ss.sigma_x),
                    ("sigma_y", &ss.sigma_y),
                    ("sigma_z", &ss.sigma_z),
                ],
                PLAIN,
            )?,
            nonorthogonality_sigma: valid_and_three(
                r,
                "nonorthogonality_sigma",
                (&ns.message, &ns.e2e),
                [
                    ("valid", &ns.valid),
                    ("sigma_a", &ns.sigma_a),
                    ("sigma_b", &ns.sigma_b),
                    ("sigma_c", &ns.sigma_c),
                ],
                ANGLE,
            )?,
        }))
    }
}
