//! No heap allocation per frame over the whole replay chain in steady state:
//! candump line parsed (`LogReader::next_record`) → sensor assembly →
//! estimator core → output encoder (`Pipeline::handle_frame`) → every frame
//! in and out written as a candump log line (`LogWriter::write_frame`), as
//! `ads-gateway replay` and the live gateway's bus log do.
//!
//! The input is 400 s of the paper scenario from the simulator, written as a
//! candump log in memory before counting starts. The chain is warmed up on
//! the first 250 s (initialised, converged, output filter full, calibration
//! pairs accumulating) and the last 150 s must not allocate at all.
//!
//! The counting allocator is `tests/counting_allocator/`.
#![allow(clippy::unwrap_used)]

mod counting_allocator;
use counting_allocator::{ALLOCATIONS, COUNTING};

use std::sync::atomic::Ordering;

use ads_gateway::can::candump::{LogReader, LogWriter};
use ads_gateway::can::dbc::Database;
use ads_gateway::can::frame::Timestamp;
use ads_gateway::gateway::config::GatewayConfig;
use ads_gateway::gateway::pipeline::{FrameOutcome, OutputFrame, Pipeline};
use ads_sim::scenario::ScenarioFile;
use ads_sim::sensor_stream::SensorStream;
use ads_sim::simulation::Simulation;

const DURATION_S: f64 = 400.0;
const WARM_UP_S: f64 = 250.0;

/// The paper scenario's sensor frames as a candump log, and the bus time (s
/// since the log's first frame) at which the warm-up ends.
fn sensor_log() -> (Vec<u8>, Timestamp) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sim/scenarios/paper.toml");
    let file = ScenarioFile::load(&path)
        .unwrap()
        .with_overrides(None, Some(DURATION_S))
        .unwrap();
    let sim = Simulation::new(file).unwrap();
    let db = Database::builtin_ads();
    let mut log = LogWriter::new(Vec::with_capacity(24 << 20));
    let mut first: Option<Timestamp> = None;
    for item in SensorStream::new(&sim, &db).unwrap() {
        let bus_frame = item.unwrap();
        first.get_or_insert(bus_frame.timestamp());
        log.write_frame(bus_frame.timestamp(), "vcan0", &bus_frame.frame)
            .unwrap();
    }
    let first = first.unwrap();
    let warm_up_end = Timestamp::new(first.secs + WARM_UP_S as i64, first.nanos);
    (log.into_inner(), warm_up_end)
}

#[derive(Debug, Default)]
struct ChainCounts {
    frames_in: u64,
    frames_out: u64,
    rejected: u64,
    allocations: u64,
}

#[test]
fn no_allocation_per_frame_from_log_line_to_log_line() {
    let (input, warm_up_end) = sensor_log();
    let resolved = GatewayConfig::load_or_default(None)
        .unwrap()
        .resolve()
        .unwrap();
    let mut pipeline = Pipeline::new(
        resolved.inputs,
        resolved.outputs,
        &resolved.config.estimator,
        None,
    )
    .unwrap();
    let mut reader = LogReader::new(input.as_slice());
    // The bus log goes to a sink: the file's own buffering is not the chain.
    let mut bus_log = LogWriter::new(std::io::sink());
    let mut outputs: Vec<OutputFrame> = Vec::with_capacity(64);

    let mut warm = ChainCounts::default();
    let mut measured = ChainCounts::default();
    // The counter works: one deliberate allocation is seen.
    COUNTING.store(true, Ordering::SeqCst);
    std::hint::black_box(vec![0u8; 16]);
    COUNTING.store(false, Ordering::SeqCst);
    assert_eq!(ALLOCATIONS.swap(0, Ordering::SeqCst), 1);

    while let Some(item) = reader.next_record() {
        let record = item.unwrap();
        let counts = if record.time < warm_up_end {
            &mut warm
        } else {
            COUNTING.store(true, Ordering::SeqCst);
            &mut measured
        };
        counts.frames_in += 1;
        bus_log
            .write_frame(record.time, record.iface, &record.frame)
            .unwrap();
        outputs.clear();
        let (outcome, _calibration) = pipeline.handle_frame(&record.frame, &mut outputs);
        if matches!(outcome, FrameOutcome::Rejected(_)) {
            counts.rejected += 1;
        }
        for o in &outputs {
            let t = Timestamp::from_micros((o.tov * 1e6).round() as i64);
            bus_log.write_frame(t, record.iface, &o.frame).unwrap();
            counts.frames_out += 1;
        }
    }
    COUNTING.store(false, Ordering::SeqCst);
    measured.allocations = ALLOCATIONS.load(Ordering::SeqCst);
    let c = pipeline.counters();
    println!(
        "warm-up: {warm:?}; measured: {measured:?}; outputs {}, calibrations accepted {}",
        c.outputs, c.calibrations_accepted
    );
    // 150 s of the paper scenario: 40,350 sensor frames in, 12,902 output
    // frames out, and the first calibration (accepted at ~353 s) inside it.
    assert!(measured.frames_in >= 40_000, "{measured:?}");
    assert!(measured.frames_out >= 10_000, "{measured:?}");
    assert_eq!(measured.rejected, 0, "{measured:?}");
    assert!(c.calibrations_accepted >= 1, "{measured:?}");
    assert_eq!(measured.allocations, 0, "{measured:?}");
}
