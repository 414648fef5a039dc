//! The live gateway's state-file writer: a plain OS thread that saves each
//! accepted calibration ([`state_file::save`]: a temporary file, fsync,
//! rename, fsync of the folder), so that those two fsyncs — tens to
//! hundreds of milliseconds on flash — never run on the thread that reads
//! the bus, steps the estimator and sends the attitude frames: there they
//! would hold back the outputs of the frame that brought the calibration,
//! and the default calibration filter accepts an estimate as often as
//! every second in the first minutes.
//!
//! One slot, newest wins: a calibration accepted while the previous one is
//! being written waits in the slot, and one accepted while another waits
//! there replaces it (counted): only the newest is worth keeping, and the
//! file on disk is always a whole one ([`state_file::save`] is atomic). At
//! [`StateWriterThread::finish`] the one waiting, if any, is written before
//! the thread ends.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

use tracing::{info, warn};

use crate::estimator::types::Calibration;
use crate::gateway::state_file;

/// What the writer did, returned when it is joined.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StateWriterSummary {
    /// Calibrations written to the state file.
    pub saved: u64,
    /// Saves that failed (each logged).
    pub failed: u64,
    /// Calibrations replaced in the slot by a newer one before they were
    /// written.
    pub superseded: u64,
}

/// Why the writer could not run.
#[derive(Debug, thiserror::Error)]
pub enum StateWriterError {
    #[error("cannot start the state writer thread: {0}")]
    Spawn(std::io::Error),
    #[error("the state writer thread panicked")]
    Panicked,
}

#[derive(Debug, Default)]
struct Slot {
    waiting: Option<Calibration>,
    closed: bool,
    superseded: u64,
}

#[derive(Debug, Default)]
struct Shared {
    slot: Mutex<Slot>,
    wake: Condvar,
}

impl Shared {
    /// The slot; a panic elsewhere while it was held leaves plain data.
    fn lock(&self) -> MutexGuard<'_, Slot> {
        self.slot.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The running writer thread and its slot.
#[derive(Debug)]
pub struct StateWriterThread {
    shared: Arc<Shared>,
    handle: JoinHandle<StateWriterSummary>,
}

impl StateWriterThread {
    /// Starts the writer of the state file at `path`.
    pub fn spawn(path: &Path) -> Result<StateWriterThread, StateWriterError> {
        let shared = Arc::new(Shared::default());
        let path: PathBuf = path.into();
        let handle = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name("state-writer".into())
                .spawn(move || write_until_closed(&shared, &path))
                .map_err(StateWriterError::Spawn)?
        };
        Ok(StateWriterThread { shared, handle })
    }

    /// Hands `calibration` to the writer without waiting; true when it
    /// replaced one not yet written.
    pub fn offer(&self, calibration: Calibration) -> bool {
        let replaced = {
            let mut slot = self.shared.lock();
            let replaced = slot.waiting.replace(calibration).is_some();
            if replaced {
                slot.superseded += 1;
            }
            replaced
        };
        self.shared.wake.notify_one();
        replaced
    }

    /// Writes the calibration still waiting, if any, and ends the thread.
    pub fn finish(self) -> Result<StateWriterSummary, StateWriterError> {
        self.shared.lock().closed = true;
        self.shared.wake.notify_one();
        self.handle.join().map_err(|_| StateWriterError::Panicked)
    }
}

fn write_until_closed(shared: &Shared, path: &Path) -> StateWriterSummary {
    let mut summary = StateWriterSummary::default();
    loop {
        let next = {
            let mut slot = shared.lock();
            while slot.waiting.is_none() && !slot.closed {
                slot = shared
                    .wake
                    .wait(slot)
                    .unwrap_or_else(PoisonError::into_inner);
            }
            summary.superseded = slot.superseded;
            slot.waiting.take()
        };
        let Some(calibration) = next else {
            return summary;
        };
        match state_file::save(path, &calibration) {
            Ok(()) => {
                summary.saved += 1;
                info!(
                    count = calibration.count,
                    accepted_at = calibration.accepted_at,
                    "calibration saved to {}",
                    path.display()
                );
            }
            Err(e) => {
                summary.failed += 1;
                warn!("calibration accepted but not saved: {e}");
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn calibration(count: u32) -> Calibration {
        Calibration {
            count,
            accepted_at: 100.0 + count as f64,
            ..Calibration::default()
        }
    }

    /// Every offer made before `finish` reaches the file or is superseded
    /// by a newer one, and the file holds the newest.
    #[test]
    fn the_newest_calibration_is_on_disk_after_finish() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.json");
        let writer = StateWriterThread::spawn(&path).unwrap();
        for count in 1..=50 {
            writer.offer(calibration(count));
        }
        let summary = writer.finish().unwrap();
        assert_eq!(summary.saved + summary.superseded, 50, "{summary:?}");
        assert!(summary.saved >= 1, "{summary:?}");
        assert_eq!(summary.failed, 0);
        assert_eq!(state_file::load(&path).unwrap().count, 50);
    }

    /// Finishing with nothing offered writes nothing.
    #[test]
    fn nothing_offered_nothing_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.json");
        let summary = StateWriterThread::spawn(&path).unwrap().finish().unwrap();
        assert_eq!(summary, StateWriterSummary::default());
        assert!(!path.exists());
    }

    /// A save that fails (the folder is gone) is counted, not fatal.
    #[test]
    fn a_failed_save_is_counted() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gone").join("state.json");
        let writer = StateWriterThread::spawn(&path).unwrap();
        writer.offer(calibration(1));
        let summary = writer.finish().unwrap();
        assert_eq!((summary.saved, summary.failed), (0, 1), "{summary:?}");
    }
}
