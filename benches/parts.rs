//! Cost of each part of the replay chain per element, on the paper
//! scenario's sensor frames from the simulator: candump line parse and write
//! (per line), DBC decode (per frame), sensor assembly (per frame), output
//! encoder (per output epoch) and the whole pipeline — assembly, core and
//! encoder — per frame in steady state. The core alone is benches/core.rs.
#![allow(clippy::unwrap_used, missing_docs)]

use std::hint::black_box;
use std::time::{Duration, Instant};

use ads_gateway::can::candump::{parse_log_line_ref, LogWriter};
use ads_gateway::can::dbc::Database;
use ads_gateway::can::frame::{CanFrame, Timestamp};
use ads_gateway::estimator::types::AttitudeOutput;
use ads_gateway::gateway::config::{GatewayConfig, ResolvedConfig};
use ads_gateway::gateway::output_encoder::OutputEncoder;
use ads_gateway::gateway::pipeline::{OutputFrame, Pipeline};
use ads_gateway::gateway::sensors::SensorAssembler;
use ads_sim::scenario::ScenarioFile;
use ads_sim::sensor_stream::SensorStream;
use ads_sim::simulation::Simulation;
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};

/// Seconds of the paper scenario used.
const DURATION_S: f64 = 400.0;
/// Frames before this bus time warm the pipeline up (initialised, converged).
const WARM_UP_S: f64 = 250.0;

struct Data {
    frames: Vec<(Timestamp, CanFrame)>,
    lines: Vec<String>,
    warm_up_frames: usize,
}

fn resolved() -> ResolvedConfig {
    GatewayConfig::load_or_default(None)
        .unwrap()
        .resolve()
        .unwrap()
}

fn pipeline() -> Pipeline {
    let r = resolved();
    Pipeline::new(r.inputs, r.outputs, &r.config.estimator, None).unwrap()
}

fn data() -> Data {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sim/scenarios/paper.toml");
    let file = ScenarioFile::load(&path)
        .unwrap()
        .with_overrides(None, Some(DURATION_S))
        .unwrap();
    let sim = Simulation::new(file).unwrap();
    let db = Database::builtin_ads();
    let frames: Vec<_> = SensorStream::new(&sim, &db)
        .unwrap()
        .map(|f| {
            let f = f.unwrap();
            (f.timestamp(), f.frame)
        })
        .collect();
    let lines = frames
        .iter()
        .map(|(t, f)| {
            let mut w = LogWriter::new(Vec::new());
            w.write_frame(*t, "vcan0", f).unwrap();
            String::from_utf8(w.into_inner()).unwrap()
        })
        .collect();
    let first = frames[0].0.secs;
    let warm_up_frames = frames.partition_point(|(t, _)| ((t.secs - first) as f64) < WARM_UP_S);
    Data {
        frames,
        lines,
        warm_up_frames,
    }
}

fn bench_candump(c: &mut Criterion, d: &Data) {
    let lines = &d.lines[..20_000];
    let mut group = c.benchmark_group("candump");
    group.throughput(Throughput::Elements(lines.len() as u64));
    group.bench_function("parse_line", |b| {
        b.iter(|| {
            for line in lines {
                black_box(parse_log_line_ref(line).unwrap());
            }
        })
    });
    let frames = &d.frames[..20_000];
    group.bench_function("write_line", |b| {
        let mut w = LogWriter::new(std::io::sink());
        b.iter(|| {
            for (t, f) in frames {
                w.write_frame(*t, "vcan0", f).unwrap();
            }
        })
    });
    group.finish();
}

fn bench_dbc_decode(c: &mut Criterion, d: &Data) {
    let db = Database::builtin_ads();
    let frames = &d.frames[..20_000];
    let mut group = c.benchmark_group("dbc");
    group.throughput(Throughput::Elements(frames.len() as u64));
    group.bench_function("decode_frame", |b| {
        b.iter(|| {
            for (_, f) in frames {
                let _ = black_box(db.decode(f));
            }
        })
    });
    group.finish();
}

fn bench_assembly(c: &mut Criterion, d: &Data) {
    let r = resolved();
    let fresh = SensorAssembler::new(r.inputs, r.config.estimator.imu_period());
    let frames = &d.frames[..20_000];
    let mut group = c.benchmark_group("assembly");
    group.throughput(Throughput::Elements(frames.len() as u64));
    group.bench_function("handle_frame", |b| {
        b.iter_batched(
            || fresh.clone(),
            |mut a| {
                for (_, f) in frames {
                    let _ = black_box(a.handle_frame(f));
                    while let Some(released) = a.poll_sample() {
                        let _ = black_box(released);
                    }
                }
                a
            },
            BatchSize::SmallInput,
        )
    });
    group.finish();
}

/// The attitude outputs of the estimator over the measured stretch.
fn estimator_outputs(d: &Data) -> Vec<AttitudeOutput> {
    let mut p = pipeline();
    let mut sink = Vec::with_capacity(64);
    for (_, f) in &d.frames[..d.warm_up_frames] {
        sink.clear();
        p.handle_frame(f, &mut sink);
    }
    let mut est = p.estimator().clone();
    let mut outputs = Vec::new();
    let r = resolved();
    let mut assembler = SensorAssembler::new(r.inputs, r.config.estimator.imu_period());
    for (_, f) in &d.frames[d.warm_up_frames..] {
        use ads_gateway::gateway::sensors::SensorEvent;
        let _ = assembler.handle_frame(f);
        while let Some(released) = assembler.poll_sample() {
            match released {
                Ok(SensorEvent::Imu(s)) => est.handle_imu(s),
                Ok(SensorEvent::Star(m)) => est.handle_star(m),
                Err(_) => {}
            }
        }
        while let Some(o) = est.poll_output() {
            outputs.push(o);
        }
    }
    outputs
}

fn bench_encoder(c: &mut Criterion, d: &Data) {
    let outputs = estimator_outputs(d);
    assert!(!outputs.is_empty());
    let mut encoder = OutputEncoder::new(resolved().outputs);
    let mut frames = Vec::with_capacity(32);
    let mut group = c.benchmark_group("encoder");
    group.throughput(Throughput::Elements(outputs.len() as u64));
    group.bench_function("encode_attitude", |b| {
        b.iter(|| {
            for o in &outputs {
                frames.clear();
                encoder.encode_attitude(o, &mut frames).unwrap();
                black_box(&frames);
            }
        })
    });
    group.finish();
}

/// The whole pipeline per frame in steady state: `iters` frames from the
/// measured stretch, a fresh warmed-up pipeline (untimed) whenever it runs out.
fn bench_pipeline(c: &mut Criterion, d: &Data) {
    let measured = &d.frames[d.warm_up_frames..];
    let warm = || {
        let mut p = pipeline();
        let mut sink = Vec::with_capacity(64);
        for (_, f) in &d.frames[..d.warm_up_frames] {
            sink.clear();
            p.handle_frame(f, &mut sink);
        }
        p
    };
    let mut group = c.benchmark_group("pipeline");
    group.throughput(Throughput::Elements(1));
    group.sample_size(20);
    group.bench_function("handle_frame", |b| {
        let mut p = warm();
        let mut cursor = 0usize;
        let mut out: Vec<OutputFrame> = Vec::with_capacity(64);
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut left = iters as usize;
            while left > 0 {
                if cursor == measured.len() {
                    p = warm();
                    cursor = 0;
                }
                let n = left.min(measured.len() - cursor);
                let start = Instant::now();
                for (_, f) in &measured[cursor..cursor + n] {
                    out.clear();
                    black_box(p.handle_frame(f, &mut out));
                }
                total += start.elapsed();
                cursor += n;
                left -= n;
            }
            total
        })
    });
    group.finish();
}

fn bench_parts(c: &mut Criterion) {
    let d = data();
    bench_candump(c, &d);
    bench_dbc_decode(c, &d);
    bench_assembly(c, &d);
    bench_encoder(c, &d);
    bench_pipeline(c, &d);
}

criterion_group!(benches, bench_parts);
criterion_main!(benches);
