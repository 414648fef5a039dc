//! The text output of `decode`: the line of `cantools decode --single-line`,
//! character for character for decodable and unknown frames, so the two can
//! be diffed:
//!
//! `(1436509052.249713) vcan0 100#0011223344556677 :: IMU_Increment_XY(E2E_CRC: 0, E2E_Counter: 1, DeltaAngleX: 220.18725 arcsec, ...)`
//!
//! Floats are printed as Python's `repr` prints them (shortest round-trip
//! digits, exponent below 1e-4 and from 1e16), integers for integral scaling,
//! value-table names instead of numbers, the unit after the value.

use std::fmt::Write as _;

use ads_gateway::can::candump::{CandumpFrame, CandumpTime, LogRecord, TimePrecision};

use crate::decode::outcome::Outcome;
use crate::decode::signal_value::{ShownSignal, SignalValue};

/// The log line as we would write it, with as many decimals as the time needs.
pub fn log_line(record: &LogRecord) -> String {
    format!(
        "({}) {} {}",
        CandumpTime(record.time, precision_for(record)),
        record.iface,
        CandumpFrame(&record.frame)
    )
}

/// Six decimals unless the time has sub-microsecond digits.
pub fn precision_for(record: &LogRecord) -> TimePrecision {
    if record.time.nanos.is_multiple_of(1000) {
        TimePrecision::Micros
    } else {
        TimePrecision::Nanos
    }
}

pub fn render(record: &LogRecord, outcome: &Outcome<'_>) -> String {
    let mut line = log_line(record);
    line.push_str(" ::");
    match outcome {
        Outcome::Decoded { message, signals } => {
            let _ = write!(line, " {}(", message.name);
            for (i, shown) in signals.iter().enumerate() {
                if i > 0 {
                    line.push_str(", ");
                }
                push_signal(&mut line, shown);
            }
            line.push(')');
        }
        Outcome::Unknown => {
            let id = record.frame.id().raw();
            let _ = write!(line, " Unknown frame id {id} (0x{id:x})");
        }
        Outcome::Failed { error, .. } => {
            let _ = write!(line, " {error}");
        }
        Outcome::Remote { message, dlc } => {
            let _ = write!(line, " remote request, DLC {dlc}");
            if let Some(message) = message {
                let _ = write!(line, ", for {}", message.name);
            }
        }
        Outcome::ErrorFrame => line.push_str(" error frame"),
    }
    line
}

fn push_signal(line: &mut String, shown: &ShownSignal<'_>) {
    let _ = write!(line, "{}: ", shown.signal.name);
    if let Some(choice) = shown.choice {
        line.push_str(choice);
        return;
    }
    match shown.value {
        SignalValue::Integer(i) => {
            let _ = write!(line, "{i}");
        }
        SignalValue::Float(f) => line.push_str(&python_float_repr(f)),
    }
    if !shown.signal.unit.is_empty() {
        line.push(' ');
        line.push_str(&shown.signal.unit);
    }
}

/// `repr(float)` of Python 3: the shortest digits that round-trip, in fixed
/// notation when the decimal exponent is in -4..16, else as `d.ddde±XX`.
pub fn python_float_repr(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if x == 0.0 {
        return if x.is_sign_negative() {
            "-0.0".into()
        } else {
            "0.0".into()
        };
    }
    // Rust's `{:e}` gives the same shortest round-trip digits: `d.ddde-N`.
    let scientific = format!("{:e}", x.abs());
    let (mantissa, exponent) = scientific
        .split_once('e')
        .unwrap_or((scientific.as_str(), "0"));
    let exponent: i32 = exponent.parse().unwrap_or(0);
    let digits: String = mantissa.chars().filter(char::is_ascii_digit).collect();
    let sign = if x < 0.0 { "-" } else { "" };
    if (-4..16).contains(&exponent) {
        format!("{sign}{}", fixed_notation(&digits, exponent))
    } else {
        let exp_sign = if exponent < 0 { '-' } else { '+' };
        format!("{sign}{mantissa}e{exp_sign}{:02}", exponent.abs())
    }
}

/// Digits `d1 d2 d3...` meaning `d1.d2d3... × 10^exponent`, in fixed notation
/// with at least one digit after the point.
fn fixed_notation(digits: &str, exponent: i32) -> String {
    if exponent < 0 {
        let zeros = "0".repeat((-exponent - 1) as usize);
        return format!("0.{zeros}{digits}");
    }
    let int_len = exponent as usize + 1;
    if digits.len() > int_len {
        format!("{}.{}", &digits[..int_len], &digits[int_len..])
    } else {
        format!("{digits}{}.0", "0".repeat(int_len - digits.len()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_repr_matches_python() {
        // Expected strings are what Python 3.11 prints for repr(x).
        let cases = [
            (220.18725, "220.18725"),
            (1564.9962500000001, "1564.9962500000001"),
            (0.1, "0.1"),
            (100.0, "100.0"),
            (-3.5, "-3.5"),
            (1e-4, "0.0001"),
            (1.5e-5, "1.5e-05"),
            (1e-5, "1e-05"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e+16"),
            (1.2345e20, "1.2345e+20"),
            (-2.5e-300, "-2.5e-300"),
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (9.313225746154785e-10, "9.313225746154785e-10"),
            (f64::NAN, "nan"),
            (f64::NEG_INFINITY, "-inf"),
        ];
        for (x, expected) in cases {
            assert_eq!(python_float_repr(x), expected, "{x:e}");
        }
    }
}
