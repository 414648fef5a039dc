//! What the table outputs of `decode` (CSV, Parquet) share: one table per
//! DBC message, a `t` column and one column per signal in DBC order, and the
//! row of a decoded frame with `None` for signals the frame does not carry
//! (multiplexed signals of another multiplexor value).

use ads_gateway::can::dbc::{Message, Signal};

use crate::decode::outcome::Outcome;
use crate::decode::signal_value::{ShownSignal, SignalValue};

/// The decoded frame as one row of its message's table, or `None` for frames
/// that are not decoded (unknown ids, decode errors, remote and error frames
/// only appear in the text and JSON outputs).
pub fn row_of<'a>(outcome: &'a Outcome<'a>) -> Option<(&'a Message, Vec<Option<SignalValue>>)> {
    let Outcome::Decoded { message, signals } = outcome else {
        return None;
    };
    let mut row = vec![None; message.signals.len()];
    for shown in signals {
        if let Some(i) = column_of(message, shown) {
            row[i] = Some(shown.value);
        }
    }
    Some((message, row))
}

fn column_of(message: &Message, shown: &ShownSignal<'_>) -> Option<usize> {
    message
        .signals
        .iter()
        .position(|s: &Signal| std::ptr::eq(s, shown.signal))
}

/// A message name as a file or folder name: characters other than ASCII
/// letters, digits, `_` and `-` become `_` (DBC names are C identifiers, so
/// this only matters for odd files).
pub fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
