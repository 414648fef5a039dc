//! The live gateway's loop (`ads-gateway run`): sensor frames in from the
//! input interface, through the [`Gateway`], attitude frames out to the
//! output interface, until told to stop.
//!
//! Runtime: tokio's current-thread runtime. The pipeline is one sequential
//! state machine fed in bus order, so a single thread keeps the order (and so
//! the outputs) identical to replay's without locks or `Send` bounds, and
//! between frames it has nothing else to do. The one job that may block, file
//! I/O for the log, runs on its own OS thread ([`log_writer_thread`]), which
//! on a two-core machine leaves a core to each; so does saving an accepted
//! calibration to the state file ([`state_writer_thread`]), whose fsyncs
//! would otherwise hold back the outputs of the frame that brought it.
//!
//! One `select!` serves, in this order of priority: stop requests, the input
//! interface (frames, and reopening it when it is gone), reopening the output
//! interface when it is gone, and the transmit retry timer. Both interfaces
//! are supervised by the one policy of [`supervision`]; the estimator state
//! is kept throughout. A [`Control::ReopenLog`] request (SIGHUP) has the log
//! writer reopen the log file by name. On a stop request the frames the kernel already holds
//! are still handled (no new ones are waited for), the outputs still queued
//! get a last chance of [`SHUTDOWN_TX_LIMIT`], the log queue is closed and the
//! writer flushes and syncs the log; the calibration still waiting for the
//! state writer is saved.
//!
//! [`log_writer_thread`]: crate::daemon::log_writer_thread
//! [`state_writer_thread`]: crate::daemon::state_writer_thread
//! [`supervision`]: crate::daemon::supervision

use std::path::PathBuf;
use std::time::Duration;

use tracing::{info, warn};

use crate::can::socketcan::{BusError, BusSocket, DEFAULT_RCVBUF_BYTES};
use crate::daemon::control::{Control, ControlSource};
use crate::daemon::frame_io::{FrameSink, FrameSource};
use crate::daemon::gateway::{Gateway, RunStats};
use crate::daemon::log_queue::{LogQueue, LogQueueStats};
use crate::daemon::log_writer_thread::{LogWriterError, LogWriterThread, WriterSummary};
use crate::daemon::sd_notify;
use crate::daemon::state_writer_thread::{StateWriterError, StateWriterSummary, StateWriterThread};
use crate::daemon::supervision::{
    InterfaceStats, Supervised, SupervisionPolicy, Wake, SHUTDOWN_DRAIN_LIMIT,
};
use crate::gateway::pipeline::PipelineCounters;
use crate::gateway::sensors::AssemblyCounters;

/// At a stop request, outputs still queued for the bus are tried for at most
/// this long, then given up (and counted).
pub const SHUTDOWN_TX_LIMIT: Duration = Duration::from_secs(1);

/// What the loop needs besides the gateway.
#[derive(Debug, Clone)]
pub struct ServeSettings {
    pub input_iface: String,
    /// Set only when outputs go to another interface than the input one
    /// (else one socket reads and writes, and never reads back our frames).
    pub output_iface: Option<String>,
    /// candump log of every frame seen and sent.
    pub log_path: Option<PathBuf>,
    /// State file accepted calibrations are saved to (by their own thread).
    pub state_path: Option<PathBuf>,
    pub log_queue_capacity: usize,
    pub rcvbuf_bytes: usize,
    pub policy: SupervisionPolicy,
}

impl ServeSettings {
    pub fn new(input_iface: &str) -> Self {
        Self {
            input_iface: input_iface.to_owned(),
            output_iface: None,
            log_path: None,
            state_path: None,
            log_queue_capacity: 65_536,
            rcvbuf_bytes: DEFAULT_RCVBUF_BYTES,
            policy: SupervisionPolicy::default(),
        }
    }

    /// The name frames sent are logged under.
    pub fn output_name(&self) -> &str {
        self.output_iface.as_deref().unwrap_or(&self.input_iface)
    }
}

/// Why the loop could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// An interface could not be opened at start (not retried: a typo
    /// should not look like a quiet bus).
    #[error(transparent)]
    Open(#[from] BusError),
    #[error(transparent)]
    Log(#[from] LogWriterError),
    #[error(transparent)]
    StateWriter(#[from] StateWriterError),
}

/// The figures of the exit summary.
#[derive(Debug)]
pub struct Summary {
    pub run: RunStats,
    pub input: InterfaceStats,
    /// The output interface, when it is not the input one.
    pub output: Option<InterfaceStats>,
    pub queue: Option<LogQueueStats>,
    /// `Err`: the log could not be written completely.
    pub writer: Option<Result<WriterSummary, LogWriterError>>,
    /// The state-file writer (`Err`: it panicked), when there is a state
    /// file.
    pub state_writer: Option<Result<StateWriterSummary, StateWriterError>>,
    pub pipeline: PipelineCounters,
    pub assembly: AssemblyCounters,
}

/// Runs the gateway on real sockets until `control` says stop; `ready` is
/// called once the sockets are open and the log is created.
pub async fn serve(
    settings: &ServeSettings,
    gateway: Gateway,
    control: impl ControlSource,
    ready: impl FnOnce(&ServeSettings, &BusSocket),
) -> Result<Summary, ServeError> {
    let rcvbuf = settings.rcvbuf_bytes;
    let open = |iface: &str| BusSocket::open(iface, rcvbuf);
    run_with(settings, gateway, open, control, ready).await
}

/// The loop over any socket type; `open` opens one on an interface.
pub async fn run_with<S: FrameSource + FrameSink>(
    settings: &ServeSettings,
    mut gateway: Gateway,
    open: impl Fn(&str) -> Result<S, BusError>,
    mut control: impl ControlSource,
    ready: impl FnOnce(&ServeSettings, &S),
) -> Result<Summary, ServeError> {
    // The sockets before the log file, so that a wrong interface name
    // leaves no empty log behind.
    let mut input = Supervised::new(
        &settings.input_iface,
        open(&settings.input_iface)?,
        settings.policy.clone(),
    );
    let mut output = match &settings.output_iface {
        Some(iface) => Some(Supervised::new(
            iface,
            open(iface)?,
            settings.policy.clone(),
        )),
        None => None,
    };
    let writer = match &settings.log_path {
        Some(path) => {
            let (sink, thread) = LogWriterThread::spawn(
                path,
                settings.log_queue_capacity,
                settings.input_iface.clone(),
                settings.output_name().to_owned(),
            )?;
            gateway.attach_log(LogQueue::new(sink));
            info!("logging every frame seen and sent to {}", path.display());
            Some(thread)
        }
        None => None,
    };
    if let Some(path) = &settings.state_path {
        gateway.attach_state_writer(StateWriterThread::spawn(path)?);
    }
    if let Some(socket) = input.socket() {
        ready(settings, socket);
    }

    let mut open_input = |iface: &str| open(iface);
    let mut open_output = |iface: &str| open(iface);
    loop {
        let tx_due = gateway.transmit_due_at();
        let status_due = gateway.timeout_at();
        tokio::select! {
            biased;
            request = control.next() => match request {
                Control::Stop(who) => {
                    info!("{who}: stopping");
                    if let Err(e) = sd_notify::notify("STOPPING=1") {
                        warn!("cannot tell systemd we are stopping: {e}");
                    }
                    break;
                }
                Control::ReopenLog => gateway.reopen_log(),
            },
            wake = input.wait(&mut open_input) => {
                if let Wake::Frame { received, drops } = wake {
                    gateway.handle(received, drops);
                    transmit(&mut gateway, &mut input, output.as_mut()).await;
                }
            }
            () = reopen_when_due(output.as_mut(), &mut open_output) => {}
            () = sleep_until(tx_due) => {
                transmit(&mut gateway, &mut input, output.as_mut()).await;
            }
            // Status frames whatever the sensors do.
            () = sleep_until(status_due) => {
                gateway.handle_timeout();
                transmit(&mut gateway, &mut input, output.as_mut()).await;
            }
        }
    }

    for _ in 0..SHUTDOWN_DRAIN_LIMIT {
        let Some((received, drops)) = input.try_next() else {
            break;
        };
        gateway.handle(received, drops);
        transmit(&mut gateway, &mut input, output.as_mut()).await;
    }
    let give_up_at = tokio::time::Instant::now() + SHUTDOWN_TX_LIMIT;
    while gateway.pending() > 0 && tokio::time::Instant::now() < give_up_at {
        let due = gateway
            .transmit_due_at()
            .unwrap_or(give_up_at)
            .min(give_up_at);
        tokio::time::sleep_until(due).await;
        transmit(&mut gateway, &mut input, output.as_mut()).await;
    }
    gateway.abandon_pending();

    let queue = gateway.close_log().await;
    let state_writer = gateway.close_state_writer();
    Ok(Summary {
        run: gateway.stats(),
        input: input.stats(),
        output: output.map(|o| o.stats()),
        queue,
        writer: writer.map(LogWriterThread::join),
        state_writer,
        pipeline: *gateway.pipeline().counters(),
        assembly: *gateway.pipeline().assembler().counters(),
    })
}

/// Writes what the gateway has queued to the output interface (the input
/// one when they are the same), closing it for a reopen if it is gone.
async fn transmit<S: FrameSink>(
    gateway: &mut Gateway,
    input: &mut Supervised<S>,
    output: Option<&mut Supervised<S>>,
) {
    let slot = match output {
        Some(o) => o,
        None => input,
    };
    if let Some(e) = gateway.transmit(slot.socket()).await {
        slot.send_failed(&e);
    }
}

async fn reopen_when_due<S>(
    slot: Option<&mut Supervised<S>>,
    open: &mut impl FnMut(&str) -> Result<S, BusError>,
) {
    match slot {
        Some(slot) => slot.reopen_when_due(open).await,
        None => std::future::pending().await,
    }
}

async fn sleep_until(at: Option<tokio::time::Instant>) {
    match at {
        Some(at) => tokio::time::sleep_until(at).await,
        None => std::future::pending().await,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    //! The loop over fake sockets, fed the golden sensor log
    //! (tests/data/golden/sensors.log): what it sends must be what `replay`
    //! wrote for that log (tests/data/golden/outputs.log), whatever the bus
    //! does in between.
    use super::*;
    use crate::can::candump::LogReader;
    use crate::can::frame::CanFrame;
    use crate::can::socketcan::socket::{Received, TimeSource};
    use crate::daemon::frame_io::fake::{Bus, Scripted, Step, StopOn};
    use crate::gateway::config::GatewayConfig;
    use crate::gateway::pipeline::Pipeline;
    use std::path::Path;
    use std::rc::Rc;
    use std::sync::Arc;
    use tokio::sync::Notify;

    fn golden(name: &str) -> Vec<CanFrame> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/golden")
            .join(name);
        LogReader::open(&path)
            .unwrap()
            .map(|r| r.unwrap().frame)
            .collect()
    }

    fn sensor_steps() -> Vec<Step> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden/sensors.log");
        LogReader::open(&path)
            .unwrap()
            .map(|r| {
                let r = r.unwrap();
                Step::Frame(Received {
                    time: r.time,
                    time_source: TimeSource::Kernel,
                    frame: r.frame,
                    drop_counter: 0,
                })
            })
            .collect()
    }

    fn gateway() -> Gateway {
        let resolved = GatewayConfig::default().resolve().unwrap();
        let pipeline = Pipeline::new(
            resolved.inputs,
            resolved.outputs,
            &resolved.config.estimator,
            None,
        )
        .unwrap();
        Gateway::new(pipeline, 10.0)
    }

    fn settings(log: &Path, output_iface: Option<&str>) -> ServeSettings {
        ServeSettings {
            output_iface: output_iface.map(str::to_owned),
            log_path: Some(log.to_owned()),
            policy: SupervisionPolicy {
                reopen_backoff_min: Duration::from_millis(1),
                reopen_backoff_max: Duration::from_millis(4),
                ..SupervisionPolicy::default()
            },
            ..ServeSettings::new("vcan0")
        }
    }

    /// Runs the loop: the input plays `steps` (then stops the loop); outputs
    /// go to `bus` (through the input socket unless `output_iface`).
    async fn run(steps: Vec<Step>, bus: &Rc<Bus>, output_iface: Option<&str>) -> (Summary, usize) {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("gateway.log");
        let end = Arc::new(Notify::new());
        let mut input = Some(Scripted::new(steps, vec![], &end).paced());
        if output_iface.is_none() {
            input = input.map(|i| i.with_sink(bus.open().unwrap()));
        }
        // `open` is Fn: the input's one-time take goes through a cell.
        let input = std::cell::RefCell::new(input);
        let open = |iface: &str| -> Result<Scripted, BusError> {
            if iface == "vcan0" {
                Ok(input.borrow_mut().take().expect("the input is opened once"))
            } else {
                Ok(Scripted::new(vec![], vec![], &end).with_sink(bus.open()?))
            }
        };
        let summary = run_with(
            &settings(&log, output_iface),
            gateway(),
            open,
            StopOn(Arc::clone(&end)),
            |_, _| {},
        )
        .await
        .unwrap();
        let logged = LogReader::open(&log)
            .unwrap()
            .filter_map(Result::ok)
            .count();
        (summary, logged)
    }

    #[tokio::test(start_paused = true)]
    async fn the_live_loop_sends_what_replay_writes() {
        let bus = Bus::new();
        let inputs = golden("sensors.log").len();
        let (summary, logged) = run(sensor_steps(), &bus, None).await;
        assert_eq!(*bus.sent.borrow(), golden("outputs.log"));
        assert_eq!(summary.run.frames_received as usize, inputs);
        assert_eq!(summary.run.frames_not_sent, 0);
        assert_eq!(logged, inputs + bus.sent.borrow().len());
        assert!(summary.writer.unwrap().is_ok());
    }

    #[tokio::test(start_paused = true)]
    async fn a_full_transmit_queue_is_retried_and_loses_nothing() {
        let bus = Bus::new();
        bus.full_for.set(7);
        let (summary, _) = run(sensor_steps(), &bus, None).await;
        let sent = bus.sent.borrow();
        let expected = golden("outputs.log");
        assert_eq!(summary.run.frames_not_sent, 0, "{summary:?}");
        assert_eq!(sent.len(), expected.len());
        // The same frames in the same order, but for the status page that
        // reports the retries: it now counts them.
        let db = crate::can::dbc::Database::builtin_ads();
        let status = db.message_by_name("ADS_Status").unwrap().id;
        let others = |frames: &[CanFrame]| -> Vec<CanFrame> {
            frames
                .iter()
                .filter(|f| f.id() != status)
                .copied()
                .collect()
        };
        assert!(others(&sent) == others(&expected), "other frames or order");
        let reported_retries = sent
            .iter()
            .rev()
            .filter(|f| f.id() == status)
            .filter_map(|f| {
                let decoded = db.decode(f).unwrap();
                let signals = decoded.signals.iter();
                signals
                    .filter(|(s, _)| s.name == "ADS_TxRetries")
                    .map(|(_, v)| *v)
                    .next()
            })
            .next();
        assert_eq!(reported_retries, Some(7.0));
        assert_eq!(summary.pipeline.tx_retries, 7);
    }

    #[tokio::test(start_paused = true)]
    async fn a_bus_that_never_takes_a_frame_does_not_hold_up_reception() {
        let bus = Bus::new();
        bus.full_for.set(u32::MAX);
        let inputs = golden("sensors.log").len();
        let outputs = golden("outputs.log").len();
        let (summary, _) = run(sensor_steps(), &bus, None).await;
        assert!(bus.sent.borrow().is_empty());
        // Every frame was received and processed: the pipeline made every
        // output, and each one is counted as not sent.
        assert_eq!(summary.run.frames_received as usize, inputs);
        assert_eq!(summary.run.frames_not_sent as usize, outputs);
        assert!(summary.pipeline.tx_retries > 0);
    }

    #[tokio::test(start_paused = true)]
    async fn a_deleted_output_interface_is_reopened_when_it_is_back() {
        let bus = Bus::new();
        let mut steps = sensor_steps();
        let third = steps.len() / 3;
        let (deleted, created) = (Rc::clone(&bus), Rc::clone(&bus));
        steps.insert(2 * third, Step::Call(Box::new(move || created.create())));
        steps.insert(third, Step::Call(Box::new(move || deleted.delete())));
        let (summary, _) = run(steps, &bus, Some("vcan1")).await;
        let output = summary.output.unwrap();
        assert_eq!(output.lost, 1, "{output:?}");
        assert_eq!(output.reopened, 1, "{output:?}");
        // What was not sent while the interface was away is counted; the
        // rest went out, the last third after the reopen.
        let expected = golden("outputs.log");
        let sent = bus.sent.borrow();
        assert_eq!(
            sent.len() + summary.run.frames_not_sent as usize,
            expected.len()
        );
        assert_eq!(sent.last(), expected.last());
        assert!(sent.len() > expected.len() / 2, "{} sent", sent.len());
    }
}
