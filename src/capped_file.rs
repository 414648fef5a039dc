//! Reading a whole file that a user names (configuration, DBC, state file;
//! in the simulator, scenario, faults and truth.json files)
//! with a size cap, so that a wrong path such as `/dev/zero` or a
//! multi-gigabyte log given as a configuration ends in a clear error instead
//! of reading until memory runs out.

use std::io::{self, Read};
use std::path::Path;

/// Cap for configuration and state files: far above any real one
/// (ours are a few kB).
pub const TEXT_FILE_CAP_BYTES: u64 = 1 << 20;

/// Cap for DBC files: a large vehicle DBC is a few MB.
pub const DBC_FILE_CAP_BYTES: u64 = 64 << 20;

/// Reads all of `path`, or fails with [`io::ErrorKind::FileTooLarge`] once
/// more than `cap_bytes` bytes have been read (devices and pipes included).
pub fn read_capped(path: &Path, cap_bytes: u64) -> io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    file.take(cap_bytes.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap_bytes {
        return Err(io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!("more than {cap_bytes} bytes (is this the right file?)"),
        ));
    }
    Ok(bytes)
}

/// [`read_capped`] for UTF-8 text.
pub fn read_capped_to_string(path: &Path, cap_bytes: u64) -> io::Result<String> {
    String::from_utf8(read_capped(path, cap_bytes)?)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e.utf8_error()))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn an_endless_device_is_refused_at_the_cap() {
        let error = read_capped(Path::new("/dev/zero"), 4096).unwrap_err();
        assert_eq!(error.kind(), io::ErrorKind::FileTooLarge);
        assert!(error.to_string().contains("4096"), "{error}");
    }

    #[test]
    fn a_file_at_the_cap_is_read_whole() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.toml");
        std::fs::write(&path, b"abcd").unwrap();
        assert_eq!(read_capped(&path, 4).unwrap(), b"abcd");
        assert_eq!(
            read_capped(&path, 3).unwrap_err().kind(),
            io::ErrorKind::FileTooLarge
        );
    }

    #[test]
    fn invalid_utf8_is_invalid_data() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.toml");
        std::fs::write(&path, [0xff, 0xfe]).unwrap();
        let error = read_capped_to_string(&path, 16).unwrap_err();
        assert_eq!(error.kind(), io::ErrorKind::InvalidData);
    }
}
