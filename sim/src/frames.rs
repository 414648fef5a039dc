//! Sensor frames, encoded through the DBC codec (`dbc/ads.dbc`, built in)
//! and sealed with the E2E counter and CRC (`ads_gateway::can::e2e::seal`).
//!
//! No bit positions live here: every signal is looked up by name once, and
//! the codec places it. Groups (as the comments in `dbc/ads.dbc` define them):
//! - IMU sample: IMU_Increment_XY then IMU_Increment_Z (completes), one
//!   counter value per sample;
//! - IMU_Time: a single-frame group with its own counter, after the Z frame
//!   of the sample it references;
//! - star tracker: ST_Quaternion_W, _X, _Y, _Z then ST_Time (completes), one
//!   counter value per measurement.
//!
//! Increments are written as raw integers (the IMU model has already
//! quantised them to the signal's LSB); quaternions and times as physical
//! values (the codec rounds to 2⁻³⁰ and checks ranges).

use ads_gateway::can::dbc::{Database, Message, Signal};
use ads_gateway::can::e2e;
use ads_gateway::can::frame::CanFrame;

use crate::error::SimError;

/// Name of the E2E CRC signal in every message.
pub const CRC_SIGNAL: &str = "E2E_CRC";
/// Name of the E2E rolling-counter signal in every message.
pub const COUNTER_SIGNAL: &str = "E2E_Counter";

/// One DBC message with its E2E signals resolved, ready to build sealed frames.
#[derive(Debug, Clone)]
pub struct SealedMessage {
    message: Message,
    crc: Signal,
    counter: Signal,
}

fn dbc_error(what: String) -> SimError {
    SimError::Dbc(what)
}

impl SealedMessage {
    pub fn new(db: &Database, name: &str) -> Result<Self, SimError> {
        let message = db
            .message_by_name(name)
            .ok_or_else(|| dbc_error(format!("message {name} is missing")))?
            .clone();
        let find = |signal: &str| {
            message
                .signal(signal)
                .cloned()
                .ok_or_else(|| dbc_error(format!("message {name} has no signal {signal}")))
        };
        let crc = find(CRC_SIGNAL)?;
        let counter = find(COUNTER_SIGNAL)?;
        Ok(Self {
            message,
            crc,
            counter,
        })
    }

    pub fn message(&self) -> &Message {
        &self.message
    }

    pub fn crc(&self) -> &Signal {
        &self.crc
    }

    pub fn counter(&self) -> &Signal {
        &self.counter
    }

    /// A signal of this message (checked once at start-up).
    pub fn signal(&self, name: &str) -> Result<Signal, SimError> {
        self.message.signal(name).cloned().ok_or_else(|| {
            dbc_error(format!(
                "message {} has no signal {name}",
                self.message.name
            ))
        })
    }

    /// A sealed frame: `fill` writes the data signals, then counter and CRC are set.
    pub fn frame(
        &self,
        counter: u8,
        fill: impl FnOnce(&mut [u8]) -> Result<(), ads_gateway::can::dbc::EncodeError>,
    ) -> Result<CanFrame, SimError> {
        let mut payload = [0u8; 8];
        let size = self.message.size.min(8);
        let bytes = &mut payload[..size];
        fill(bytes).map_err(|e| dbc_error(format!("encoding {}: {e}", self.message.name)))?;
        e2e::try_seal(bytes, self.message.id, &self.crc, &self.counter, counter)
            .map_err(|e| dbc_error(format!("sealing {}: {e}", self.message.name)))?;
        self.message
            .frame_from_payload(bytes)
            .map_err(|e| dbc_error(format!("frame {}: {e}", self.message.name)))
    }
}

/// Encoder of every sensor frame the simulator emits.
#[derive(Debug, Clone)]
pub struct SensorEncoder {
    imu_xy: SealedMessage,
    imu_z: SealedMessage,
    imu_time: SealedMessage,
    delta_x: Signal,
    delta_y: Signal,
    delta_z: Signal,
    imu_status: Signal,
    sample_index: Signal,
    time_sample_index: Signal,
    time_tov: Signal,
    st: StarEncoder,
}

/// Encoder of one star-tracker head's five messages (`ST_*` for head 1,
/// `ST2_*`, `ST3_*` for the others).
#[derive(Debug, Clone)]
pub struct StarEncoder {
    st_quaternion: [SealedMessage; 4],
    st_components: [Signal; 4],
    st_time: SealedMessage,
    st_valid: Signal,
    st_num_stars: Signal,
    st_tov: Signal,
}

impl StarEncoder {
    /// Head `head` (0-based) of `db`.
    pub fn new(db: &Database, head: usize) -> Result<Self, SimError> {
        let prefix = match head {
            0 => "ST".to_string(),
            h => format!("ST{}", h + 1),
        };
        let message = |suffix: &str| SealedMessage::new(db, &format!("{prefix}_{suffix}"));
        let st_quaternion = [
            message("Quaternion_W")?,
            message("Quaternion_X")?,
            message("Quaternion_Y")?,
            message("Quaternion_Z")?,
        ];
        let st_components = [
            st_quaternion[0].signal(&format!("{prefix}_QuatW"))?,
            st_quaternion[1].signal(&format!("{prefix}_QuatX"))?,
            st_quaternion[2].signal(&format!("{prefix}_QuatY"))?,
            st_quaternion[3].signal(&format!("{prefix}_QuatZ"))?,
        ];
        let st_time = message("Time")?;
        Ok(Self {
            st_valid: st_time.signal(&format!("{prefix}_Valid"))?,
            st_num_stars: st_time.signal(&format!("{prefix}_NumStars"))?,
            st_tov: st_time.signal(&format!("{prefix}_TimeOfValidity"))?,
            st_quaternion,
            st_components,
            st_time,
        })
    }

    /// The five frames of a star-tracker measurement, the time frame last.
    pub fn star(&self, data: &StarFrameData, counter: u8) -> Result<[CanFrame; 5], SimError> {
        let component = |i: usize| {
            self.st_quaternion[i]
                .frame(counter, |p| self.st_components[i].encode(data.q_wxyz[i], p))
        };
        let time = self.st_time.frame(counter, |p| {
            self.st_valid.encode_raw(i64::from(data.valid), p)?;
            self.st_num_stars.encode_raw(i64::from(data.num_stars), p)?;
            self.st_tov.encode_raw(i64::from(data.tov_us), p)
        })?;
        Ok([
            component(0)?,
            component(1)?,
            component(2)?,
            component(3)?,
            time,
        ])
    }
}

/// One IMU sample as the bus sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImuFrameData {
    /// Increments in LSBs of DeltaAngleX/Y/Z.
    pub raw: [i64; 3],
    pub sample_index: u16,
    pub status: u8,
}

/// One star-tracker measurement as the bus sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StarFrameData {
    /// Scalar first, inertial → sensor.
    pub q_wxyz: [f64; 4],
    pub valid: bool,
    pub num_stars: u8,
    /// Time of validity, vehicle µs modulo 2³².
    pub tov_us: u32,
}

impl SensorEncoder {
    pub fn new(db: &Database) -> Result<Self, SimError> {
        let imu_xy = SealedMessage::new(db, "IMU_Increment_XY")?;
        let imu_z = SealedMessage::new(db, "IMU_Increment_Z")?;
        let imu_time = SealedMessage::new(db, "IMU_Time")?;
        Ok(Self {
            delta_x: imu_xy.signal("DeltaAngleX")?,
            delta_y: imu_xy.signal("DeltaAngleY")?,
            delta_z: imu_z.signal("DeltaAngleZ")?,
            imu_status: imu_z.signal("IMU_Status")?,
            sample_index: imu_z.signal("IMU_SampleIndex")?,
            time_sample_index: imu_time.signal("IMU_Time_SampleIndex")?,
            time_tov: imu_time.signal("IMU_Time_TimeOfValidity")?,
            imu_xy,
            imu_z,
            imu_time,
            st: StarEncoder::new(db, 0)?,
        })
    }

    /// The increment LSB (arcsec) as the DBC defines it (DeltaAngleX factor).
    pub fn increment_lsb_arcsec(&self) -> f64 {
        self.delta_x.factor
    }

    /// Largest |raw| increment the DBC signals can carry.
    pub fn increment_raw_limit(&self) -> i64 {
        let bits = self
            .delta_x
            .size()
            .min(self.delta_y.size())
            .min(self.delta_z.size());
        (1i64 << (bits - 1)) - 1
    }

    /// IMU_Increment_XY and IMU_Increment_Z of one sample.
    pub fn imu_sample(&self, data: &ImuFrameData, counter: u8) -> Result<[CanFrame; 2], SimError> {
        let xy = self.imu_xy.frame(counter, |p| {
            self.delta_x.encode_raw(data.raw[0], p)?;
            self.delta_y.encode_raw(data.raw[1], p)
        })?;
        let z = self.imu_z.frame(counter, |p| {
            self.imu_status.encode_raw(i64::from(data.status), p)?;
            self.delta_z.encode_raw(data.raw[2], p)?;
            self.sample_index
                .encode_raw(i64::from(data.sample_index), p)
        })?;
        Ok([xy, z])
    }

    /// IMU_Time tying `sample_index` to vehicle time `tov_us` (µs mod 2³²).
    pub fn imu_time(
        &self,
        sample_index: u16,
        tov_us: u32,
        counter: u8,
    ) -> Result<CanFrame, SimError> {
        self.imu_time.frame(counter, |p| {
            self.time_sample_index
                .encode_raw(i64::from(sample_index), p)?;
            self.time_tov.encode_raw(i64::from(tov_us), p)
        })
    }

    /// The five frames of a star-tracker measurement, ST_Time last.
    pub fn star(&self, data: &StarFrameData, counter: u8) -> Result<[CanFrame; 5], SimError> {
        self.st.star(data, counter)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn decode<'a>(db: &'a Database, frame: &CanFrame) -> ads_gateway::can::dbc::DecodedMessage<'a> {
        db.decode(frame).unwrap()
    }

    #[test]
    fn imu_frames_round_trip_through_the_codec_with_valid_e2e() {
        let db = Database::builtin_ads();
        let enc = SensorEncoder::new(&db).unwrap();
        approx::assert_abs_diff_eq!(enc.increment_lsb_arcsec(), 5e-5);
        assert_eq!(enc.increment_raw_limit(), (1 << 25) - 1);
        let data = ImuFrameData {
            raw: [123_456, -7, -(1 << 25) + 1],
            sample_index: 65535,
            status: 0,
        };
        let [xy, z] = enc.imu_sample(&data, 9).unwrap();
        let dxy = decode(&db, &xy);
        assert_eq!(dxy.message.name, "IMU_Increment_XY");
        assert!((dxy.get("DeltaAngleX").unwrap() - 123_456.0 * 5e-5).abs() < 1e-12);
        assert!((dxy.get("DeltaAngleY").unwrap() + 7.0 * 5e-5).abs() < 1e-12);
        assert_eq!(dxy.get("E2E_Counter"), Some(9.0));
        let dz = decode(&db, &z);
        assert_eq!(dz.get("IMU_SampleIndex"), Some(65535.0));
        assert_eq!(dz.get("E2E_Counter"), Some(9.0));
        for f in [&xy, &z] {
            let crc = db
                .message_by_id(f.id())
                .unwrap()
                .signal(CRC_SIGNAL)
                .unwrap();
            e2e::check(f, crc).unwrap();
        }
        assert!(enc
            .imu_sample(
                &ImuFrameData {
                    raw: [1 << 25, 0, 0],
                    ..data
                },
                0
            )
            .is_err());
    }

    #[test]
    fn star_frames_round_trip_and_share_the_counter() {
        let db = Database::builtin_ads();
        let enc = SensorEncoder::new(&db).unwrap();
        let q = [0.5f64.sqrt(), 0.5, -0.5, 0.0];
        let data = StarFrameData {
            q_wxyz: q,
            valid: true,
            num_stars: 11,
            tov_us: 4_294_967_295,
        };
        let frames = enc.star(&data, 15).unwrap();
        let names: Vec<String> = frames
            .iter()
            .map(|f| decode(&db, f).message.name.clone())
            .collect();
        assert_eq!(
            names,
            [
                "ST_Quaternion_W",
                "ST_Quaternion_X",
                "ST_Quaternion_Y",
                "ST_Quaternion_Z",
                "ST_Time"
            ]
        );
        for (i, f) in frames[..4].iter().enumerate() {
            let d = decode(&db, f);
            assert!((d.signals[2].1 - q[i]).abs() <= 0.5f64.powi(31));
            assert_eq!(d.get("E2E_Counter"), Some(15.0));
        }
        let t = decode(&db, &frames[4]);
        assert_eq!(t.get("ST_TimeOfValidity"), Some(4_294_967_295.0));
        assert_eq!(t.get("ST_Valid"), Some(1.0));
        assert_eq!(t.get("ST_NumStars"), Some(11.0));
    }

    #[test]
    fn imu_time_frame_carries_index_and_time() {
        let db = Database::builtin_ads();
        let enc = SensorEncoder::new(&db).unwrap();
        let f = enc.imu_time(16, 1_000_125_000, 3).unwrap();
        let d = decode(&db, &f);
        assert_eq!(d.get("IMU_Time_SampleIndex"), Some(16.0));
        assert_eq!(d.get("IMU_Time_TimeOfValidity"), Some(1_000_125_000.0));
        assert_eq!(d.get("E2E_Counter"), Some(3.0));
    }
}
