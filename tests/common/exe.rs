//! Where the repository, its scenarios and the two binaries are.

use std::path::{Path, PathBuf};

pub fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

pub fn quick_scenario() -> PathBuf {
    repo().join("sim/scenarios/quick.toml")
}

pub fn gateway_exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_ads-gateway"))
}

/// `ads-sim` is another package's binary, built next to ours.
pub fn sim_exe() -> PathBuf {
    let exe = gateway_exe().with_file_name("ads-sim");
    assert!(
        exe.exists(),
        "{} not found: build it first (cargo build -p ads-sim, or cargo build --workspace --bins)",
        exe.display()
    );
    exe
}
