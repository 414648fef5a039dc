//! Frames that python cantools encodes from `dbc/ads.dbc` with random in-range
//! values (fixed seed), written as a candump log by our writer, come out of
//! `ads-gateway decode --format jsonl` with the same values within half an LSB
//! (the quantisation step of the encoder), and equal to what cantools itself
//! decodes from the same bytes. Needs python3 with cantools; without them this
//! test FAILS and says so (scripts/test pip-installs cantools).

#![allow(clippy::unwrap_used)]

use std::collections::HashMap;
use std::io::Write;
use std::process::{Command, Stdio};

use ads_gateway::can::candump::LogWriter;
use ads_gateway::{CanFrame, CanId, Timestamp};
use approx::assert_relative_eq;
use serde_json::Value;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const FRAMES_PER_MESSAGE: usize = 40;

/// Prints one JSON object per frame: id, payload, the values asked for and
/// the values cantools decodes back. Multiplexed messages get a random
/// multiplexor value and only the signals it selects.
const ENCODER: &str = r#"
import json, random, sys
import cantools
db = cantools.database.load_file(sys.argv[1])
count, rng = int(sys.argv[2]), random.Random(int(sys.argv[3]))

def random_value(signal):
    if signal.choices and rng.random() < 0.5:
        return int(rng.choice(list(signal.choices)))
    lo, hi = signal.minimum, signal.maximum
    if signal.scale == int(signal.scale) and signal.offset == int(signal.offset):
        return rng.randint(int(lo), int(hi))
    return rng.uniform(lo, hi)

for message in db.messages:
    mux = next((s for s in message.signals if s.is_multiplexer), None)
    for _ in range(count):
        if mux is None:
            signals = message.signals
            values = {s.name: random_value(s) for s in signals}
        else:
            page = rng.choice(sorted({i for s in message.signals for i in (s.multiplexer_ids or [])}))
            signals = [s for s in message.signals if s.multiplexer_ids is None or page in s.multiplexer_ids]
            values = {s.name: random_value(s) for s in signals if s is not mux}
            values[mux.name] = page
        data = message.encode(values)
        decoded = message.decode(data, decode_choices=False)
        print(json.dumps({"id": message.frame_id, "name": message.name, "data": data.hex(),
                          "values": values, "decoded": {k: float(v) for k, v in decoded.items()}}))
"#;

fn run_encoder() -> Vec<Value> {
    let dbc = format!("{ROOT}/dbc/ads.dbc");
    let out = Command::new("python3")
        .args([
            "-c",
            ENCODER,
            &dbc,
            &FRAMES_PER_MESSAGE.to_string(),
            "20240611",
        ])
        .output();
    let out = match out {
        Err(e) => panic!("python3 not found ({e}): install python3 and `pip install cantools` (scripts/test does)"),
        Ok(out) if !out.status.success() => panic!(
            "python cantools failed or is missing (`pip install cantools`; scripts/test does): {}",
            String::from_utf8_lossy(&out.stderr)
        ),
        Ok(out) => out,
    };
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect()
}

fn hex_bytes(hex: &str) -> Vec<u8> {
    (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
        .collect()
}

fn decode_jsonl(log: &[u8]) -> Vec<Value> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ads-gateway"))
        .args(["decode", "--format", "jsonl", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(log).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect()
}

/// Signal factors of ads.dbc, from our codec, for the half-LSB tolerance.
fn factors() -> HashMap<(String, String), f64> {
    let db = ads_gateway::can::dbc::Database::builtin_ads();
    db.messages()
        .iter()
        .flat_map(|m| {
            m.signals
                .iter()
                .map(|s| ((m.name.clone(), s.name.clone()), s.factor))
        })
        .collect()
}

#[test]
fn cantools_encoded_random_frames_decode_to_the_same_values() {
    let encoded = run_encoder();
    let messages = ads_gateway::can::dbc::Database::builtin_ads()
        .messages()
        .len();
    assert_eq!(encoded.len(), messages * FRAMES_PER_MESSAGE);

    let mut writer = LogWriter::new(Vec::new());
    for (i, frame) in encoded.iter().enumerate() {
        let id = CanId::Standard(frame["id"].as_u64().unwrap() as u16);
        let data = hex_bytes(frame["data"].as_str().unwrap());
        let time = Timestamp::new(1_700_000_000, 0).as_micros() + 1000 * i as i64;
        writer
            .write_frame(
                Timestamp::from_micros(time),
                "vcan0",
                &CanFrame::classic(id, &data).unwrap(),
            )
            .unwrap();
    }
    let decoded = decode_jsonl(&writer.into_inner());
    assert_eq!(decoded.len(), encoded.len());

    let factors = factors();
    let mut compared = 0;
    for (ours, theirs) in decoded.iter().zip(&encoded) {
        let name = theirs["name"].as_str().unwrap();
        assert_eq!(ours["message"], name, "{ours}");
        assert_eq!(ours["id"], theirs["id"]);
        let our_signals = ours["signals"].as_object().unwrap();
        let asked = theirs["values"].as_object().unwrap();
        let cantools_decoded = theirs["decoded"].as_object().unwrap();
        assert_eq!(
            our_signals.len(),
            cantools_decoded.len(),
            "{ours} vs {theirs}"
        );
        for (signal, asked_value) in asked {
            let ours = our_signals[signal].as_f64().unwrap();
            let asked_value = asked_value.as_f64().unwrap();
            let half_lsb = 0.5 * factors[&(name.to_owned(), signal.clone())];
            // Half an LSB is the encoder's rounding; the 1e-9 share of it
            // absorbs the f64 rounding of value / factor * factor.
            assert!(
                (ours - asked_value).abs() <= half_lsb * (1.0 + 1e-9),
                "{name}.{signal}: asked {asked_value}, decoded {ours}, half LSB {half_lsb}"
            );
            // Same arithmetic as cantools (raw * factor + offset); the JSON
            // round trip through text may cost one ulp.
            let theirs = cantools_decoded[signal].as_f64().unwrap();
            assert_relative_eq!(ours, theirs, max_relative = 1e-15);
            compared += 1;
        }
    }
    // Every message, every signal of it (of one page for multiplexed ones):
    // at least the E2E pair and one quantity per frame (the star-tracker
    // component messages of the three heads have exactly that).
    assert!(
        compared >= 3 * encoded.len(),
        "only {compared} values compared for {} frames",
        encoded.len()
    );
}
