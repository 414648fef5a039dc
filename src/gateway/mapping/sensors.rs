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
// Heads 2 and 3: the same five messages under ST2_/ST3_ names.
names_struct!(Star2QuatWNames, "ST2_Quaternion_W" { component = "ST2_QuatW" });
names_struct!(Star2QuatXNames, "ST2_Quaternion_X" { component = "ST2_QuatX" });
names_struct!(Star2QuatYNames, "ST2_Quaternion_Y" { component = "ST2_QuatY" });
names_struct!(Star2QuatZNames, "ST2_Quaternion_Z" { component = "ST2_QuatZ" });
names_struct!(Star2TimeNames, "ST2_Time" { valid = "ST2_Valid", num_stars = "ST2_NumStars", time_of_validity = "ST2_TimeOfValidity" });
names_struct!(Star3QuatWNames, "ST3_Quaternion_W" { component = "ST3_QuatW" });
names_struct!(Star3QuatXNames, "ST3_Quaternion_X" { component = "ST3_QuatX" });
names_struct!(Star3QuatYNames, "ST3_Quaternion_Y" { component = "ST3_QuatY" });
names_struct!(Star3QuatZNames, "ST3_Quaternion_Z" { component = "ST3_QuatZ" });
names_struct!(Star3TimeNames, "ST3_Time" { valid = "ST3_Valid", num_stars = "ST3_NumStars", time_of_validity = "ST3_TimeOfValidity" });

/// Most star-tracker heads the gateway reads (each its own message set):
/// the estimator's.
pub use crate::estimator::config::MAX_STAR_HEADS;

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
    /// Head 2 (read when the estimator has two or more heads).
    pub star2_w: Star2QuatWNames,
    pub star2_x: Star2QuatXNames,
    pub star2_y: Star2QuatYNames,
    pub star2_z: Star2QuatZNames,
    pub star2_time: Star2TimeNames,
    /// Head 3 (read when the estimator has three heads).
    pub star3_w: Star3QuatWNames,
    pub star3_x: Star3QuatXNames,
    pub star3_y: Star3QuatYNames,
    pub star3_z: Star3QuatZNames,
    pub star3_time: Star3TimeNames,
}

/// One head's names, whatever the head: (message, E2E, signal) of the four
/// components, then the time message, its E2E and its three signals.
struct StarHeadNames<'a> {
    key: &'static str,
    components: [(&'a str, &'a E2eNames, &'a str); 4],
    time: (&'a str, &'a E2eNames),
    valid: &'a str,
    num_stars: &'a str,
    time_of_validity: &'a str,
}

/// One star-tracker head's messages, resolved.
#[derive(Debug, Clone)]
pub struct ResolvedStarHead {
    /// W, X, Y, Z component messages and signals.
    pub quat: [(ResolvedMessage, Signal); 4],
    pub time: ResolvedMessage,
    pub valid: Signal,
    pub num_stars: Signal,
    pub time_of_validity: SiSignal,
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
    /// The star-tracker heads read, head 1 first (1 to [`MAX_STAR_HEADS`]).
    pub star_heads: Vec<ResolvedStarHead>,
}

const ANGLE_UNITS: &str = "an angle unit (rad, mrad, urad, deg, arcmin, arcsec, mas)";
const TIME_UNITS: &str = "a time unit (s, ms, us, ns)";

impl SensorMapping {
    /// Checks every name against `db` (named `dbc_name` in errors), for
    /// one star-tracker head.
    pub fn resolve(
        &self,
        db: &Database,
        dbc_name: &str,
    ) -> Result<ResolvedSensorMapping, MappingError> {
        self.resolve_heads(db, dbc_name, 1)
    }

    /// The names of head `index` (0-based).
    fn star_head(&self, index: usize) -> StarHeadNames<'_> {
        macro_rules! head {
            ($key:literal, $w:ident, $x:ident, $y:ident, $z:ident, $time:ident) => {
                StarHeadNames {
                    key: $key,
                    components: [
                        (&self.$w.message, &self.$w.e2e, &self.$w.component),
                        (&self.$x.message, &self.$x.e2e, &self.$x.component),
                        (&self.$y.message, &self.$y.e2e, &self.$y.component),
                        (&self.$z.message, &self.$z.e2e, &self.$z.component),
                    ],
                    time: (&self.$time.message, &self.$time.e2e),
                    valid: &self.$time.valid,
                    num_stars: &self.$time.num_stars,
                    time_of_validity: &self.$time.time_of_validity,
                }
            };
        }
        match index {
            0 => head!("inputs.star", star_w, star_x, star_y, star_z, star_time),
            1 => head!(
                "inputs.star2",
                star2_w,
                star2_x,
                star2_y,
                star2_z,
                star2_time
            ),
            _ => head!(
                "inputs.star3",
                star3_w,
                star3_x,
                star3_y,
                star3_z,
                star3_time
            ),
        }
    }

    /// Checks every name against `db` for the IMU and the first `heads`
    /// star-tracker heads (clamped to 1..=[`MAX_STAR_HEADS`]); the messages of
    /// the other heads are not read.
    pub fn resolve_heads(
        &self,
        db: &Database,
        dbc_name: &str,
        heads: usize,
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
        let star_heads = (0..heads.clamp(1, MAX_STAR_HEADS))
            .map(|h| resolve_star_head(&r, &self.star_head(h)))
            .collect::<Result<Vec<_>, _>>()?;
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
            star_heads,
        })
    }
}

/// One head's messages and signals, checked against the database.
fn resolve_star_head(
    r: &Resolver<'_>,
    names: &StarHeadNames<'_>,
) -> Result<ResolvedStarHead, MappingError> {
    let key = names.key;
    let component = |suffix: &str, (message, e2e, signal): (&str, &E2eNames, &str)| {
        let k = format!("{key}_{suffix}");
        let (m, resolved) = r.resolved_message(&k, message, e2e)?;
        let s = r.signal(m, &format!("{k}.component"), signal)?;
        Ok::<_, MappingError>((resolved, s))
    };
    let [w, x, y, z] = names.components;
    let quat = [
        component("w", w)?,
        component("x", x)?,
        component("y", y)?,
        component("z", z)?,
    ];
    let k = format!("{key}_time");
    let (m, time) = r.resolved_message(&k, names.time.0, names.time.1)?;
    let valid = r.signal(m, &format!("{k}.valid"), names.valid)?;
    let num_stars = r.signal(m, &format!("{k}.num_stars"), names.num_stars)?;
    let time_of_validity = r.si_signal(
        m,
        &format!("{k}.time_of_validity"),
        names.time_of_validity,
        TIME_UNITS,
        units::time_to_s,
    )?;
    Ok(ResolvedStarHead {
        quat,
        time,
        valid,
        num_stars,
        time_of_validity,
    })
}
