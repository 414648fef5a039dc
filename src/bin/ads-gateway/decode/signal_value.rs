//! How a decoded signal value is shown: as an integer, a float, or the name
//! from its value table. Shared by the text and JSON outputs of `decode`.
//!
//! cantools prints a signal as an integer when its scaling is integral
//! (`(1,0)`), which is also what makes counters, CRCs and indices read
//! naturally in JSON; everything else is a float.

use ads_gateway::can::dbc::{Signal, ValueType};

/// Largest integer every f64 holds exactly.
const MAX_EXACT_INTEGER: f64 = 9_007_199_254_740_992.0;

/// One signal value, ready to print.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SignalValue {
    Integer(i64),
    Float(f64),
}

/// A decoded signal: its value, and the value-table name of its raw value
/// if the table has one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShownSignal<'a> {
    pub signal: &'a Signal,
    pub value: SignalValue,
    pub choice: Option<&'a str>,
}

impl<'a> ShownSignal<'a> {
    /// `physical` as decoded from `data` by the codec.
    pub fn new(signal: &'a Signal, physical: f64, data: &[u8]) -> Self {
        let choice = if signal.value_table().is_empty() {
            None
        } else {
            signal
                .decode_raw(data)
                .ok()
                .and_then(|raw| signal.value_name(raw))
        };
        Self {
            signal,
            value: value_of(signal, physical),
            choice,
        }
    }
}

pub fn has_integer_scaling(signal: &Signal) -> bool {
    matches!(signal.value_type(), ValueType::Signed | ValueType::Unsigned)
        && signal.factor.fract() == 0.0
        && signal.offset.fract() == 0.0
}

fn value_of(signal: &Signal, physical: f64) -> SignalValue {
    if has_integer_scaling(signal) && physical.is_finite() && physical.abs() <= MAX_EXACT_INTEGER {
        SignalValue::Integer(physical as i64)
    } else {
        SignalValue::Float(physical)
    }
}
