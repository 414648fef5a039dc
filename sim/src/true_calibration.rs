//! `ads-sim true-calibration`: a gateway state file holding the scenario's
//! true IMU calibration (misalignment Δ and scale-factor variation m of
//! truth.json), for `ads-gateway replay --state FILE`.
//!
//! A run shorter than the calibration phase (quick.toml: 120 s) never
//! accepts a calibration of its own, so its outputs carry the uncalibrated
//! error m·|rotation| (0.5 % of a 60° slew ≈ 1,080″) and say nothing about
//! faults. Started from the true calibration, as a gateway restarted with
//! a good state file would be, the clean run's error is the estimator's
//! own (tenths of an arcsecond), the reference fault measurements need.

use std::path::Path;

use ads_gateway::estimator::types::Calibration;
use ads_gateway::gateway::state_file;

use crate::error::SimError;
use crate::truth_files::TruthJson;
use crate::units::arcsec_to_rad;

/// The run's true calibration, as accepted at the run's start (vehicle time).
pub fn true_calibration(json: &TruthJson) -> Calibration {
    Calibration {
        misalignment: json.misalignment_arcsec.map(arcsec_to_rad),
        scale_error: json.scale_error,
        accepted_at: json.vehicle_start_s,
        count: 1,
    }
}

/// Writes it as a state file (atomically, as the gateway saves its own).
pub fn write_true_calibration(json: &TruthJson, path: &Path) -> Result<(), SimError> {
    state_file::save(path, &true_calibration(json)).map_err(|e| {
        SimError::io(
            format!("writing {}", path.display()),
            std::io::Error::other(e),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_file_carries_the_truth_and_the_gateway_reads_it_back() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/quick.toml");
        let file = crate::scenario::ScenarioFile::load(Path::new(scenario))
            .unwrap_or_else(|e| panic!("{e}"));
        let sim = crate::simulation::Simulation::new(file).unwrap_or_else(|e| panic!("{e}"));
        let json = crate::truth_files::truth_json(&sim, 1, &[]);
        let path = dir.path().join("state.json");
        write_true_calibration(&json, &path).unwrap_or_else(|e| panic!("{e}"));
        let back = state_file::load(&path).unwrap_or_else(|e| panic!("{e}"));
        // quick.toml: Δ = (20, −15, 30)″, m = 0.005.
        let expected = [20.0, -15.0, 30.0].map(arcsec_to_rad);
        for k in 0..3 {
            assert!((back.misalignment[k] - expected[k]).abs() < 1e-15);
        }
        assert_eq!(back.scale_error.to_bits(), 0.005f64.to_bits());
        assert_eq!((back.accepted_at, back.count), (4250.0, 1));
    }
}
