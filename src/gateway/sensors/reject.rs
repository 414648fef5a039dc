//! Rejected sensor frames as values: why ([`RejectReason`], the counted
//! class), which input ([`SensorInput`], named by its mapping key) and the
//! typed evidence ([`RejectDetail`]). Nothing here allocates, so a bus full of
//! bad frames costs no more than a bus of good ones; text is made only when
//! an error is displayed (rate-limited by the caller).

use crate::can::frame::CanId;
use crate::units::DEG;

crate::count_keys! {
    /// Why a sensor frame was rejected (one counter each).
    pub enum RejectReason {
        /// E2E CRC mismatch.
        Crc => "crc",
        /// The same counter value twice in a row.
        Duplicate => "duplicate",
        /// A frame whose partner frames (same counter) were missing.
        Unpaired => "unpaired",
        /// The codec could not decode it (too short, bad value).
        Decode => "decode",
        /// An IMU sample before any `IMU_Time` reference.
        NoTimeReference => "no_time_reference",
        /// A star-tracker quaternion whose norm is far from 1.
        InvalidQuaternion => "invalid_quaternion",
        /// An IMU sample beyond the plausibility limits of `[supervision]`
        /// (rate or change of rate): a spike, bridged like a lost sample.
        Implausible => "implausible",
        /// A star-tracker measurement that may be on either side of a
        /// vehicle clock step (which clock its time is on cannot be told).
        AmbiguousEpoch => "ambiguous_epoch",
    }
}

/// Which sensor input a frame was read as, named by its mapping key in the
/// configuration (`[inputs.imu_xy]` ...), where the DBC message name is set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SensorInput {
    ImuXy,
    ImuZ,
    ImuTime,
    /// A star-tracker quaternion component of head `.0` (0-based):
    /// `.1` = 0..4 for W, X, Y, Z.
    StarComponent(usize, usize),
    /// The completing time frame of head `.0` (0-based).
    StarTime(usize),
}

impl SensorInput {
    /// The configuration key of the input.
    pub fn key(self) -> &'static str {
        match self {
            SensorInput::ImuXy => "inputs.imu_xy",
            SensorInput::ImuZ => "inputs.imu_z",
            SensorInput::ImuTime => "inputs.imu_time",
            SensorInput::StarComponent(head, i) => {
                const KEYS: [[&str; 4]; 3] = [
                    [
                        "inputs.star_w",
                        "inputs.star_x",
                        "inputs.star_y",
                        "inputs.star_z",
                    ],
                    [
                        "inputs.star2_w",
                        "inputs.star2_x",
                        "inputs.star2_y",
                        "inputs.star2_z",
                    ],
                    [
                        "inputs.star3_w",
                        "inputs.star3_x",
                        "inputs.star3_y",
                        "inputs.star3_z",
                    ],
                ];
                KEYS[head.min(2)][i.min(3)]
            }
            SensorInput::StarTime(head) => {
                ["inputs.star_time", "inputs.star2_time", "inputs.star3_time"][head.min(2)]
            }
        }
    }
}

/// The evidence behind a rejection.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RejectDetail {
    #[error("{actual} bytes, the DBC says {expected}")]
    Length { actual: usize, expected: usize },
    #[error("E2E CRC mismatch: computed {computed:#04X}, frame carries {carried:#04X}")]
    CrcMismatch { computed: u8, carried: u8 },
    /// A signal of the frame could not be decoded (named by its role).
    #[error("signal {signal} could not be decoded")]
    Signal { signal: &'static str },
    #[error("counter {counter} repeated")]
    CounterRepeated { counter: u8 },
    #[error("counter {counter}: no {partner} frame followed")]
    PartnerNotFollowed { counter: u8, partner: SensorInput },
    #[error("counter {counter}: no {partner} frame before it")]
    PartnerMissing { counter: u8, partner: SensorInput },
    #[error("counter {counter} does not match the {partner} counter {partner_counter}")]
    CounterMismatch {
        counter: u8,
        partner: SensorInput,
        partner_counter: u8,
    },
    #[error("sample index {index} repeated or out of order (last was {last})")]
    IndexNotAhead { index: u16, last: u16 },
    #[error("sample {seq} before the first {reference}")]
    BeforeTimeReference { seq: u64, reference: SensorInput },
    #[error("time of validity on either side of a vehicle clock step of {step_s} s")]
    EpochAcrossClockStep { step_s: f64 },
    #[error("quaternion norm {norm}")]
    QuaternionNorm { norm: f64 },
    #[error("rate {:.3} deg/s above the limit {:.3} deg/s", rate_rad_s / DEG, limit_rad_s / DEG)]
    RateAboveLimit { rate_rad_s: f64, limit_rad_s: f64 },
    #[error(
        "change of rate {:.1} deg/s² above the limit {:.1} deg/s²",
        accel_rad_s2 / DEG,
        limit_rad_s2 / DEG
    )]
    AccelAboveLimit {
        accel_rad_s2: f64,
        limit_rad_s2: f64,
    },
}

impl std::fmt::Display for SensorInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

/// A rejected sensor frame.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{input} frame 0x{id}: {}: {detail}", reason.as_str())]
pub struct SensorError {
    pub reason: RejectReason,
    pub input: SensorInput,
    pub id: CanId,
    pub detail: RejectDetail,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_names_the_input_key_the_id_and_the_evidence() {
        let e = SensorError {
            reason: RejectReason::Unpaired,
            input: SensorInput::ImuZ,
            id: CanId::Standard(0x101),
            detail: RejectDetail::PartnerMissing {
                counter: 3,
                partner: SensorInput::ImuXy,
            },
        };
        assert_eq!(
            e.to_string(),
            "inputs.imu_z frame 0x101: unpaired: counter 3: no inputs.imu_xy frame before it"
        );
    }
}
