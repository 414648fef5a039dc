//! The pipeline on faulty sensor streams: the golden sensor log
//! (tests/data/golden/sensors.log, 40 s of sim/scenarios/quick.toml, seed 7)
//! with faults injected frame by frame, replayed the way `ads-gateway
//! replay` does it (`handle_timeout` with each frame's receive time, then
//! `handle_frame`). Each test names the defect it guards against.
#![allow(clippy::unwrap_used)]

mod golden_log;

use ads_gateway::can::dbc::Database;
use ads_gateway::can::e2e;
use ads_gateway::can::frame::{CanFrame, CanId, TimedFrame, Timestamp};
use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::EstimatorStats;
use ads_gateway::gateway::config::GatewayConfig;
use ads_gateway::gateway::output_encoder::FaultFlags;
use ads_gateway::gateway::pipeline::{OutputFrame, Pipeline, PipelineCounters};
use ads_gateway::gateway::sensors::{AssemblyCounters, AssemblyEvent, RejectReason};
use ads_gateway::units::ARCSEC;
use golden_log::golden;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const IMU_XY: CanId = CanId::Standard(0x100);
const IMU_Z: CanId = CanId::Standard(0x101);
const IMU_TIME: CanId = CanId::Standard(0x102);
const ST_TIME: CanId = CanId::Standard(0x124);
const STATUS: CanId = CanId::Standard(0x20F);
const ATTITUDE_TIME: CanId = CanId::Standard(0x204);

/// Run-time of a frame: seconds since the log's first frame.
fn run_time(frames: &[TimedFrame], f: &TimedFrame) -> f64 {
    (f.time.as_micros() - frames[0].time.as_micros()) as f64 * 1e-6
}

struct Run {
    outputs: Vec<OutputFrame>,
    /// Receive time (s since the log's epoch) each status frame was sent at.
    status_sent_at: Vec<f64>,
    /// (vehicle time, status page, flags) of each status frame.
    status_pages: Vec<(f64, u8, Option<u16>)>,
    counters: PipelineCounters,
    assembly: AssemblyCounters,
    core: EstimatorStats,
}

impl Run {
    fn attitude_outputs(&self) -> u64 {
        self.counters.outputs
    }

    /// Vehicle times of the status groups (page 0 frames).
    fn status_times(&self) -> Vec<f64> {
        self.status_pages
            .iter()
            .filter(|(_, page, _)| *page == 0)
            .map(|(t, _, _)| *t)
            .collect()
    }

    /// The longest receive-time interval without a status group in
    /// [from, until] (s since the log's first frame).
    fn longest_status_silence(&self, from: f64, until: f64) -> f64 {
        let mut times = vec![from];
        times.extend(
            self.status_sent_at
                .iter()
                .zip(&self.status_pages)
                .filter(|(t, (_, page, _))| *page == 0 && (from..until).contains(*t))
                .map(|(t, _)| *t),
        );
        times.push(until);
        times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max)
    }

    fn flags(&self) -> Vec<(f64, u16)> {
        self.status_pages
            .iter()
            .filter_map(|(t, _, f)| f.map(|f| (*t, f)))
            .collect()
    }
}

fn replay(frames: &[TimedFrame]) -> Run {
    replay_with(frames, GatewayConfig::default())
}

/// [`replay`] with a configuration of one's own.
fn replay_with(frames: &[TimedFrame], config: GatewayConfig) -> Run {
    let resolved = config.resolve().unwrap();
    let db = resolved.database.clone();
    let mut pipeline = Pipeline::new(
        resolved.inputs,
        resolved.outputs,
        &resolved.config.estimator,
        None,
    )
    .unwrap()
    .with_supervision(&resolved.config.supervision);
    let mut outputs = Vec::new();
    let mut status_sent_at = Vec::new();
    let t0 = frames[0].time.as_micros();
    let mut note_sent = |outputs: &Vec<OutputFrame>, from: usize, at: Timestamp| {
        let at = (at.as_micros() - t0) as f64 * 1e-6;
        let new = outputs[from..].iter().filter(|o| o.frame.id() == STATUS);
        status_sent_at.extend(new.map(|_| at));
    };
    for f in frames {
        // As the live loop does: wake at each deadline, then take the frame.
        while let Some(deadline) = pipeline.poll_timeout().filter(|d| *d <= f.time) {
            let from = outputs.len();
            pipeline.handle_timeout(deadline, &mut outputs);
            note_sent(&outputs, from, deadline);
        }
        let from = outputs.len();
        pipeline.handle_timeout(f.time, &mut outputs);
        pipeline.handle_frame(&f.frame, &mut outputs);
        note_sent(&outputs, from, f.time);
    }
    let status_pages = outputs
        .iter()
        .filter(|o| o.frame.id() == STATUS)
        .map(|o| {
            let decoded = db.decode(&o.frame).unwrap();
            let page = decoded.get("ADS_StatusPage").unwrap() as u8;
            let flags = decoded.get("ADS_FaultFlags").map(|v| v as u16);
            (o.tov, page, flags)
        })
        .collect();
    Run {
        outputs,
        status_sent_at,
        status_pages,
        counters: *pipeline.counters(),
        assembly: *pipeline.assembler().counters(),
        core: *pipeline.estimator().stats(),
    }
}

/// The frame with some signals changed, re-sealed under its own counter
/// (a fault with a valid CRC).
fn with_signals(db: &Database, frame: &CanFrame, changes: &[(&str, f64)]) -> CanFrame {
    let message = db.message_by_id(frame.id()).unwrap();
    let mut data = [0u8; 8];
    data.copy_from_slice(frame.data());
    for (name, value) in changes {
        message
            .signal(name)
            .unwrap()
            .encode(*value, &mut data)
            .unwrap();
    }
    let crc = message.signal("E2E_CRC").unwrap();
    let counter_signal = message.signal("E2E_Counter").unwrap();
    let counter = counter_signal.decode_raw(&data).unwrap() as u8;
    e2e::try_seal(&mut data, message.id, crc, counter_signal, counter).unwrap();
    CanFrame::classic(frame.id(), &data).unwrap()
}

/// The frames with one signal of some messages shifted by `shift` (modulo
/// `modulus`, the wrap of the signal) from `from_s` of run time on.
fn shifted_after(
    frames: &[TimedFrame],
    from_s: f64,
    signals: &[(CanId, &str)],
    shift: i64,
    modulus: i64,
) -> Vec<TimedFrame> {
    let db = Database::builtin_ads();
    frames
        .iter()
        .map(|f| {
            let target = signals.iter().find(|(id, _)| *id == f.frame.id());
            match target {
                Some((_, name)) if run_time(frames, f) >= from_s => {
                    let value = signal(&db, &f.frame, name) as i64;
                    let moved = (value + shift).rem_euclid(modulus) as f64;
                    TimedFrame {
                        time: f.time,
                        frame: with_signals(&db, &f.frame, &[(name, moved)]),
                    }
                }
                _ => *f,
            }
        })
        .collect()
}

/// The largest difference of a quaternion component between the attitude
/// outputs of two runs with the same outputs, in arcsec (2·Δq).
fn worst_attitude_difference_arcsec(clean: &Run, run: &Run) -> f64 {
    let db = Database::builtin_ads();
    // (id, signal) of each quaternion component, by their DBC names.
    let parts: Vec<(CanId, String)> = ["W", "X", "Y", "Z"]
        .iter()
        .map(|c| {
            let message = db.message_by_name(&format!("ADS_Attitude_{c}")).unwrap();
            (message.id, format!("ADS_Quat{c}"))
        })
        .collect();
    let signal_of = |o: &OutputFrame| {
        parts
            .iter()
            .find(|(id, _)| *id == o.frame.id())
            .map(|p| p.1.as_str())
    };
    let component = |o: &&OutputFrame| signal_of(o).is_some();
    let mut worst: f64 = 0.0;
    for (a, b) in clean
        .outputs
        .iter()
        .filter(component)
        .zip(run.outputs.iter().filter(component))
    {
        let name = signal_of(a).unwrap();
        let d = (signal(&db, &a.frame, name) - signal(&db, &b.frame, name)).abs();
        worst = worst.max(2.0 * d / ARCSEC);
    }
    worst
}

fn signal(db: &Database, frame: &CanFrame, name: &str) -> f64 {
    db.decode(frame).unwrap().get(name).unwrap()
}

#[test]
fn a_clean_run_sends_its_status_with_the_outputs_once_a_second() {
    let frames = golden();
    let run = replay(&frames);
    assert_eq!(run.attitude_outputs(), 315);
    let times = run.status_times();
    assert_eq!(times.len(), 40);
    // Every status group rides on an output (has the tov of an attitude
    // group), none is sent by the timer.
    let output_times: Vec<f64> = run
        .outputs
        .iter()
        .filter(|o| o.frame.id() == ATTITUDE_TIME)
        .map(|o| o.tov)
        .collect();
    for t in &times {
        assert!(output_times.contains(t), "status at {t} without an output");
    }
    assert!(
        run.flags().iter().all(|(_, f)| *f == 0),
        "{:?}",
        run.flags()
    );
}

/// 10 % of IMU frames dropped gave 120 of 955 outputs on quick.toml seed 3:
/// every lost Z frame of a sample an IMU_Time referred to moved the time
/// reference 512 s back and restarted the chain; later, runs of more than 4
/// lost samples (the old bridge) still restarted it.
#[test]
fn ten_percent_of_imu_frames_lost_keeps_the_outputs_without_restarts() {
    let frames = golden();
    let clean_run = replay(&frames);
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let lossy: Vec<TimedFrame> = frames
        .iter()
        .filter(|f| ![IMU_XY, IMU_Z].contains(&f.frame.id()) || rng.random::<f64>() >= 0.10)
        .copied()
        .collect();
    let clean = clean_run.attitude_outputs();
    let run = replay(&lossy);
    assert_eq!(run.assembly.clock_steps(), 0);
    assert_eq!(run.core.imu_restarts, 0);
    // A lost frame leaves half a sample, used: achieved 929 halves, and 65
    // samples missing (both frames lost, or before the first IMU_Time).
    assert!(
        run.assembly.imu_half_samples >= 465,
        "{}",
        run.assembly.imu_half_samples
    );
    assert!(
        run.assembly.imu_samples_missing <= 130,
        "{}",
        run.assembly.imu_samples_missing
    );
    // Achieved: 315 of 315.
    assert!(
        run.attitude_outputs() * 100 >= clean * 99,
        "{} of {clean} outputs",
        run.attitude_outputs()
    );
    // The filled axes cost little: every output stays near the clean one.
    // today: 0.084″ at worst (`cargo test -p ads-gateway --test
    // pipeline_faults -- --nocapture`).
    let worst = worst_attitude_difference_arcsec(&clean_run, &run);
    println!("10 % of IMU frames lost: {worst:.4} arcsec from the clean outputs at worst");
    assert!(worst < 0.17, "{worst} arcsec from the clean outputs");
}

/// An IMU sample index 30,000 back (a sensor restart) was read as a
/// duplicate for the rest of the run: no outputs after it.
#[test]
fn an_imu_restart_is_counted_and_assembly_goes_on() {
    let frames = golden();
    let restarted = shifted_after(
        &frames,
        20.0,
        &[
            (IMU_Z, "IMU_SampleIndex"),
            (IMU_TIME, "IMU_Time_SampleIndex"),
        ],
        -30_000,
        1 << 16,
    );
    let run = replay(&restarted);
    assert_eq!(run.assembly.events.get(AssemblyEvent::ImuRestart), 1);
    assert_eq!(run.assembly.rejected(RejectReason::Duplicate), 0);
    // Samples go on being assembled after the restart: only the ones
    // before the next IMU_Time lack a time reference. Achieved: 16.
    let clean = replay(&frames);
    let lost = clean.assembly.imu_samples - run.assembly.imu_samples;
    assert!(lost <= 32, "{lost} samples lost");
    // Achieved: 310 of 315 outputs.
    assert!(
        run.attitude_outputs() >= 300,
        "{} outputs",
        run.attitude_outputs()
    );
    let last_status = run.status_times().last().copied().unwrap_or(0.0);
    assert!(last_status > 4250.0 + 38.0, "status ended at {last_status}");
}

/// The golden log with the vehicle clock (IMU_Time and ST_Time together)
/// stepped by `step_us` from 20 s of receive time on, the IMU's sample
/// index going on contiguously.
fn vehicle_clock_stepped(frames: &[TimedFrame], step_us: i64) -> Vec<TimedFrame> {
    shifted_after(
        frames,
        20.0,
        &[
            (IMU_TIME, "IMU_Time_TimeOfValidity"),
            (ST_TIME, "ST_TimeOfValidity"),
        ],
        step_us,
        1 << 32,
    )
}

/// (time stamp in the run − in the clean run) of each attitude group (the
/// ADS_Time frame), the runs having the same outputs.
fn stamp_shifts(clean: &Run, run: &Run) -> Vec<(f64, f64)> {
    let time_frame = |o: &&OutputFrame| o.frame.id() == ATTITUDE_TIME;
    clean
        .outputs
        .iter()
        .filter(time_frame)
        .zip(run.outputs.iter().filter(time_frame))
        .map(|(c, r)| (c.tov, r.tov - c.tov))
        .collect()
}

/// A vehicle clock step (60 s back, 100 s back, 60 s forward: the emulator
/// restarted) with the IMU's samples contiguous restarted the core, which
/// then waited for a star fix: on quick.toml 846 of 955 outputs. Earlier
/// still, a step back silenced outputs and status frames for good. Now the
/// step is counted, the core goes on on its own time base without a restart,
/// and the outputs are those of the clean run, stamped on the new clock from
/// the step on.
#[test]
#[allow(clippy::float_cmp)] // bit-identical outputs
fn a_vehicle_clock_step_with_contiguous_imu_samples_never_restarts_the_core() {
    let frames = golden();
    let clean = replay(&frames);
    let step_at_vehicle_s = frames
        .iter()
        .find(|f| f.frame.id() == IMU_TIME && run_time(&frames, f) >= 20.0)
        .map(|f| {
            signal(
                &Database::builtin_ads(),
                &f.frame,
                "IMU_Time_TimeOfValidity",
            ) * 1e-6
        })
        .unwrap();
    for step_us in [-60_000_000i64, -100_000_000, 60_000_000] {
        let step_s = step_us as f64 * 1e-6;
        let run = replay(&vehicle_clock_stepped(&frames, step_us));
        let event = if step_us < 0 {
            AssemblyEvent::ClockStepBack
        } else {
            AssemblyEvent::ClockStepForward
        };
        assert_eq!(run.assembly.events.get(event), 1, "step {step_s} s");
        // The vehicle's step moved the star tracker too: not one of its own.
        assert_eq!(run.assembly.events.get(AssemblyEvent::StarClockStep), 0);
        assert_eq!(
            run.core.imu_restarts, 0,
            "step {step_s} s restarted the core"
        );
        assert_eq!(run.core.clock_steps, 0, "the core's time base moved");
        assert_eq!(run.attitude_outputs(), clean.attitude_outputs());
        // No star measurement was ambiguous (the step is far beyond the
        // tolerance and the IMU never silent), none refused.
        assert_eq!(
            run.assembly.rejected_total(),
            clean.assembly.rejected_total()
        );
        assert_eq!(run.core.star_fused, clean.core.star_fused);
        // The same estimates, to the last bit the bus carries (achieved:
        // 0″ on all three steps).
        let worst = worst_attitude_difference_arcsec(&clean, &run);
        assert!(worst == 0.0, "step {step_s} s: {worst} arcsec from clean");
        // Stamped on the old clock up to the step's instant, on the new one
        // from then on.
        let shifts = stamp_shifts(&clean, &run);
        let first_new = shifts
            .iter()
            .position(|(_, d)| (d - step_s).abs() < 1e-6)
            .unwrap();
        assert!(shifts[..first_new].iter().all(|(_, d)| d.abs() < 1e-6));
        assert!(shifts[first_new..]
            .iter()
            .all(|(_, d)| (d - step_s).abs() < 1e-6));
        let switched_at = shifts[first_new].0;
        assert!(
            (switched_at - step_at_vehicle_s).abs() <= 0.125 + 1e-6,
            "new clock from {switched_at} s, the step at {step_at_vehicle_s} s"
        );
        // Status frames each second after the step, the step flagged once.
        let after: Vec<f64> = run
            .status_times()
            .into_iter()
            .filter(|t| (t - step_s) > step_at_vehicle_s)
            .collect();
        assert!(
            after.len() >= 18,
            "{} status groups after the step",
            after.len()
        );
        let flagged = run
            .flags()
            .iter()
            .filter(|(_, f)| f & FaultFlags::CLOCK_STEP != 0)
            .count();
        assert_eq!(flagged, 1);
    }
}

/// A vehicle clock step while the IMU is silent (all its frames lost for
/// 0.5 s, the step back 60 s in the middle): its sample index counted the
/// silence, so the step is still measured and absorbed; the core restarts
/// its chain for the gap (longer than it bridges) but its time base does not
/// go back, and the estimate re-initialised from the next star fix is
/// stamped on the new clock.
#[test]
fn a_vehicle_clock_step_during_an_imu_silence_is_measured_by_the_sample_count() {
    let frames = golden();
    let silent = |frames: &[TimedFrame]| -> Vec<TimedFrame> {
        frames
            .iter()
            .filter(|f| {
                let t = run_time(frames, f);
                ![IMU_XY, IMU_Z, IMU_TIME].contains(&f.frame.id()) || !(19.75..20.25).contains(&t)
            })
            .copied()
            .collect()
    };
    let gap_only = replay(&silent(&frames));
    let run = replay(&silent(&vehicle_clock_stepped(&frames, -60_000_000)));
    assert_eq!(run.assembly.events.get(AssemblyEvent::ClockStepBack), 1);
    assert_eq!(run.core.clock_steps, 0, "the core's time base went back");
    // The restart the gap alone causes, no more.
    assert_eq!(run.core.imu_restarts, gap_only.core.imu_restarts);
    assert_eq!(run.attitude_outputs(), gap_only.attitude_outputs());
    let shifts = stamp_shifts(&gap_only, &run);
    let last = shifts.last().unwrap();
    assert!((last.1 + 60.0).abs() < 1e-6, "{last:?}");
}

/// The golden log replayed clean and with the star tracker's clock alone
/// moved by `shift_us` from 20 s on, with `estimator`; prints the fusion
/// figures.
fn star_clock_stepped(shift_us: i64, estimator: EstimatorConfig) -> (Run, Run) {
    let frames = golden();
    let config = GatewayConfig {
        estimator,
        ..GatewayConfig::default()
    };
    let clean = replay_with(&frames, config.clone());
    let stepped = shifted_after(
        &frames,
        20.0,
        &[(ST_TIME, "ST_TimeOfValidity")],
        shift_us,
        1 << 32,
    );
    let kind = config.estimator.kind;
    let run = replay_with(&stepped, config);
    println!(
        "star clock {shift_us:+} us ({:?}): fused {} (clean {}), gate rejections {} (clean {}), \
         re-initialisations {} (clean {})",
        kind,
        run.core.star_fused,
        clean.core.star_fused,
        run.core.star_rejected_innovation,
        clean.core.star_rejected_innovation,
        run.core.star_reinitialisations,
        clean.core.star_reinitialisations,
    );
    (clean, run)
}

/// The star tracker's clock alone steps back by 60 s (its rolling counter
/// restarting too): today's core would refuse every later measurement as
/// stale. The assembler sees the step against the tracker's cadence, counts
/// it once and takes it off the later times, so the fusions go on.
#[test]
fn a_star_tracker_clock_step_is_resynced_and_counted() {
    let (clean, run) = star_clock_stepped(-60_000_000, EstimatorConfig::paper());
    assert_eq!(run.assembly.events.get(AssemblyEvent::StarClockStep), 1);
    assert_eq!(run.assembly.clock_steps(), 1);
    assert_eq!(run.core.clock_steps, 0, "the IMU's time base did not move");
    // Achieved: 37 fusions of 39 clean (the 2 just after the step, when the
    // resync rests on 1-2 measurements of ±2 ms cadence jitter, fail the
    // gate; then it averages 8). As many outputs as the clean run.
    assert!(run.core.star_fused + 4 >= clean.core.star_fused);
    assert_eq!(run.attitude_outputs(), clean.attitude_outputs());
}

/// The star tracker's clock alone steps forward by 0.5 s (less than
/// `star_tracker.max_age_s`, so the core alone would fuse the measurements
/// half a second off): resynced the same way.
#[test]
fn a_small_star_tracker_clock_step_is_resynced_too() {
    let (clean, run) = star_clock_stepped(500_000, EstimatorConfig::paper());
    assert_eq!(run.assembly.events.get(AssemblyEvent::StarClockStep), 1);
    // Achieved: 2 more gate rejections than clean, 37 of 39 fused.
    assert!(run.core.star_rejected_innovation <= clean.core.star_rejected_innovation + 4);
    assert!(run.core.star_fused + 4 >= clean.core.star_fused);
}

/// One 100″ IMU spike with a valid CRC cost 4.6–6″ of attitude error for
/// 300 s: it is refused by the change-of-rate limit and bridged.
#[test]
fn an_imu_spike_is_refused_and_bridged() {
    let frames = golden();
    let db = Database::builtin_ads();
    let spike_at = frames
        .iter()
        .position(|f| f.frame.id() == IMU_XY && run_time(&frames, f) > 15.0)
        .unwrap();
    let mut spiked = frames.clone();
    let x = signal(&db, &frames[spike_at].frame, "DeltaAngleX");
    spiked[spike_at].frame =
        with_signals(&db, &frames[spike_at].frame, &[("DeltaAngleX", x + 100.0)]);
    let clean = replay(&frames);
    let run = replay(&spiked);
    assert_eq!(run.assembly.rejected(RejectReason::Implausible), 1);
    assert_eq!(run.attitude_outputs(), clean.attitude_outputs());
    // The attitude outputs after the spike stay on the clean ones.
    let worst = worst_attitude_difference_arcsec(&clean, &run);
    println!("IMU spike: {worst:.6} arcsec from the clean outputs at worst");
    // today: 0.0038″ (the bridge extrapolates one sample) (`cargo test -p
    // ads-gateway --test pipeline_faults -- --nocapture`).
    assert!(
        worst < 0.008,
        "attitude differs by {worst} arcsec after the spike"
    );
}

/// A 5-s IMU gap gave no status frames at all while the IMU was silent: the
/// status only left with attitude outputs.
#[test]
fn the_status_keeps_its_rate_through_an_imu_gap_and_flags_the_loss() {
    let frames = golden();
    let gapped: Vec<TimedFrame> = frames
        .iter()
        .filter(|f| {
            let t = run_time(&frames, f);
            ![IMU_XY, IMU_Z, IMU_TIME].contains(&f.frame.id()) || !(20.0..25.0).contains(&t)
        })
        .copied()
        .collect();
    let run = replay(&gapped);
    // Achieved: 1.05 s at most (1 s + the grace before the timer takes
    // over), on the pipeline's receive-time base.
    let silence = run.longest_status_silence(2.0, 39.0);
    assert!(silence <= 1.05 + 1e-6, "{silence} s without a status frame");
    let lost = run
        .flags()
        .iter()
        .filter(|(_, f)| f & FaultFlags::IMU_LOST != 0)
        .count();
    assert!(lost >= 4, "IMU lost flagged in {lost} status groups");
}

/// IMU frames shuffled in windows of 8 gave no status frames at all, then
/// (XY and Z frames paired in bus order, no reorder buffer) lost a third of
/// the samples: the status still comes every second, and the reorder
/// buffer puts the samples back in order, none lost.
#[test]
fn imu_frames_shuffled_in_windows_of_8_lose_no_sample() {
    let frames = golden();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let imu: Vec<usize> = (0..frames.len())
        .filter(|&i| [IMU_XY, IMU_Z].contains(&frames[i].frame.id()))
        .collect();
    let mut shuffled = frames.clone();
    for window in imu.chunks(8) {
        // The frames at these places change order; receive times stay put.
        let mut order: Vec<usize> = window.to_vec();
        for i in (1..order.len()).rev() {
            let j = rng.random_range(0..=i);
            order.swap(i, j);
        }
        for (&place, &from) in window.iter().zip(&order) {
            shuffled[place].frame = frames[from].frame;
        }
    }
    let clean = replay(&frames);
    let run = replay(&shuffled);
    // Achieved: 1.0 s.
    let silence = run.longest_status_silence(2.0, 39.0);
    assert!(silence <= 1.5 + 1e-6, "{silence} s without a status frame");
    // Achieved: every sample and output of the clean run, nothing rejected.
    assert_eq!(run.assembly.imu_samples, clean.assembly.imu_samples);
    assert_eq!(run.assembly.imu_samples_missing, 0);
    assert_eq!(
        run.assembly.rejected_total(),
        clean.assembly.rejected_total()
    );
    assert_eq!(run.attitude_outputs(), clean.attitude_outputs());
    assert_eq!(run.core.imu_restarts, 0);
}

/// No sensor at all: the status still goes at 1 Hz from the timer.
#[test]
fn without_sensors_the_status_goes_at_one_hertz_from_the_timer() {
    let resolved = GatewayConfig::default().resolve().unwrap();
    let mut pipeline = Pipeline::new(
        resolved.inputs,
        resolved.outputs,
        &resolved.config.estimator,
        None,
    )
    .unwrap();
    let mut out = Vec::new();
    let start = Timestamp::new(1_000, 0);
    assert_eq!(pipeline.poll_timeout(), None);
    pipeline.handle_timeout(start, &mut out);
    assert_eq!(
        pipeline.poll_timeout(),
        Some(Timestamp::new(1_001, 50_000_000))
    );
    // One call 10 s later sends every overdue status, each at its deadline.
    pipeline.handle_timeout(Timestamp::new(1_010, 0), &mut out);
    let groups: Vec<f64> = out
        .iter()
        .filter(|o| o.frame.id() == STATUS)
        // Eight pages per status.
        .step_by(8)
        .map(|o| o.tov)
        .collect();
    assert_eq!(
        groups,
        [1001.05, 1002.05, 1003.05, 1004.05, 1005.05, 1006.05, 1007.05, 1008.05, 1009.05]
    );
    assert_eq!(
        pipeline.poll_timeout(),
        Some(Timestamp::new(1_010, 50_000_000))
    );
    let report = pipeline.status_report();
    assert!(report
        .fault_flags
        .contains(FaultFlags::IMU_LOST | FaultFlags::NO_OUTPUT));
}

/// Both star-tracker clock steps with the default estimator, the MEKF: the
/// same resync, but its χ² gate (no 3″ floor, unlike the observer's) refuses
/// more of the first fixes after it, whose times are still off by the
/// cadence jitter the resync rests on (a few ms at the slew's rate are
/// arcseconds). It refuses them rather than fusing them late, and is never
/// re-initialised.
#[test]
fn star_tracker_clock_steps_with_the_default_mekf() {
    for shift_us in [-60_000_000, 500_000] {
        let (clean, run) = star_clock_stepped(shift_us, EstimatorConfig::default());
        assert_eq!(run.assembly.events.get(AssemblyEvent::StarClockStep), 1);
        // Achieved, both steps: 33 of 39 fused, 6 gate rejections (clean 0),
        // 0 re-initialisations.
        assert!(run.core.star_fused + 10 >= clean.core.star_fused);
        assert!(run.core.star_rejected_innovation <= clean.core.star_rejected_innovation + 10);
        assert_eq!(run.core.star_reinitialisations, 0);
        assert_eq!(run.attitude_outputs(), clean.attitude_outputs());
    }
}
