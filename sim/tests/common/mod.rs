//! Helpers shared by the integration tests: scenario loading and a small,
//! independent decoder of sensors.log (through the DBC codec) that pairs
//! groups by E2E counter, as a gateway would.

#![allow(clippy::unwrap_used, dead_code)]

pub mod cli;

use std::path::{Path, PathBuf};

use ads_gateway::can::candump::LogReader;
use ads_gateway::can::dbc::Database;
use ads_gateway::can::e2e;
use ads_sim::scenario::ScenarioFile;

pub fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name)
}

pub fn scenario(name: &str) -> ScenarioFile {
    ScenarioFile::load(&scenario_path(name)).unwrap()
}

pub fn inline(text: &str) -> ScenarioFile {
    ScenarioFile::parse(text, Path::new("inline.toml")).unwrap()
}

/// One IMU sample as decoded from the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodedImu {
    pub sample_index: u16,
    pub increment_arcsec: [f64; 3],
    pub counter: u8,
}

/// One star-tracker measurement as decoded from the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodedStar {
    pub q_wxyz: [f64; 4],
    pub valid: bool,
    pub num_stars: u8,
    pub tov_us: u32,
    pub counter: u8,
}

#[derive(Debug, Default)]
pub struct DecodedLog {
    pub imu: Vec<DecodedImu>,
    /// (IMU_Time_SampleIndex, IMU_Time_TimeOfValidity)
    pub imu_time: Vec<(u16, u32)>,
    pub star: Vec<DecodedStar>,
    /// Arrival times in µs since the epoch, in log order.
    pub arrivals_us: Vec<i128>,
    pub frames: usize,
}

/// Decode every line of a sensors.log; panics on anything malformed, a bad
/// CRC, or a group that does not pair (the tests want all of it perfect).
pub fn decode_sensor_log(path: &Path) -> DecodedLog {
    let db = Database::builtin_ads();
    let mut out = DecodedLog::default();
    let mut pending_xy: Option<(u8, [f64; 2])> = None;
    let mut pending_quat: [Option<(u8, f64)>; 4] = [None; 4];
    let mut reader = LogReader::open(path).unwrap();
    for item in reader.by_ref() {
        let record = item.unwrap();
        out.frames += 1;
        out.arrivals_us
            .push(i128::from(record.time.secs) * 1_000_000 + i128::from(record.time.nanos / 1000));
        let decoded = db.decode(&record.frame).unwrap();
        let crc = decoded.message.signal("E2E_CRC").unwrap();
        e2e::check(&record.frame, crc).unwrap();
        let get = |name: &str| decoded.get(name).unwrap();
        let counter = get("E2E_Counter") as u8;
        match decoded.message.name.as_str() {
            "IMU_Increment_XY" => {
                assert!(pending_xy.is_none(), "XY without Z");
                pending_xy = Some((counter, [get("DeltaAngleX"), get("DeltaAngleY")]));
            }
            "IMU_Increment_Z" => {
                let (c, xy) = pending_xy.take().unwrap();
                assert_eq!(c, counter, "XY and Z counters differ");
                out.imu.push(DecodedImu {
                    sample_index: get("IMU_SampleIndex") as u16,
                    increment_arcsec: [xy[0], xy[1], get("DeltaAngleZ")],
                    counter,
                });
            }
            "IMU_Time" => out.imu_time.push((
                get("IMU_Time_SampleIndex") as u16,
                get("IMU_Time_TimeOfValidity") as u32,
            )),
            name @ ("ST_Quaternion_W" | "ST_Quaternion_X" | "ST_Quaternion_Y"
            | "ST_Quaternion_Z") => {
                let i = ["W", "X", "Y", "Z"]
                    .iter()
                    .position(|c| name.ends_with(c))
                    .unwrap();
                let signal = format!("ST_Quat{}", &name[name.len() - 1..]);
                pending_quat[i] = Some((counter, get(&signal)));
            }
            "ST_Time" => {
                let q = pending_quat.map(|p| {
                    let (c, v) = p.unwrap();
                    assert_eq!(c, counter, "star-tracker counters differ");
                    v
                });
                pending_quat = [None; 4];
                out.star.push(DecodedStar {
                    q_wxyz: q,
                    valid: get("ST_Valid") > 0.5,
                    num_stars: get("ST_NumStars") as u8,
                    tov_us: get("ST_TimeOfValidity") as u32,
                    counter,
                });
            }
            other => panic!("unexpected message {other} in sensors.log"),
        }
    }
    assert_eq!(reader.malformed_count(), 0);
    out
}
