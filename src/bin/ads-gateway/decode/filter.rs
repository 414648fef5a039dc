//! `decode --id` / `--message`: which frames `decode` prints, as cantools
//! users select them: by CAN id (hex with `0x`, or decimal) or by message
//! name, each repeatable; a frame is kept when it matches any of them.

use ads_gateway::can::candump::LogRecord;
use ads_gateway::can::dbc::Database;

/// A CAN id given on the command line: `0x100`, `256`, `0x1234ABCD`.
pub fn parse_id(text: &str) -> Result<u32, String> {
    let parsed = match text.strip_prefix("0x").or_else(|| text.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(hex, 16),
        None => text.parse(),
    };
    match parsed {
        Ok(id) if id <= 0x1FFF_FFFF => Ok(id),
        Ok(_) => Err(format!("CAN id {text} is larger than 0x1FFFFFFF")),
        Err(_) => Err(format!("`{text}` is not a CAN id (0x100 or 256)")),
    }
}

#[derive(Debug, Default)]
pub struct FrameFilter {
    ids: Vec<u32>,
    messages: Vec<String>,
}

impl FrameFilter {
    /// Message names must exist in the database (a typo is an error, not an
    /// empty output).
    pub fn new(ids: &[u32], messages: &[String], database: &Database) -> anyhow::Result<Self> {
        if let Some(unknown) = messages
            .iter()
            .find(|m| database.message_by_name(m).is_none())
        {
            anyhow::bail!("--message {unknown}: no such message in the DBC");
        }
        Ok(Self {
            ids: ids.to_vec(),
            messages: messages.to_vec(),
        })
    }

    pub fn keeps(&self, record: &LogRecord, database: &Database) -> bool {
        if self.ids.is_empty() && self.messages.is_empty() {
            return true;
        }
        let id = record.frame.id();
        self.ids.contains(&id.raw())
            || (!self.messages.is_empty()
                && database
                    .message_by_id(id)
                    .is_some_and(|m| self.messages.contains(&m.name)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_hex_or_decimal_and_in_range() {
        assert_eq!(parse_id("0x100"), Ok(256));
        assert_eq!(parse_id("256"), Ok(256));
        assert_eq!(parse_id("0X1FFFFFFF"), Ok(0x1FFF_FFFF));
        assert!(parse_id("0x20000000").is_err());
        assert!(parse_id("abc").is_err());
    }
}
