//! Cost of the whole estimator core per IMU sample (issue 4, item 6): 10 s of
//! sensor data (1280 IMU samples, 10 star-tracker measurements, 80 outputs)
//! fed into a warmed-up, converged estimator. Criterion reports the time per
//! element = per IMU sample, everything downstream included.
#![allow(clippy::unwrap_used, missing_docs)]

#[path = "../tests/estimator_support/mod.rs"]
mod estimator_support;

use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::Estimator;
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use estimator_support::*;
use std::hint::black_box;

fn bench_core(c: &mut Criterion) {
    let truth = Truth::slowly_turning();
    let sensors = Sensors::default();
    let all = events(&truth, &sensors, 130.0, 21);
    let split = all.partition_point(|(arrival, _)| *arrival < 120.0);
    let (warm_up, measured) = all.split_at(split);
    let mut warm = Estimator::new(EstimatorConfig::paper()).unwrap();
    for (_, event) in warm_up {
        feed(&mut warm, event);
        while warm.poll_output().is_some() {}
    }
    let imu_samples = measured
        .iter()
        .filter(|(_, e)| matches!(e, Event::Imu(_)))
        .count() as u64;

    let mut group = c.benchmark_group("estimator_core");
    group.throughput(Throughput::Elements(imu_samples));
    group.bench_function("per_imu_sample", |b| {
        b.iter_batched(
            || warm.clone(),
            |mut est| {
                for (_, event) in measured {
                    feed(&mut est, event);
                    while let Some(output) = est.poll_output() {
                        black_box(output);
                    }
                }
                est
            },
            BatchSize::SmallInput,
        )
    });
    group.finish();
}

criterion_group!(benches, bench_core);
criterion_main!(benches);
