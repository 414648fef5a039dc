//! The candump log parser on arbitrary text: never a panic, and every frame
//! line it accepts comes back unchanged through the writer (nine decimals,
//! so no time is truncated): parse(write(parse(line))) == parse(line).
#![no_main]

use ads_gateway::can::candump::{parse_log_line, LogLine, LogReader, LogWriter, TimePrecision};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The reader on the raw bytes (not UTF-8 lines included) ...
    let mut reader = LogReader::new(data);
    for item in reader.by_ref() {
        let _ = item;
    }
    let _ = (reader.malformed_count(), reader.reported_drops());
    // ... and each line through the parser and back through the writer.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for line in text.lines() {
        let Ok(LogLine::Frame(record)) = parse_log_line(line) else {
            continue;
        };
        let mut writer = LogWriter::with_precision(Vec::new(), TimePrecision::Nanos);
        if writer.write_record(&record).is_err() {
            // What a log cannot hold (a time before the epoch, ...) is
            // refused by the writer, not written wrong.
            continue;
        }
        let written = String::from_utf8(writer.into_inner()).expect("the writer writes UTF-8");
        match parse_log_line(&written) {
            Ok(LogLine::Frame(again)) => assert_eq!(again, record, "{line:?} -> {written:?}"),
            other => panic!("{line:?} was written as {written:?}, which parses as {other:?}"),
        }
    }
});
