//! A database of messages loaded from one or more DBC files through
//! `can-dbc`, with lookup by id and name and frame-level decode/encode.
//!
//! Loading validates what the codec relies on, so that decoding can never
//! index outside a payload: every signal lies inside its message, message
//! sizes are at most 64 bytes, ids fit their kind (11 or 29 bits), names are
//! unique, and (non-multiplexed) signals do not overlap.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use can_dbc::{
    AttributeDefinition, AttributeValue, AttributeValueType, Dbc, MessageId, MultiplexIndicator,
    NumericValue, SignalExtendedValueType,
};

use super::bits::{BitLayout, ByteOrder, MAX_PAYLOAD_BITS};
use super::error::{DbcError, DecodeError, EncodeError};
use super::message::{DecodedMessage, Message};
use super::signal::{MuxRole, Signal, SignalParts, ValueType};
use crate::can::frame::{CanFrame, CanId, MAX_FD_LEN};

/// The text of `dbc/ads.dbc`, compiled in.
pub const ADS_DBC: &str = include_str!("../../../dbc/ads.dbc");

/// Vector tools put signals that belong to no message into this pseudo
/// message; it is not a real frame.
const INDEPENDENT_SIGNALS_MESSAGE: &str = "VECTOR__INDEPENDENT_SIG_MSG";

/// One or more DBC files merged.
#[derive(Debug, Clone)]
pub struct Database {
    messages: Vec<Message>,
    by_id: HashMap<CanId, usize>,
    by_name: HashMap<String, usize>,
}

impl Database {
    /// Loads one DBC file (UTF-8, or Windows-1252 as Vector tools write it).
    pub fn from_file(path: &Path) -> Result<Database, DbcError> {
        let bytes = crate::capped_file::read_capped(path, crate::capped_file::DBC_FILE_CAP_BYTES)
            .map_err(|source| DbcError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let source_name = path.display().to_string();
        let text = match std::str::from_utf8(&bytes) {
            Ok(text) => std::borrow::Cow::Borrowed(text),
            Err(_) => can_dbc::decode_cp1252(&bytes).ok_or_else(|| DbcError::Parse {
                source_name: source_name.clone(),
                message: "the file is neither UTF-8 nor Windows-1252 text".to_string(),
            })?,
        };
        Self::parse(&text, &source_name)
    }

    /// Loads several DBC files into one database; an id or message name
    /// defined twice (in one file or across files) is an error.
    pub fn from_files(paths: &[PathBuf]) -> Result<Database, DbcError> {
        let mut database = Database::empty();
        for path in paths {
            database.merge(Self::from_file(path)?)?;
        }
        Ok(database)
    }

    /// Parses DBC text; `source` names it in error messages.
    pub fn parse(text: &str, source: &str) -> Result<Database, DbcError> {
        check_raw_message_ids(text, source)?;
        let dbc = Dbc::try_from(text).map_err(|e| DbcError::Parse {
            source_name: source.to_string(),
            message: e.to_string(),
        })?;
        if !dbc.extended_multiplex.is_empty() {
            return Err(DbcError::Unsupported {
                source_name: source.to_string(),
                what: "extended multiplexing (SG_MUL_VAL_)".to_string(),
            });
        }
        let mut database = Database::empty();
        for ast_message in &dbc.messages {
            if ast_message.name == INDEPENDENT_SIGNALS_MESSAGE {
                continue;
            }
            database.insert(convert_message(&dbc, ast_message, source)?)?;
        }
        Ok(database)
    }

    /// The built-in `dbc/ads.dbc` (embedded at compile time).
    ///
    /// # Panics
    /// Only if the embedded file is invalid, which the test suite rules out
    /// (`builtin_ads_loads` and `tests/dbc_ads.rs`).
    pub fn builtin_ads() -> Database {
        match Self::parse(ADS_DBC, "dbc/ads.dbc") {
            Ok(database) => database,
            Err(e) => panic!("the built-in dbc/ads.dbc does not load: {e}"),
        }
    }

    fn empty() -> Self {
        Self {
            messages: Vec::new(),
            by_id: HashMap::new(),
            by_name: HashMap::new(),
        }
    }

    /// Adds all messages of `other`, refusing duplicate ids and names.
    pub fn merge(&mut self, other: Database) -> Result<(), DbcError> {
        for message in other.messages {
            self.insert(message)?;
        }
        Ok(())
    }

    fn insert(&mut self, message: Message) -> Result<(), DbcError> {
        if let Some(&index) = self.by_id.get(&message.id) {
            let first = &self.messages[index];
            return Err(DbcError::DuplicateId {
                id: message.id.raw(),
                first: first.name.clone(),
                first_source: first.source.clone(),
                second: message.name,
                second_source: message.source,
            });
        }
        if let Some(&index) = self.by_name.get(&message.name) {
            return Err(DbcError::DuplicateMessageName {
                name: message.name,
                first_source: self.messages[index].source.clone(),
                second_source: message.source,
            });
        }
        let index = self.messages.len();
        self.by_id.insert(message.id, index);
        self.by_name.insert(message.name.clone(), index);
        self.messages.push(message);
        Ok(())
    }

    pub fn messages(&self) -> &[Message] {
        &self.messages
    }

    pub fn message_by_name(&self, name: &str) -> Option<&Message> {
        self.by_name.get(name).and_then(|&i| self.messages.get(i))
    }

    pub fn message_by_id(&self, id: CanId) -> Option<&Message> {
        self.by_id.get(&id).and_then(|&i| self.messages.get(i))
    }

    /// Decodes a data frame into its message's physical signal values.
    pub fn decode(&self, frame: &CanFrame) -> Result<DecodedMessage<'_>, DecodeError> {
        if !frame.is_data() {
            return Err(DecodeError::NotDataFrame { id: frame.id() });
        }
        let message = self
            .message_by_id(frame.id())
            .ok_or(DecodeError::UnknownId(frame.id()))?;
        let signals = message.decode(frame.data())?;
        Ok(DecodedMessage { message, signals })
    }

    /// Encodes physical values into a frame of the named message (see
    /// [`Message::encode`]).
    pub fn encode(&self, message: &str, values: &[(&str, f64)]) -> Result<CanFrame, EncodeError> {
        self.message_by_name(message)
            .ok_or_else(|| EncodeError::UnknownMessage(message.to_string()))?
            .encode(values)
    }
}

/// `can-dbc` silently truncates a standard id above 16 bits and masks an
/// extended one to 29 bits; check the numbers as written (as cantools'
/// strict mode does).
fn check_raw_message_ids(text: &str, source: &str) -> Result<(), DbcError> {
    const EXTENDED_FLAG: u64 = 1 << 31;
    for line in text.lines() {
        let mut words = line.split_whitespace();
        if words.next() != Some("BO_") {
            continue;
        }
        let (Some(number), Some(name)) = (words.next(), words.next()) else {
            continue; // let the parser report it
        };
        let name = name.trim_end_matches(':');
        let Ok(raw) = number.parse::<u64>() else {
            continue;
        };
        if name == INDEPENDENT_SIGNALS_MESSAGE {
            continue;
        }
        let reason = if raw & EXTENDED_FLAG == 0 && raw > 0x7FF {
            Some(format!(
                "id {raw} is above 0x7FF for a standard id (extended ids have bit 31 set in BO_)"
            ))
        } else if raw & EXTENDED_FLAG != 0 && (raw & !EXTENDED_FLAG) > 0x1FFF_FFFF {
            Some(format!("extended id {raw:#X} does not fit in 29 bits"))
        } else {
            None
        };
        if let Some(reason) = reason {
            return Err(DbcError::InvalidMessage {
                source_name: source.to_string(),
                name: name.to_string(),
                reason,
            });
        }
    }
    Ok(())
}

fn convert_message(dbc: &Dbc, ast: &can_dbc::Message, source: &str) -> Result<Message, DbcError> {
    let invalid = |reason: String| DbcError::InvalidMessage {
        source_name: source.to_string(),
        name: ast.name.clone(),
        reason,
    };
    let size = usize::try_from(ast.size)
        .ok()
        .filter(|&s| s <= MAX_FD_LEN)
        .ok_or_else(|| invalid(format!("size {} bytes is above 64", ast.size)))?;
    let id = match ast.id {
        MessageId::Standard(id) => CanId::Standard(id),
        MessageId::Extended(id) => CanId::Extended(id),
    };
    let mut signals = Vec::with_capacity(ast.signals.len());
    for ast_signal in &ast.signals {
        let signal = convert_signal(dbc, ast, ast_signal, source)?;
        if signal.bytes_needed() > size {
            return Err(DbcError::InvalidSignal {
                source_name: source.to_string(),
                message: ast.name.clone(),
                signal: signal.name.clone(),
                reason: format!(
                    "needs {} bytes but the message has {size}",
                    signal.bytes_needed()
                ),
            });
        }
        if signals.iter().any(|s: &Signal| s.name == signal.name) {
            return Err(invalid(format!("signal {} is defined twice", signal.name)));
        }
        signals.push(signal);
    }
    check_multiplexing(&signals).map_err(invalid)?;
    check_overlaps(&signals).map_err(invalid)?;
    Ok(Message {
        name: ast.name.clone(),
        id,
        size,
        is_fd: size > 8 || frame_format_is_fd(dbc, ast.id),
        signals,
        comment: dbc.message_comment(ast.id).map(str::to_string),
        transmitter: ast.transmitter.clone(),
        source: source.to_string(),
    })
}

fn convert_signal(
    dbc: &Dbc,
    message: &can_dbc::Message,
    ast: &can_dbc::Signal,
    source: &str,
) -> Result<Signal, DbcError> {
    let invalid = |reason: String| DbcError::InvalidSignal {
        source_name: source.to_string(),
        message: message.name.clone(),
        signal: ast.name.clone(),
        reason,
    };
    let byte_order = match ast.byte_order {
        can_dbc::ByteOrder::LittleEndian => ByteOrder::LittleEndian,
        can_dbc::ByteOrder::BigEndian => ByteOrder::BigEndian,
    };
    let layout = BitLayout::new(byte_order, ast.start_bit, ast.size).map_err(invalid)?;
    let value_type = match dbc.extended_value_type_for_signal(message.id, &ast.name) {
        Some(SignalExtendedValueType::IEEEfloat32Bit) => ValueType::Float32,
        Some(SignalExtendedValueType::IEEEdouble64bit) => ValueType::Float64,
        Some(SignalExtendedValueType::SignedOrUnsignedInteger) | None => match ast.value_type {
            can_dbc::ValueType::Signed => ValueType::Signed,
            can_dbc::ValueType::Unsigned => ValueType::Unsigned,
        },
    };
    let mux = match ast.multiplexer_indicator {
        MultiplexIndicator::Plain => MuxRole::Plain,
        MultiplexIndicator::Multiplexor => MuxRole::Multiplexor,
        MultiplexIndicator::MultiplexedSignal(value) => MuxRole::Multiplexed(value),
        MultiplexIndicator::MultiplexorAndMultiplexedSignal(_) => {
            return Err(DbcError::Unsupported {
                source_name: source.to_string(),
                what: format!(
                    "extended multiplexing (signal {}.{} is both multiplexed and a multiplexor)",
                    message.name, ast.name
                ),
            })
        }
    };
    let value_table = dbc
        .value_descriptions_for_signal(message.id, &ast.name)
        .map(|entries| {
            entries
                .iter()
                .map(|entry| (entry.id, entry.description.clone()))
                .collect()
        })
        .unwrap_or_default();
    Signal::from_parts(SignalParts {
        name: ast.name.clone(),
        layout,
        value_type,
        factor: ast.factor,
        offset: ast.offset,
        min: numeric_to_f64(ast.min),
        max: numeric_to_f64(ast.max),
        unit: ast.unit.clone(),
        comment: dbc
            .signal_comment(message.id, &ast.name)
            .map(str::to_string),
        receivers: ast.receivers.clone(),
        mux,
        value_table,
    })
    .map_err(invalid)
}

fn numeric_to_f64(value: NumericValue) -> f64 {
    match value {
        NumericValue::Uint(v) => v as f64,
        NumericValue::Int(v) => v as f64,
        NumericValue::Double(v) => v,
    }
}

/// At most one multiplexor; multiplexed signals need one.
fn check_multiplexing(signals: &[Signal]) -> Result<(), String> {
    let multiplexors = signals.iter().filter(|s| s.is_multiplexor()).count();
    let multiplexed = signals
        .iter()
        .any(|s| matches!(s.mux(), MuxRole::Multiplexed(_)));
    if multiplexors > 1 {
        return Err("more than one multiplexor (extended multiplexing is not supported)".into());
    }
    if multiplexed && multiplexors == 0 {
        return Err("multiplexed signals (mNN) without a multiplexor (M)".into());
    }
    Ok(())
}

/// Signals that can be present in the same frame must not share bits.
fn check_overlaps(signals: &[Signal]) -> Result<(), String> {
    for (i, a) in signals.iter().enumerate() {
        for b in &signals[i + 1..] {
            let can_coexist = match (a.mux(), b.mux()) {
                (MuxRole::Multiplexed(x), MuxRole::Multiplexed(y)) => x == y,
                _ => true,
            };
            if can_coexist && shares_bits(a.layout(), b.layout()) {
                return Err(format!("signals {} and {} overlap", a.name, b.name));
            }
        }
    }
    Ok(())
}

fn shares_bits(a: &BitLayout, b: &BitLayout) -> bool {
    let (set_a, set_b) = (a.occupancy(), b.occupancy());
    (0..MAX_PAYLOAD_BITS / 64).any(|w| set_a[w] & set_b[w] != 0)
}

/// Whether the `VFrameFormat` message attribute names a CAN FD format
/// (`StandardCAN_FD`, `ExtendedCAN_FD`).
fn frame_format_is_fd(dbc: &Dbc, id: MessageId) -> bool {
    const ATTRIBUTE: &str = "VFrameFormat";
    match dbc.resolved_message_attribute(id, ATTRIBUTE) {
        Some(AttributeValue::String(name)) => name.contains("FD"),
        Some(AttributeValue::Uint(index)) => enum_label_is_fd(dbc, ATTRIBUTE, *index),
        Some(AttributeValue::Int(index)) => {
            u64::try_from(*index).is_ok_and(|i| enum_label_is_fd(dbc, ATTRIBUTE, i))
        }
        Some(AttributeValue::Double(_)) | None => false,
    }
}

fn enum_label_is_fd(dbc: &Dbc, attribute: &str, index: u64) -> bool {
    dbc.attribute_definitions
        .iter()
        .any(|definition| match definition {
            AttributeDefinition::Message(name, AttributeValueType::Enum(labels))
                if name == attribute =>
            {
                usize::try_from(index)
                    .ok()
                    .and_then(|i| labels.get(i))
                    .is_some_and(|label| label.contains("FD"))
            }
            _ => false,
        })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const HEADER: &str = "VERSION \"\"\n\nNS_ :\n\tCM_\n\nBS_:\n\nBU_: A\n\n";

    #[test]
    fn builtin_ads_loads() {
        let database = Database::parse(ADS_DBC, "dbc/ads.dbc").unwrap();
        assert!(database.message_by_name("IMU_Increment_XY").is_some());
        let status = database.message_by_name("IMU_Increment_Z").unwrap();
        let imu_status = status.signal("IMU_Status").unwrap();
        assert_eq!(imu_status.value_name(2), Some("Saturated"));
    }

    #[test]
    fn frame_format_attribute_marks_fd_messages() {
        let text = format!(
            "{HEADER}BO_ 1 Classic: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n\n\
             BO_ 2 Fd: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n\n\
             BO_ 3 Big: 10 A\n SG_ X : 72|8@1+ (1,0) [0|0] \"\" A\n\n\
             BA_DEF_ BO_ \"VFrameFormat\" ENUM \"StandardCAN\",\"ExtendedCAN\",\"StandardCAN_FD\";\n\
             BA_DEF_DEF_ \"VFrameFormat\" \"StandardCAN\";\n\
             BA_ \"VFrameFormat\" BO_ 2 2;\n"
        );
        let database = Database::parse(&text, "fd.dbc").unwrap();
        let fd = |name: &str| database.message_by_name(name).unwrap().is_fd;
        assert!(!fd("Classic"));
        assert!(fd("Fd"));
        // Larger than 8 bytes is FD whatever the attribute says; a 10-byte
        // message goes out in the next FD length, 12.
        assert!(fd("Big"));
        let frame = database.encode("Big", &[("X", 5.0)]).unwrap();
        assert_eq!(frame.len(), 12);
        assert_eq!(frame.data()[9], 5);
    }

    #[test]
    fn vector_independent_signal_message_is_skipped() {
        let text = format!(
            "{HEADER}BO_ 3221225472 VECTOR__INDEPENDENT_SIG_MSG: 0 Vector__XXX\n \
             SG_ Orphan : 0|8@1+ (1,0) [0|0] \"\" Vector__XXX\n\n\
             BO_ 5 Real: 1 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n"
        );
        let database = Database::parse(&text, "vector.dbc").unwrap();
        assert_eq!(database.messages().len(), 1);
        assert_eq!(database.messages()[0].name, "Real");
    }

    #[test]
    fn extended_multiplexing_is_refused_clearly() {
        let text = format!(
            "{HEADER}BO_ 1 Ext: 8 A\n SG_ P M : 0|8@1+ (1,0) [0|0] \"\" A\n \
             SG_ Q m1M : 8|8@1+ (1,0) [0|0] \"\" A\n SG_ R m2 : 16|8@1+ (1,0) [0|0] \"\" A\n"
        );
        let err = Database::parse(&text, "ext.dbc").unwrap_err();
        assert!(matches!(err, DbcError::Unsupported { .. }), "{err}");
        let orphan = format!("{HEADER}BO_ 1 NoMux: 8 A\n SG_ Q m1 : 8|8@1+ (1,0) [0|0] \"\" A\n");
        assert!(matches!(
            Database::parse(&orphan, "orphan.dbc"),
            Err(DbcError::InvalidMessage { .. })
        ));
    }

    #[test]
    fn multiplexed_signals_of_different_pages_may_share_bits() {
        let text = format!(
            "{HEADER}BO_ 1 Pages: 8 A\n SG_ P M : 0|8@1+ (1,0) [0|0] \"\" A\n \
             SG_ Q m1 : 8|16@1+ (1,0) [0|0] \"\" A\n SG_ R m2 : 8|16@1+ (1,0) [0|0] \"\" A\n"
        );
        assert!(Database::parse(&text, "pages.dbc").is_ok());
        let clash = text.replace("R m2", "R m1");
        assert!(Database::parse(&clash, "clash.dbc").is_err());
    }

    #[test]
    fn extended_id_out_of_29_bits_is_refused() {
        let text =
            format!("{HEADER}BO_ 3758096384 TooBig: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n");
        assert!(matches!(
            Database::parse(&text, "big.dbc"),
            Err(DbcError::InvalidMessage { .. })
        ));
    }

    #[test]
    fn windows_1252_files_load() {
        let dir = std::env::temp_dir().join(format!("ads-dbc-cp1252-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cp1252.dbc");
        let mut bytes =
            format!("{HEADER}BO_ 1 Temp: 1 A\n SG_ T : 0|8@1+ (1,0) [0|0] \"").into_bytes();
        bytes.push(0xB0); // the degree sign in Windows-1252, invalid UTF-8
        bytes.extend_from_slice(b"C\" A\n");
        std::fs::write(&path, &bytes).unwrap();
        let database = Database::from_file(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(database.messages()[0].signals[0].unit, "\u{b0}C");
    }
}
