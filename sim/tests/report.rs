//! `ads-sim report` end to end on a short generated run: generate, the truth
//! written as output frames with a known attitude error and a calibration,
//! then report → five PNG files (valid signature and IHDR, not trivially
//! small) and a report.md holding the score table and linking every figure.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;
use std::process::Command;

use common::scenario_path;

const BIN: &str = env!("CARGO_BIN_EXE_ads-sim");
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

fn ads_sim(args: &[&str]) {
    let out = Command::new(BIN).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "ads-sim {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn png_size(path: &Path) -> (u32, u32, usize) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(bytes[..8], PNG_SIGNATURE, "{}", path.display());
    assert_eq!(&bytes[12..16], b"IHDR", "{}", path.display());
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (width, height, bytes.len())
}

#[test]
fn report_writes_figures_and_markdown() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let log = dir.path().join("outputs.log");
    let report = dir.path().join("report");
    let p = |p: &Path| p.to_str().unwrap().to_string();
    ads_sim(&[
        "generate",
        "--scenario",
        scenario_path("quick.toml").to_str().unwrap(),
        "--duration",
        "40",
        "--out",
        &p(&run),
        "--truth-every",
        "8",
    ]);
    ads_sim(&[
        "truth-as-output",
        "--truth",
        &p(&run),
        "--out",
        &p(&log),
        "--attitude-error-arcsec",
        "1,-2,3",
        "--calibration-at",
        "20",
    ]);
    ads_sim(&[
        "report",
        "--truth",
        &p(&run),
        "--log",
        &p(&log),
        "--out",
        &p(&report),
        "--exclude-first",
        "5",
    ]);
    for name in [
        "bias.png",
        "bias_error.png",
        "attitude_error.png",
        "rate_error.png",
        "rate_error_fragment.png",
    ] {
        let (width, height, bytes) = png_size(&report.join(name));
        assert_eq!((width, height), (1400, 1000), "{name}");
        // Axes, labels and three curves: tens of kB (an empty white
        // 1400×1000 PNG compresses to ~5 kB).
        assert!(bytes > 20_000, "{name}: only {bytes} bytes");
    }
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(md.contains("scenario quick seed 1"), "{md}");
    assert!(md.contains("attitude RMS, astro (arcsec)"), "{md}");
    assert!(
        md.contains("![") && md.contains("(rate_error_fragment.png)"),
        "{md}"
    );
}
