//! The candump log file of `log` and `run`, reopened by name on request
//! (SIGHUP, the logrotate convention): after `mv bus.log bus.log.1; kill -HUP`
//! the old file is flushed, synced and closed, and writing goes on in a new
//! `bus.log`. A reopen that fails is reported and writing goes on in the old
//! file: losing the log is worse than writing to a renamed one.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::Path;

use tracing::{info, warn};

use crate::can::candump::LogWriter;
use crate::can::logformat::asc_writer::CandumpToAsc;

/// Bytes of log buffered before a write to the file.
pub const WRITE_BUFFER_BYTES: usize = 1 << 16;

/// Creates (or truncates) the log at start.
pub fn create(path: &Path) -> io::Result<BufWriter<File>> {
    Ok(BufWriter::with_capacity(
        WRITE_BUFFER_BYTES,
        File::create(path)?,
    ))
}

/// Flushes and syncs the current file and goes on in a file opened anew at
/// `path` (appended to if something already created it there).
pub fn reopen(path: &Path, writer: &mut LogWriter<BufWriter<File>>) {
    let reopened = (|| {
        writer.flush()?;
        writer.get_ref().get_ref().sync_all()?;
        let file = OpenOptions::new().create(true).append(true).open(path)?;
        *writer.get_mut() = BufWriter::with_capacity(WRITE_BUFFER_BYTES, file);
        io::Result::Ok(())
    })();
    report_reopen(path, reopened);
}

/// [`reopen`] for an ASC log: the current file gets its footer, is synced
/// and closed; a new file opened anew at `path` gets its own header.
pub fn reopen_asc(path: &Path, writer: &mut LogWriter<CandumpToAsc<BufWriter<File>>>) {
    let reopened = (|| {
        writer.flush()?;
        let file = OpenOptions::new().create(true).append(true).open(path)?;
        let fresh = CandumpToAsc::new(BufWriter::with_capacity(WRITE_BUFFER_BYTES, file));
        let mut old = std::mem::replace(writer.get_mut(), fresh).finish()?;
        old.flush()?;
        old.get_ref().sync_all()
    })();
    report_reopen(path, reopened);
}

fn report_reopen(path: &Path, reopened: io::Result<()>) {
    match reopened {
        Ok(()) => info!("log reopened: {}", path.display()),
        Err(e) => warn!(
            "cannot reopen the log {}: {e}; writing on to the old file",
            path.display()
        ),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::frame::{CanFrame, CanId, Timestamp};

    #[test]
    fn after_a_rename_and_a_reopen_writing_goes_on_in_a_new_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bus.log");
        let mut writer = LogWriter::new(create(&path).unwrap());
        let frame = |n: u8| CanFrame::classic(CanId::Standard(0x100), &[n]).unwrap();
        writer
            .write_frame(Timestamp::new(1, 0), "vcan0", &frame(1))
            .unwrap();
        std::fs::rename(&path, dir.path().join("bus.log.1")).unwrap();
        reopen(&path, &mut writer);
        writer
            .write_frame(Timestamp::new(2, 0), "vcan0", &frame(2))
            .unwrap();
        writer.flush().unwrap();
        let old = std::fs::read_to_string(dir.path().join("bus.log.1")).unwrap();
        let new = std::fs::read_to_string(&path).unwrap();
        assert_eq!(old, "(0000000001.000000) vcan0 100#01\n");
        assert_eq!(new, "(0000000002.000000) vcan0 100#02\n");
    }
}
