//! Property tests of the candump log format: whatever the writer writes the
//! reader reads back unchanged, and no input makes the reader panic.

#![allow(clippy::unwrap_used)]

use ads_gateway::can::candump::{
    parse_line, CandumpFrame, LogReader, LogRecord, LogWriter, TimePrecision,
};
use ads_gateway::can::frame::FD_LENGTHS;
use ads_gateway::{CanFrame, CanId, Timestamp};
use proptest::prelude::*;

fn can_id() -> impl Strategy<Value = CanId> {
    prop_oneof![
        (0u16..=0x7FF).prop_map(CanId::Standard),
        (0u32..=0x1FFF_FFFF).prop_map(CanId::Extended),
    ]
}

/// Every frame a candump log can hold. Error frames carry their class bits as
/// an extended id, which is how the reader returns them.
fn frame() -> impl Strategy<Value = CanFrame> {
    prop_oneof![
        (can_id(), prop::collection::vec(any::<u8>(), 0..=8))
            .prop_map(|(id, data)| CanFrame::classic(id, &data).unwrap()),
        (
            can_id(),
            prop::sample::select(FD_LENGTHS.to_vec()),
            0u8..=0xF,
            any::<[u8; 64]>()
        )
            .prop_map(|(id, len, flags, data)| CanFrame::fd(id, &data[..len], flags).unwrap()),
        (can_id(), 0u8..=8).prop_map(|(id, dlc)| CanFrame::remote(id, dlc).unwrap()),
        (
            0u32..=0x1FFF_FFFF,
            prop::collection::vec(any::<u8>(), 0..=8)
        )
            .prop_map(|(class, data)| CanFrame::error(CanId::Extended(class), &data).unwrap()),
    ]
}

fn record() -> impl Strategy<Value = LogRecord> {
    (
        0i64..=99_999_999_999,
        0u32..1_000_000_000,
        "[a-z][a-z0-9_.-]{0,14}",
        frame(),
    )
        .prop_map(|(secs, nanos, iface, frame)| LogRecord {
            time: Timestamp::new(secs, nanos),
            iface,
            frame,
        })
}

fn write_all(records: &[LogRecord], precision: TimePrecision) -> Vec<u8> {
    let mut writer = LogWriter::with_precision(Vec::new(), precision);
    for r in records {
        writer.write_record(r).unwrap();
    }
    writer.into_inner()
}

fn read_all(log: &[u8]) -> (Vec<LogRecord>, usize) {
    let mut reader = LogReader::new(log);
    let records = reader.by_ref().map(|r| r.unwrap()).collect();
    (records, reader.malformed_count())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn nine_decimals_round_trip_exactly(records in prop::collection::vec(record(), 0..40)) {
        let log = write_all(&records, TimePrecision::Nanos);
        let (read, malformed) = read_all(&log);
        prop_assert_eq!(malformed, 0);
        prop_assert_eq!(read, records);
    }

    #[test]
    fn six_decimals_round_trip_with_time_truncated_to_microseconds(
        records in prop::collection::vec(record(), 0..40)
    ) {
        let log = write_all(&records, TimePrecision::Micros);
        let (read, malformed) = read_all(&log);
        prop_assert_eq!(malformed, 0);
        let expected: Vec<LogRecord> = records
            .into_iter()
            .map(|mut r| {
                r.time.nanos -= r.time.nanos % 1000;
                r
            })
            .collect();
        prop_assert_eq!(read, expected);
    }

    #[test]
    fn arbitrary_strings_never_panic(line in any::<String>()) {
        let _ = parse_line(&line);
    }

    /// Strings close to the grammar reach the deeper branches of the parser.
    #[test]
    fn near_miss_lines_never_panic_and_parsed_ones_are_canonical(
        time in prop_oneof![
            4 => "\\([0-9]{1,12}\\.[0-9]{1,10}\\)",
            1 => "\\(?[0-9]{0,12}\\.?[0-9]{0,10}\\)?",
        ],
        iface in "[a-z0-9]{1,6}",
        id in prop_oneof![
            3 => "[0-7][0-9A-Fa-f]{2}",
            3 => "[0-3][0-9A-Fa-f]{7}",
            1 => "[0-9A-Fa-f]{2,9}",
        ],
        delimiter in prop_oneof![3 => "#", 2 => "##", 1 => "#{0,3}"],
        rest in prop_oneof![
            "([0-9A-Fa-f]{2}){0,9}",
            "[0-9A-Fa-f]([0-9A-Fa-f]{2}){0,33}",
            "[Rr][0-9]?(_[0-9A-F])?",
            "[0-9A-Fa-f.Rr_ ]{0,40}",
        ],
    ) {
        let line = format!("{time} {iface} {id}{delimiter}{rest}");
        if let Ok(Some(record)) = parse_line(&line) {
            // Whatever parses must survive a write/read cycle unchanged.
            let log = write_all(std::slice::from_ref(&record), TimePrecision::Nanos);
            let (read, _) = read_all(&log);
            prop_assert_eq!(read, vec![record.clone()]);
            // The frame text is canonical: re-parsing our own text gives the same frame.
            let text = format!("(0.0) x {}", CandumpFrame(&record.frame));
            prop_assert_eq!(parse_line(&text).unwrap().unwrap().frame, record.frame);
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic_and_every_line_is_accounted_for(
        bytes in prop::collection::vec(any::<u8>(), 0..4096)
    ) {
        let mut reader = LogReader::new(bytes.as_slice());
        let mut ok = 0;
        let mut bad = 0;
        for item in reader.by_ref() {
            match item {
                Ok(_) => ok += 1,
                Err(e) => {
                    prop_assert!(e.is_malformed());
                    prop_assert!(e.line >= 1 && e.line <= reader_line_bound(&bytes));
                    bad += 1;
                }
            }
        }
        prop_assert_eq!(ok, reader.record_count());
        prop_assert_eq!(bad, reader.malformed_count());
    }
}

/// Upper bound on the line numbers of a byte string.
fn reader_line_bound(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| b == b'\n').count() + 1
}

#[test]
fn good_lines_after_bad_ones_are_still_read() {
    let log = "(1.000000) vcan0 100#01\n\
               (oops) vcan0 100#01\n\
               (2.000000) vcan0 1000#01\n\
               (3.000000) vcan0 100#02\n";
    let mut reader = LogReader::new(log.as_bytes());
    let lines: Vec<Result<u8, usize>> = reader
        .by_ref()
        .map(|r| r.map(|rec| rec.frame.data()[0]).map_err(|e| e.line))
        .collect();
    assert_eq!(lines, vec![Ok(1), Err(2), Err(3), Ok(2)]);
    assert_eq!(reader.malformed_count(), 2);
}
