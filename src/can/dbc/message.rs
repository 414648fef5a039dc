//! One DBC message (`BO_`): its id, size and signals; decoding a payload into
//! physical values and encoding named values into a frame, with simple
//! multiplexing.

use super::error::{DecodeError, EncodeError};
use super::signal::{MuxRole, Signal};
use crate::can::frame::{CanFrame, CanId, FD_LENGTHS, MAX_CLASSIC_LEN, MAX_FD_LEN};

/// A message of the database.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub name: String,
    pub id: CanId,
    /// Payload size in bytes from the DBC (0..=64).
    pub size: usize,
    pub signals: Vec<Signal>,
    /// The `CM_ BO_` comment, if any.
    pub comment: Option<String>,
    /// Sending node, if the DBC names one.
    pub transmitter: Option<String>,
    /// Sent as a CAN FD frame (size above 8, or `VFrameFormat` says FD).
    pub is_fd: bool,
    /// The name of the file or text this message was loaded from.
    pub source: String,
}

/// A decoded frame: the message and its active signals' physical values, in
/// the order of the DBC.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedMessage<'a> {
    pub message: &'a Message,
    pub signals: Vec<(&'a Signal, f64)>,
}

impl DecodedMessage<'_> {
    /// The physical value of a decoded signal by name.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.signals
            .iter()
            .find(|(s, _)| s.name == name)
            .map(|(_, v)| *v)
    }
}

impl Message {
    pub fn signal(&self, name: &str) -> Option<&Signal> {
        self.signals.iter().find(|s| s.name == name)
    }

    /// The multiplexor signal (`M`), if the message is multiplexed.
    pub fn multiplexor(&self) -> Option<&Signal> {
        self.signals.iter().find(|s| s.is_multiplexor())
    }

    /// Raw multiplexor values that select at least one signal, ascending.
    pub fn mux_values(&self) -> Vec<u64> {
        let mut values: Vec<u64> = self
            .signals
            .iter()
            .filter_map(|s| match s.mux() {
                MuxRole::Multiplexed(v) => Some(v),
                _ => None,
            })
            .collect();
        values.sort_unstable();
        values.dedup();
        values
    }

    /// The length of the frame [`Message::encode`] produces: the DBC size,
    /// rounded up to a valid CAN FD length for FD messages.
    pub fn frame_len(&self) -> usize {
        if self.is_fd {
            FD_LENGTHS
                .iter()
                .copied()
                .find(|&len| len >= self.size)
                .unwrap_or(MAX_FD_LEN)
        } else {
            self.size
        }
    }

    /// Decodes a payload into the physical values of the signals that are
    /// present (plain signals, the multiplexor, and the multiplexed signals
    /// of the active multiplexor value). A payload shorter than the message
    /// size is an error; extra bytes are ignored.
    pub fn decode(&self, data: &[u8]) -> Result<Vec<(&Signal, f64)>, DecodeError> {
        let mut out = Vec::with_capacity(self.signals.len());
        self.decode_into(data, &mut out)?;
        Ok(out)
    }

    /// As [`Message::decode`], into a caller-owned vector (cleared first),
    /// so a hot loop can reuse its allocation.
    pub fn decode_into<'a>(
        &'a self,
        data: &[u8],
        out: &mut Vec<(&'a Signal, f64)>,
    ) -> Result<(), DecodeError> {
        out.clear();
        if data.len() < self.size {
            return Err(DecodeError::WrongLength {
                message: self.name.clone(),
                expected: self.size,
                actual: data.len(),
            });
        }
        let active_mux = self.active_mux_value(data)?;
        for signal in &self.signals {
            if is_present(signal, active_mux) {
                out.push((signal, signal.decode(data)?));
            }
        }
        Ok(())
    }

    /// The multiplexor's raw value in `data`, checked to select something.
    fn active_mux_value(&self, data: &[u8]) -> Result<Option<u64>, DecodeError> {
        let Some(multiplexor) = self.multiplexor() else {
            return Ok(None);
        };
        let value = multiplexor.decode_bits(data)?;
        if !self.selects_any(value) {
            return Err(DecodeError::UnknownMuxValue {
                message: self.name.clone(),
                multiplexor: multiplexor.name.clone(),
                value,
            });
        }
        Ok(Some(value))
    }

    /// Whether a raw multiplexor value selects at least one signal.
    fn selects_any(&self, mux_value: u64) -> bool {
        self.signals
            .iter()
            .any(|s| s.mux() == MuxRole::Multiplexed(mux_value))
    }

    /// Encodes physical values by signal name into a frame of this message.
    /// A signal not given is sent as raw 0. For a multiplexed message the
    /// multiplexor's value is required, and only the signals it selects may
    /// be given.
    pub fn encode(&self, values: &[(&str, f64)]) -> Result<CanFrame, EncodeError> {
        let mut payload = [0u8; MAX_FD_LEN];
        let len = self.frame_len();
        self.encode_into(values, &mut payload[..len])?;
        self.frame_from_payload(&payload[..len])
    }

    /// As [`Message::encode`], into `buf` (which must hold the message size;
    /// bits of signals not given are left as they are in `buf`).
    pub fn encode_into(&self, values: &[(&str, f64)], buf: &mut [u8]) -> Result<(), EncodeError> {
        let signals = self.resolve_names(values)?;
        let active_mux = match self.multiplexor() {
            None => None,
            Some(multiplexor) => {
                let (_, value) = signals
                    .iter()
                    .find(|(s, _)| s.is_multiplexor())
                    .ok_or_else(|| EncodeError::MuxValueMissing {
                        message: self.name.clone(),
                        multiplexor: multiplexor.name.clone(),
                    })?;
                let mux_value = multiplexor.physical_to_bits(*value)?;
                // Refuse what decode would refuse: a value selecting nothing.
                if !self.selects_any(mux_value) {
                    return Err(EncodeError::UnknownMuxValue {
                        message: self.name.clone(),
                        multiplexor: multiplexor.name.clone(),
                        mux_value,
                    });
                }
                Some((multiplexor, mux_value))
            }
        };
        for (signal, value) in &signals {
            if let (MuxRole::Multiplexed(wanted), Some((multiplexor, active))) =
                (signal.mux(), active_mux)
            {
                if wanted != active {
                    return Err(EncodeError::SignalNotInMux {
                        message: self.name.clone(),
                        signal: signal.name.clone(),
                        multiplexor: multiplexor.name.clone(),
                        mux_value: active,
                    });
                }
            }
            signal.encode(*value, buf)?;
        }
        Ok(())
    }

    /// Looks up every name; unknown or repeated names are errors.
    fn resolve_names(&self, values: &[(&str, f64)]) -> Result<Vec<(&Signal, f64)>, EncodeError> {
        let mut resolved: Vec<(&Signal, f64)> = Vec::with_capacity(values.len());
        for (index, (name, value)) in values.iter().enumerate() {
            let signal = self
                .signal(name)
                .ok_or_else(|| EncodeError::UnknownSignal {
                    message: self.name.clone(),
                    signal: (*name).to_string(),
                })?;
            if values[..index].iter().any(|(earlier, _)| earlier == name) {
                return Err(EncodeError::DuplicateSignal {
                    message: self.name.clone(),
                    signal: (*name).to_string(),
                });
            }
            resolved.push((signal, *value));
        }
        Ok(resolved)
    }

    /// A frame of this message's kind (classical or FD) and id.
    pub fn frame_from_payload(&self, payload: &[u8]) -> Result<CanFrame, EncodeError> {
        if self.is_fd || payload.len() > MAX_CLASSIC_LEN {
            Ok(CanFrame::fd(self.id, payload, 0)?)
        } else {
            Ok(CanFrame::classic(self.id, payload)?)
        }
    }
}

fn is_present(signal: &Signal, active_mux: Option<u64>) -> bool {
    match signal.mux() {
        MuxRole::Plain | MuxRole::Multiplexor => true,
        MuxRole::Multiplexed(wanted) => active_mux == Some(wanted),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use crate::can::dbc::Database;

    #[test]
    fn decode_into_reuses_the_vector_and_keeps_dbc_order() {
        let database = Database::builtin_ads();
        let message = database.message_by_name("IMU_Increment_Z").unwrap();
        let frame = message
            .encode(&[("DeltaAngleZ", -1.5), ("IMU_SampleIndex", 65535.0)])
            .unwrap();
        let mut out = Vec::with_capacity(8);
        message.decode_into(frame.data(), &mut out).unwrap();
        let names: Vec<&str> = out.iter().map(|(s, _)| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "E2E_CRC",
                "E2E_Counter",
                "IMU_Status",
                "DeltaAngleZ",
                "IMU_SampleIndex"
            ]
        );
        approx::assert_abs_diff_eq!(out[3].1, -1.5);
        approx::assert_abs_diff_eq!(out[4].1, 65535.0);
        message.decode_into(frame.data(), &mut out).unwrap();
        assert_eq!(out.len(), 5, "cleared before refilling");
    }

    #[test]
    fn classic_messages_encode_classic_frames_of_their_size() {
        let database = Database::builtin_ads();
        let message = database.message_by_name("ST_Time").unwrap();
        assert_eq!(message.frame_len(), 8);
        let frame = message.encode(&[]).unwrap();
        assert_eq!(frame.kind(), crate::FrameKind::Classic);
        assert_eq!(frame.data(), [0; 8]);
    }
}
