//! Which DBC message and signal carries which quantity.
//!
//! The DBC is the single source of truth for ids and bit layouts; this
//! mapping only names things. Its defaults match `dbc/ads.dbc`, and a
//! configuration file may rename any of them, so a sensor with a different
//! DBC plugs in without recompiling. [`SensorMapping::resolve`] checks every
//! name against the loaded database once at start-up and keeps the signal
//! definitions, so the hot path codes without lookups or allocation.
//! Units come from the DBC signal's unit string and are converted to SI here.

use serde::{Deserialize, Serialize};

use crate::can::dbc::{Database, Message, Signal};
use crate::can::frame::CanId;

/// A mapping name that the DBC does not have, or a unit we cannot convert.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MappingError {
    #[error("mapping key `{key}` names message `{message}`, which {dbc} does not define")]
    UnknownMessage {
        key: String,
        message: String,
        dbc: String,
    },
    #[error(
        "mapping key `{key}` names signal `{signal}`, which message `{message}` in {dbc} does not have"
    )]
    UnknownSignal {
        key: String,
        signal: String,
        message: String,
        dbc: String,
    },
    #[error(
        "signal `{signal}` (mapping key `{key}`) has unit `{unit}` in {dbc}; expected {expected}"
    )]
    UnsupportedUnit {
        key: String,
        signal: String,
        unit: String,
        expected: &'static str,
        dbc: String,
    },
}

fn default_crc() -> Option<String> {
    Some("E2E_CRC".into())
}
fn default_counter() -> Option<String> {
    Some("E2E_Counter".into())
}

/// E2E protection signals of one message; `None` switches that check off
/// (for sensors whose DBC has no CRC or counter).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct E2eNames {
    #[serde(default = "default_crc")]
    pub crc: Option<String>,
    #[serde(default = "default_counter")]
    pub counter: Option<String>,
}

impl Default for E2eNames {
    fn default() -> Self {
        Self {
            crc: default_crc(),
            counter: default_counter(),
        }
    }
}

/// Declares a names struct for one message: its DBC message name, its E2E
/// signals and its quantity signals, all with defaults for `dbc/ads.dbc`.
macro_rules! names_struct {
    ($(#[$doc:meta])* $name:ident, $message:literal { $($field:ident = $default:literal),* $(,)? }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            pub message: String,
            #[serde(flatten)]
            pub e2e: $crate::gateway::mapping::E2eNames,
            $(pub $field: String,)*
        }

        impl Default for $name {
            fn default() -> Self {
                Self {
                    message: $message.into(),
                    e2e: $crate::gateway::mapping::E2eNames::default(),
                    $($field: $default.into(),)*
                }
            }
        }
    };
}
#[allow(unused_imports)]
pub(crate) use names_struct;

/// A signal with the factor that takes its physical value to SI.
#[derive(Debug, Clone)]
pub struct SiSignal {
    pub signal: Signal,
    pub to_si: f64,
}

/// One message's id and E2E signals, resolved.
#[derive(Debug, Clone)]
pub struct ResolvedMessage {
    pub name: String,
    pub id: CanId,
    pub size: usize,
    pub crc: Option<Signal>,
    pub counter: Option<Signal>,
}

/// Looks names up in one database, producing errors that name the key.
#[derive(Debug)]
pub struct Resolver<'a> {
    pub db: &'a Database,
    /// How to name the DBC in messages (its file names).
    pub dbc_name: &'a str,
}

impl<'a> Resolver<'a> {
    pub fn message(&self, key: &str, name: &str) -> Result<&'a Message, MappingError> {
        self.db
            .message_by_name(name)
            .ok_or_else(|| MappingError::UnknownMessage {
                key: key.into(),
                message: name.into(),
                dbc: self.dbc_name.into(),
            })
    }

    pub fn signal(&self, message: &Message, key: &str, name: &str) -> Result<Signal, MappingError> {
        message
            .signal(name)
            .cloned()
            .ok_or_else(|| MappingError::UnknownSignal {
                key: key.into(),
                signal: name.into(),
                message: message.name.clone(),
                dbc: self.dbc_name.into(),
            })
    }

    pub fn si_signal(
        &self,
        message: &Message,
        key: &str,
        name: &str,
        expected: &'static str,
        convert: fn(&str) -> Option<f64>,
    ) -> Result<SiSignal, MappingError> {
        let signal = self.signal(message, key, name)?;
        let to_si = convert(&signal.unit).ok_or_else(|| MappingError::UnsupportedUnit {
            key: key.into(),
            signal: name.into(),
            unit: signal.unit.clone(),
            expected,
            dbc: self.dbc_name.into(),
        })?;
        Ok(SiSignal { signal, to_si })
    }

    pub fn resolved_message(
        &self,
        key: &str,
        name: &str,
        e2e: &E2eNames,
    ) -> Result<(&'a Message, ResolvedMessage), MappingError> {
        let message = self.message(&format!("{key}.message"), name)?;
        let crc = match &e2e.crc {
            Some(n) => Some(self.signal(message, &format!("{key}.crc"), n)?),
            None => None,
        };
        let counter = match &e2e.counter {
            Some(n) => Some(self.signal(message, &format!("{key}.counter"), n)?),
            None => None,
        };
        let resolved = ResolvedMessage {
            name: message.name.clone(),
            id: message.id,
            size: message.size,
            crc,
            counter,
        };
        Ok((message, resolved))
    }
}

pub mod current_outputs;
pub mod gyro_matrix_outputs;
pub mod outputs;
pub mod sensors;

pub use outputs::{OutputMapping, ResolvedOutputMapping};
pub use sensors::{ResolvedSensorMapping, SensorMapping};
