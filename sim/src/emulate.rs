//! `ads-sim emulate`: the bench sensor emulator. Plays a run's sensor frames
//! (the very frames `generate` logs) onto a SocketCAN interface in real time,
//! or `speed` times faster, or as fast as the socket takes them.
//!
//! Schedule: frame i is due at start + (arrival_i − arrival_0)/speed, with
//! `start` one `Instant` taken before the first frame, so deadlines are
//! absolute and lateness never accumulates (no drift). The loop sleeps until
//! shortly before a deadline and yields for the rest, then sends; the
//! lateness of each send (send time − deadline) is recorded and reported as
//! jitter (median, p99, max). `ENOBUFS` (the interface's transmit queue is
//! full) and `EAGAIN` are answered by waiting briefly and retrying the same
//! frame: nothing is dropped, and the retries are counted.

use std::io;
use std::time::{Duration, Instant};

use ads_gateway::can::dbc::Database;
use ads_gateway::can::frame::CanFrame;

use crate::bus_schedule::BusFrame;
use crate::error::SimError;
use crate::sensor_stream::SensorStream;
use crate::simulation::Simulation;

/// Playback speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// Real time × factor (> 0).
    Factor(f64),
    /// No schedule: as fast as the socket accepts frames.
    Max,
}

impl std::str::FromStr for Speed {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.eq_ignore_ascii_case("max") {
            return Ok(Speed::Max);
        }
        match s.parse::<f64>() {
            Ok(f) if f.is_finite() && f > 0.0 => Ok(Speed::Factor(f)),
            _ => Err(format!("speed must be a number > 0 or \"max\" (got {s:?})")),
        }
    }
}

/// Where frames go: a SocketCAN socket, or anything else in tests.
pub trait FrameSink {
    /// Send one frame; `Err` with ENOBUFS/EAGAIN means "try again later".
    fn send(&mut self, frame: &CanFrame) -> io::Result<()>;
}

/// Lateness statistics of the sends (µs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Jitter {
    pub median_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// What a playback did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EmulateReport {
    pub frames_sent: u64,
    /// Sends retried after ENOBUFS / EAGAIN.
    pub retries: u64,
    /// Wall time of the playback (s).
    pub wall_s: f64,
    /// Bus time covered (s): last arrival − first arrival.
    pub bus_s: f64,
    /// None for `--speed max` (no schedule to be late against).
    pub jitter: Option<Jitter>,
}

impl EmulateReport {
    pub fn summary(&self) -> String {
        let jitter = match &self.jitter {
            Some(j) => format!(
                "send-time jitter (lateness): median {:.1} us, p99 {:.1} us, max {:.1} us",
                j.median_us, j.p99_us, j.max_us
            ),
            None => "no schedule (--speed max)".to_string(),
        };
        format!(
            "sent {} frames ({} retries after ENOBUFS/EAGAIN) covering {:.3} s of bus time in {:.3} s; {jitter}",
            self.frames_sent, self.retries, self.bus_s, self.wall_s
        )
    }
}

/// Percentile by nearest rank of sorted values.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Lateness statistics from raw samples (µs).
pub fn jitter_of(mut lateness_us: Vec<f64>) -> Jitter {
    lateness_us.sort_by(f64::total_cmp);
    Jitter {
        median_us: percentile(&lateness_us, 50.0),
        p99_us: percentile(&lateness_us, 99.0),
        max_us: lateness_us.last().copied().unwrap_or(0.0),
    }
}

fn is_retryable(e: &io::Error) -> bool {
    e.raw_os_error() == Some(libc::ENOBUFS) || e.kind() == io::ErrorKind::WouldBlock
}

/// Wait until `deadline`: sleep while far, then yield.
fn wait_until(deadline: Instant) {
    const SPIN: Duration = Duration::from_micros(150);
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        let left = deadline - now;
        if left > SPIN {
            std::thread::sleep(left - SPIN);
        } else {
            std::thread::yield_now();
        }
    }
}

/// Send `frames` to `sink` on the schedule of their arrival times.
pub fn play(
    frames: impl Iterator<Item = Result<BusFrame, SimError>>,
    sink: &mut impl FrameSink,
    speed: Speed,
    mut on_frame: impl FnMut(u64),
) -> Result<EmulateReport, SimError> {
    let mut sent = 0u64;
    let mut retries = 0u64;
    let mut lateness_us = Vec::new();
    let start = Instant::now();
    let mut first_arrival: Option<u64> = None;
    let mut last_arrival = 0u64;
    for item in frames {
        let bus_frame = item?;
        let first = *first_arrival.get_or_insert(bus_frame.arrival_us);
        last_arrival = bus_frame.arrival_us;
        let deadline = match speed {
            Speed::Factor(factor) => {
                let offset = (bus_frame.arrival_us - first) as f64 / factor;
                Some(start + Duration::from_secs_f64(offset * 1e-6))
            }
            Speed::Max => None,
        };
        if let Some(deadline) = deadline {
            wait_until(deadline);
        }
        let sent_at = loop {
            match sink.send(&bus_frame.frame) {
                Ok(()) => break Instant::now(),
                Err(e) if is_retryable(&e) => {
                    retries += 1;
                    std::thread::sleep(Duration::from_micros(200));
                }
                Err(e) => return Err(SimError::io(format!("sending frame {}", sent + 1), e)),
            }
        };
        if let Some(deadline) = deadline {
            lateness_us.push(sent_at.saturating_duration_since(deadline).as_secs_f64() * 1e6);
        }
        sent += 1;
        on_frame(sent);
    }
    Ok(EmulateReport {
        frames_sent: sent,
        retries,
        wall_s: start.elapsed().as_secs_f64(),
        bus_s: first_arrival.map_or(0.0, |f| (last_arrival - f) as f64 * 1e-6),
        jitter: matches!(speed, Speed::Factor(_)).then(|| jitter_of(lateness_us)),
    })
}

/// A SocketCAN raw socket as a sink (an FD-enabled socket, which also
/// writes classical frames on interfaces without FD).
#[derive(Debug)]
pub struct SocketSink {
    socket: socketcan::CanFdSocket,
}

impl SocketSink {
    /// Open `iface`; a missing interface is an error that names it.
    pub fn open(iface: &str) -> Result<Self, SimError> {
        use socketcan::Socket;
        let socket = socketcan::CanFdSocket::open(iface).map_err(|e| {
            SimError::io(
                format!("opening CAN interface {iface} (does it exist and is it up?)"),
                e,
            )
        })?;
        Ok(Self { socket })
    }
}

impl FrameSink for SocketSink {
    fn send(&mut self, frame: &CanFrame) -> io::Result<()> {
        use socketcan::Socket;
        let frame = ads_gateway::can::socketcan::convert::to_socketcan(frame)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e.to_string()))?;
        self.socket.write_frame(&frame)
    }
}

/// Frames generated ahead of the playback: ~4 minutes of bus time at the
/// default rates, so that computing frames never delays sending them.
pub const LOOKAHEAD_FRAMES: usize = 1 << 16;

/// A sink that only counts: `--dry-run`, to measure the host's scheduling
/// jitter without an interface.
#[derive(Debug, Default)]
pub struct NullSink {
    pub frames: u64,
}

impl FrameSink for NullSink {
    fn send(&mut self, _frame: &CanFrame) -> io::Result<()> {
        self.frames += 1;
        Ok(())
    }
}

/// `emulate`: play the run's sensor frames onto `sink`. The first
/// [`LOOKAHEAD_FRAMES`] are computed before the clock starts; a producer
/// thread keeps computing ahead of the playback through a bounded channel.
pub fn emulate(
    sim: &Simulation,
    sink: &mut impl FrameSink,
    speed: Speed,
    progress: bool,
) -> Result<EmulateReport, SimError> {
    let db = Database::builtin_ads();
    let mut stream = SensorStream::new(sim, &db)?;
    let head: Vec<Result<BusFrame, SimError>> = stream.by_ref().take(LOOKAHEAD_FRAMES).collect();
    let samples = sim.imu_sample_count();
    // ≈ 2 frames per sample + IMU_Time + star tracker: a progress estimate only.
    let bar = crate::generate::progress_bar(samples * 2, progress, "emulate");
    let (tx, rx) = std::sync::mpsc::sync_channel(LOOKAHEAD_FRAMES);
    let report = std::thread::scope(|scope| {
        scope.spawn(move || {
            for item in stream {
                if tx.send(item).is_err() {
                    break; // the playback stopped
                }
            }
        });
        play(head.into_iter().chain(rx), sink, speed, |n| {
            if n % 256 == 0 {
                bar.set_position(n.min(samples * 2));
            }
        })
    })?;
    bar.finish_and_clear();
    Ok(report)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ads_gateway::can::frame::CanId;

    struct Recorder {
        frames: Vec<(Instant, CanFrame)>,
        refuse_every: u64,
        calls: u64,
    }

    impl FrameSink for Recorder {
        fn send(&mut self, frame: &CanFrame) -> io::Result<()> {
            self.calls += 1;
            if self.refuse_every > 0 && self.calls.is_multiple_of(self.refuse_every) {
                return Err(io::Error::from_raw_os_error(libc::ENOBUFS));
            }
            self.frames.push((Instant::now(), *frame));
            Ok(())
        }
    }

    fn frames(n: u64, spacing_us: u64) -> Vec<Result<BusFrame, SimError>> {
        (0..n)
            .map(|i| {
                Ok(BusFrame {
                    arrival_us: 1_000_000 + i * spacing_us,
                    frame: CanFrame::classic(CanId::Standard(0x100), &[i as u8; 8]).unwrap(),
                })
            })
            .collect()
    }

    #[test]
    fn enobufs_is_retried_and_nothing_is_dropped() {
        let mut sink = Recorder {
            frames: Vec::new(),
            refuse_every: 3,
            calls: 0,
        };
        let report = play(frames(20, 10).into_iter(), &mut sink, Speed::Max, |_| {}).unwrap();
        assert_eq!(report.frames_sent, 20);
        assert!(report.retries >= 6);
        let data: Vec<u8> = sink.frames.iter().map(|(_, f)| f.data()[0]).collect();
        assert_eq!(data, (0..20).collect::<Vec<u8>>());
        assert!(report.jitter.is_none());
    }

    #[test]
    fn frames_are_sent_in_order_and_never_early() {
        let mut sink = Recorder {
            frames: Vec::new(),
            refuse_every: 0,
            calls: 0,
        };
        let start = Instant::now();
        // 30 frames 2 ms apart at speed 2: deadlines every 1 ms.
        let report = play(
            frames(30, 2000).into_iter(),
            &mut sink,
            Speed::Factor(2.0),
            |_| {},
        )
        .unwrap();
        assert_eq!(report.frames_sent, 30);
        for (i, (at, frame)) in sink.frames.iter().enumerate() {
            assert_eq!(frame.data()[0], i as u8);
            assert!(*at >= start + Duration::from_micros(1000 * i as u64));
        }
        let jitter = report.jitter.unwrap();
        assert!(jitter.median_us <= jitter.p99_us && jitter.p99_us <= jitter.max_us);
        assert!((report.bus_s - 0.058).abs() < 1e-9);
    }

    #[test]
    fn speed_parses_numbers_and_max() {
        assert_eq!("max".parse::<Speed>(), Ok(Speed::Max));
        assert_eq!("10".parse::<Speed>(), Ok(Speed::Factor(10.0)));
        assert!("0".parse::<Speed>().is_err());
        assert!("fast".parse::<Speed>().is_err());
    }

    #[test]
    fn percentiles_by_nearest_rank() {
        let j = jitter_of((1..=100).map(f64::from).collect());
        assert_eq!((j.median_us, j.p99_us, j.max_us), (50.0, 99.0, 100.0));
    }
}
