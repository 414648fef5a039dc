//! The `vcan0` interface: fail (never skip) without it, one test at a time
//! for tests that change it, and `ip link` to take it down, delete and
//! re-create it.

use std::path::Path;
use std::process::Command;
use std::sync::{Mutex, MutexGuard};

pub const IFACE: &str = "vcan0";

/// Fails, saying how to get one, when there is no vcan0.
pub fn require_vcan0() {
    assert!(
        Path::new("/sys/class/net").join(IFACE).exists(),
        "vcan0 not found: run this test through scripts/vcan-run (see README)"
    );
}

/// Tests of one binary that change vcan0 (or share it with a daemon) take
/// turns on this lock.
static VCAN0: Mutex<()> = Mutex::new(());

/// Takes vcan0 for this test (a failed test before it does not matter) and
/// checks that it exists.
pub fn take_vcan0() -> MutexGuard<'static, ()> {
    let guard = VCAN0
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    require_vcan0();
    guard
}

/// `ip link ARGS`, which must succeed (these tests run as root in the VM).
pub fn ip_link(args: &[&str]) {
    let shown = args.join(" ");
    let status = Command::new("ip")
        .arg("link")
        .args(args)
        .status()
        .unwrap_or_else(|e| panic!("cannot run `ip link {shown}`: {e}"));
    assert!(
        status.success(),
        "`ip link {shown}` failed (these tests need root)"
    );
}

/// vcan0's MTU: 72 when it takes CAN FD frames, 16 when not.
pub fn vcan0_mtu() -> usize {
    std::fs::read_to_string(Path::new("/sys/class/net").join(IFACE).join("mtu"))
        .unwrap()
        .trim()
        .parse()
        .unwrap()
}

/// Puts vcan0 back (created and up) when dropped, so that a test that
/// deletes it and fails half way leaves it for the next test.
#[derive(Debug)]
pub struct RecreateVcan0;

impl Drop for RecreateVcan0 {
    fn drop(&mut self) {
        if !Path::new("/sys/class/net").join(IFACE).exists() {
            let _ = Command::new("ip")
                .args(["link", "add", "dev", IFACE, "type", "vcan"])
                .status();
        }
        let _ = Command::new("ip")
            .args(["link", "set", "dev", IFACE, "up"])
            .status();
    }
}
