//! The names of the current-time output group (defaults: `ADS_Now_*` in
//! `dbc/ads.dbc`): the estimate carried to the newest IMU sample
//! ([`crate::estimator::output::output_predictor`]), beside the delayed
//! `ADS_Attitude_*` group. A DBC without the group's completing message
//! (`ADS_Now_Time` by default) simply gets no current-time frames, so a bus
//! definition written before the group existed keeps working.

use serde::{Deserialize, Serialize};

use super::outputs::{
    attitude_messages, output_message, rate_messages, OutputMessage, PLAIN, TIME,
};
use super::{MappingError, Resolver};

names_struct!(NowAttitudeWNames, "ADS_Now_Attitude_W" { component = "ADS_NowQuatW" });
names_struct!(NowAttitudeXNames, "ADS_Now_Attitude_X" { component = "ADS_NowQuatX" });
names_struct!(NowAttitudeYNames, "ADS_Now_Attitude_Y" { component = "ADS_NowQuatY" });
names_struct!(NowAttitudeZNames, "ADS_Now_Attitude_Z" { component = "ADS_NowQuatZ" });
names_struct!(NowRateXyNames, "ADS_Now_Rate_XY" { rate_x = "ADS_NowRateX", rate_y = "ADS_NowRateY" });
names_struct!(NowRateZNames, "ADS_Now_Rate_Z" { rate_z = "ADS_NowRateZ" });
names_struct!(
    /// The completing frame of a current-time group.
    NowTimeNames, "ADS_Now_Time" {
        mode = "ADS_NowMode", time_of_validity = "ADS_NowTimeOfValidity",
        pending_correction = "ADS_NowPendingCorrection"
    }
);

/// The names of every message of the current-time group.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurrentTimeNames {
    pub attitude_w: NowAttitudeWNames,
    pub attitude_x: NowAttitudeXNames,
    pub attitude_y: NowAttitudeYNames,
    pub attitude_z: NowAttitudeZNames,
    pub rate_xy: NowRateXyNames,
    pub rate_z: NowRateZNames,
    pub time: NowTimeNames,
}

/// The current-time group checked against a database.
#[derive(Debug, Clone)]
pub struct ResolvedCurrentTime {
    /// W, X, Y, Z.
    pub attitude: [OutputMessage; 4],
    pub rate_xy: OutputMessage,
    pub rate_z: OutputMessage,
    /// mode, time_of_validity, pending_correction.
    pub time: OutputMessage,
}

const KEY: &str = "outputs.current_time";

impl CurrentTimeNames {
    /// None when the DBC lacks the completing message; otherwise every name
    /// must resolve.
    pub(super) fn resolve(
        &self,
        r: &Resolver,
    ) -> Result<Option<ResolvedCurrentTime>, MappingError> {
        if r.db.message_by_name(&self.time.message).is_none() {
            return Ok(None);
        }
        let attitude = attitude_messages(
            r,
            KEY,
            [
                (
                    &self.attitude_w.message,
                    &self.attitude_w.e2e,
                    &self.attitude_w.component,
                ),
                (
                    &self.attitude_x.message,
                    &self.attitude_x.e2e,
                    &self.attitude_x.component,
                ),
                (
                    &self.attitude_y.message,
                    &self.attitude_y.e2e,
                    &self.attitude_y.component,
                ),
                (
                    &self.attitude_z.message,
                    &self.attitude_z.e2e,
                    &self.attitude_z.component,
                ),
            ],
        )?;
        let (rate_xy, rate_z) = rate_messages(
            r,
            KEY,
            (
                &self.rate_xy.message,
                &self.rate_xy.e2e,
                &self.rate_xy.rate_x,
                &self.rate_xy.rate_y,
            ),
            (&self.rate_z.message, &self.rate_z.e2e, &self.rate_z.rate_z),
        )?;
        Ok(Some(ResolvedCurrentTime {
            attitude,
            rate_xy,
            rate_z,
            time: output_message(
                r,
                &format!("{KEY}.time"),
                &self.time.message,
                &self.time.e2e,
                &[
                    ("mode", &self.time.mode, PLAIN),
                    ("time_of_validity", &self.time.time_of_validity, TIME),
                    (
                        "pending_correction",
                        &self.time.pending_correction,
                        super::outputs::ANGLE,
                    ),
                ],
            )?,
        }))
    }
}
