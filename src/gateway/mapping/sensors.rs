//! The names of the sensor quantities the gateway reads (defaults: `dbc/ads.dbc`).

use serde::{Deserialize, Serialize};

use crate::can::dbc::{Database, Signal};
use crate::gateway::sensors::units;

use super::{E2eNames, MappingError, ResolvedMessage, Resolver, SiSignal};

names_struct!(
    /// First frame of an IMU sample: increments about G x and y.
    ImuXyNames, "IMU_Increment_XY" { delta_angle_x = "DeltaAngleX", delta_angle_y = "DeltaAngleY" }
);
names_struct!(
    /// Second (completing) frame of an IMU sample.
    ImuZNames, "IMU_Increment_Z" { delta_angle_z = "DeltaAngleZ", status = "IMU_Status", sample_index = "IMU_SampleIndex" }
);
names_struct!(
    /// The message tying an IMU sample index to the vehicle time base.
    ImuTimeNames, "IMU_Time" { sample_index = "IMU_Time_SampleIndex", time_of_validity = "IMU_Time_TimeOfValidity" }
);
names_struct!(StarQuatWNames, "ST_Quaternion_W" { component = "ST_QuatW" });
names_struct!(StarQuatXNames, "ST_Quaternion_X" { component = "ST_QuatX" });
names_struct!(StarQuatYNames, "ST_Quaternion_Y" { component = "ST_QuatY" });
names_struct!(StarQuatZNames, "ST_Quaternion_Z" { component = "ST_QuatZ" });
names_struct!(
    /// The completing frame of a star-tracker measurement.
    StarTimeNames, "ST_Time" { valid = "ST_Valid", num_stars = "ST_NumStars", time_of_validity = "ST_TimeOfValidity" }
);

/// The names of every sensor quantity the gateway reads.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorMapping {
    pub imu_xy: ImuXyNames,
    pub imu_z: ImuZNames,
    pub imu_time: ImuTimeNames,
    pub star_w: StarQuatWNames,
    pub star_x: StarQuatXNames,
    pub star_y: StarQuatYNames,
    pub star_z: StarQuatZNames,
    pub star_time: StarTimeNames,
}

/// The sensor mapping checked against a database.
#[derive(Debug, Clone)]
pub struct ResolvedSensorMapping {
    pub imu_xy: ResolvedMessage,
    pub delta_angle_x: SiSignal,
    pub delta_angle_y: SiSignal,
    pub imu_z: ResolvedMessage,
    pub delta_angle_z: SiSignal,
    pub imu_status: Signal,
    pub sample_index: Signal,
    pub imu_time: ResolvedMessage,
    pub time_sample_index: Signal,
    pub imu_time_of_validity: SiSignal,
    /// W, X, Y, Z component messages and signals.
    pub star_quat: [(ResolvedMessage, Signal); 4],
    pub star_time: ResolvedMessage,
    pub star_valid: Signal,
    pub star_num_stars: Signal,
    pub star_time_of_validity: SiSignal,
}

const ANGLE_UNITS: &str = "an angle unit (rad, mrad, urad, deg, arcmin, arcsec, mas)";
const TIME_UNITS: &str = "a time unit (s, ms, us, ns)";

impl SensorMapping {
    /// Checks every name against `db` (named `dbc_name` in errors).
    pub fn resolve(
        &self,
        db: &Database,
        dbc_name: &str,
    ) -> Result<ResolvedSensorMapping, MappingError> {
        let r = Resolver { db, dbc_name };
        let k = "inputs.imu_xy";
        let (m, imu_xy) = r.resolved_message(k, &self.imu_xy.message, &self.imu_xy.e2e)?;
        let delta_angle_x = r.si_signal(
            m,
            &format!("{k}.delta_angle_x"),
            &self.imu_xy.delta_angle_x,
            ANGLE_UNITS,
            units::angle_to_rad,
        )?;
        let delta_angle_y = r.si_signal(
            m,
            &format!("{k}.delta_angle_y"),
            &self.imu_xy.delta_angle_y,
            ANGLE_UNITS,
            units::angle_to_rad,
        )?;
        let k = "inputs.imu_z";
        let (m, imu_z) = r.resolved_message(k, &self.imu_z.message, &self.imu_z.e2e)?;
        let delta_angle_z = r.si_signal(
            m,
            &format!("{k}.delta_angle_z"),
            &self.imu_z.delta_angle_z,
            ANGLE_UNITS,
            units::angle_to_rad,
        )?;
        let imu_status = r.signal(m, &format!("{k}.status"), &self.imu_z.status)?;
        let sample_index = r.signal(m, &format!("{k}.sample_index"), &self.imu_z.sample_index)?;
        let k = "inputs.imu_time";
        let (m, imu_time) = r.resolved_message(k, &self.imu_time.message, &self.imu_time.e2e)?;
        let time_sample_index =
            r.signal(m, &format!("{k}.sample_index"), &self.imu_time.sample_index)?;
        let imu_time_of_validity = r.si_signal(
            m,
            &format!("{k}.time_of_validity"),
            &self.imu_time.time_of_validity,
            TIME_UNITS,
            units::time_to_s,
        )?;
        let component = |key: &str, message: &str, e2e: &E2eNames, signal: &str| {
            let (m, resolved) = r.resolved_message(key, message, e2e)?;
            let s = r.signal(m, &format!("{key}.component"), signal)?;
            Ok::<_, MappingError>((resolved, s))
        };
        let star_quat = [
            component(
                "inputs.star_w",
                &self.star_w.message,
                &self.star_w.e2e,
                &self.star_w.component,
            )?,
            component(
                "inputs.star_x",
                &self.star_x.message,
                &self.star_x.e2e,
                &self.star_x.component,
            )?,
            component(
                "inputs.star_y",
                &self.star_y.message,
                &self.star_y.e2e,
                &self.star_y.component,
            )?,
            component(
                "inputs.star_z",
                &self.star_z.message,
                &self.star_z.e2e,
                &self.star_z.component,
            )?,
        ];
        let k = "inputs.star_time";
        let (m, star_time) = r.resolved_message(k, &self.star_time.message, &self.star_time.e2e)?;
        let star_valid = r.signal(m, &format!("{k}.valid"), &self.star_time.valid)?;
        let star_num_stars = r.signal(m, &format!("{k}.num_stars"), &self.star_time.num_stars)?;
        let star_time_of_validity = r.si_signal(
            m,
            &format!("{k}.time_of_validity"),
            &self.star_time.time_of_validity,
            TIME_UNITS,
            units::time_to_s,
        )?;
        Ok(ResolvedSensorMapping {
            imu_xy,
            delta_angle_x,
            delta_angle_y,
            imu_z,
            delta_angle_z,
            imu_status,
            sample_index,
            imu_time,
            time_sample_index,
            imu_time_of_validity,
            star_quat,
            star_time,
            star_valid,
            star_num_stars,
            star_time_of_validity,
        })
    }
}
