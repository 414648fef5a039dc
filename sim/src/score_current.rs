//! `ads-sim score`, the current-time output: the gateway's `ADS_Now_*`
//! groups (the estimate carried to the newest IMU sample, see
//! `ads_gateway::estimator::output::output_predictor`) against the truth at
//! their time of validity, reported separately from the delayed
//! `ADS_Attitude_*` groups.
//!
//! A group is ADS_Now_Attitude_W/X/Y/Z, ADS_Now_Rate_XY, ADS_Now_Rate_Z with
//! one E2E_Counter value, completed by ADS_Now_Time; frames failing the CRC
//! are counted and dropped, groups missing a quaternion frame are counted as
//! incomplete. Errors are computed exactly as for the delayed output
//! ([`crate::score::output_error`]); classes and phases as there (astro =
//! mode 1, inertial = mode 2, the first `exclude_first_s` left out,
//! post-calibration = after the first valid ADS_Calibration_Alignment).
//!
//! Latency: log time − time of validity of each current-time group (mean
//! and max, s), and its lead: its time of validity minus that of the newest
//! delayed group before it in the log (what a receiver gains by reading it
//! instead of the delayed one, mean and max, s). A replay log stamps output
//! frames from the vehicle time of the input that completed them, so there
//! log time − time of validity is the IMU frames' own latency for both
//! groups and the lead is the figure to read.

use ads_gateway::can::dbc::Database;
use ads_gateway::can::frame::CanFrame;
use serde::Serialize;

use crate::clock_map::ClockMap;
use crate::error::SimError;
use crate::faults::config::ClockStep;
use crate::output_frames::{
    quaternion, rate, AssemblyStats, GroupAssembler, GroupFrame, OutputRecord,
};
use crate::score::{output_error, Accumulator, Unwrapper};
use crate::truth_files::TruthDir;
use crate::units::US_PER_S;

/// Members before ADS_Now_Time, and their signals.
const MEMBERS: [(&str, &[&str]); 6] = [
    ("ADS_Now_Attitude_W", &["ADS_NowQuatW"]),
    ("ADS_Now_Attitude_X", &["ADS_NowQuatX"]),
    ("ADS_Now_Attitude_Y", &["ADS_NowQuatY"]),
    ("ADS_Now_Attitude_Z", &["ADS_NowQuatZ"]),
    ("ADS_Now_Rate_XY", &["ADS_NowRateX", "ADS_NowRateY"]),
    ("ADS_Now_Rate_Z", &["ADS_NowRateZ"]),
];
const TIME: &str = "ADS_Now_Time";

/// Attitude and rate statistics of one phase of the run.
#[derive(Debug, Clone, Copy, Default)]
struct Phase {
    astro: Accumulator,
    inertial: Accumulator,
    rate_astro: Accumulator,
}

impl Phase {
    fn report(&self) -> CurrentPhaseReport {
        CurrentPhaseReport {
            attitude_rms_arcsec_astro: self.astro.rms(),
            attitude_rms_arcsec_inertial: self.inertial.rms(),
            attitude_max_arcsec_astro: self.astro.max(),
            rate_rms_arcsec_s_astro: self.rate_astro.rms(),
            astro: self.astro.count,
            inertial: self.inertial.count,
        }
    }
}

/// Mean and max of log time − time of validity (µs).
#[derive(Debug, Clone, Copy, Default)]
struct Latency {
    sum_us: f64,
    max_us: f64,
    count: u64,
}

impl Latency {
    fn add(&mut self, us: f64) {
        self.sum_us += us;
        self.max_us = if self.count == 0 {
            us
        } else {
            self.max_us.max(us)
        };
        self.count += 1;
    }

    fn mean_s(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum_us / self.count as f64 / US_PER_S)
    }

    fn max_s(&self) -> Option<f64> {
        (self.count > 0).then(|| self.max_us / US_PER_S)
    }
}

/// One phase in the JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CurrentPhaseReport {
    pub attitude_rms_arcsec_astro: Option<[f64; 3]>,
    pub attitude_rms_arcsec_inertial: Option<[f64; 3]>,
    pub attitude_max_arcsec_astro: Option<[f64; 3]>,
    pub rate_rms_arcsec_s_astro: Option<[f64; 3]>,
    pub astro: u64,
    pub inertial: u64,
}

/// The current-time output's part of the score.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CurrentTimeReport {
    pub groups: u64,
    pub pre_calibration: CurrentPhaseReport,
    pub post_calibration: Option<CurrentPhaseReport>,
    /// Log time − time of validity, mean and max (s).
    pub latency_mean_s: Option<f64>,
    pub latency_max_s: Option<f64>,
    /// Time of validity minus that of the newest delayed ADS_Attitude
    /// group before it in the log, mean and max (s).
    pub lead_mean_s: Option<f64>,
    pub lead_max_s: Option<f64>,
    pub incomplete_groups: u64,
    pub crc_errors: u64,
    pub decode_errors: u64,
}

/// Reads the current-time groups out of the log as it goes by.
#[derive(Debug, Clone)]
pub struct CurrentTimeScorer {
    group: GroupAssembler,
    /// CRC, decode and incomplete-group counts of the group's frames.
    stats: AssemblyStats,
    unwrapper: Unwrapper,
    vehicle_start_us: u64,
    /// Undoes the IMU's clock steps, as for the delayed outputs.
    clock: ClockMap,
    pre: Phase,
    post: Phase,
    latency: Latency,
    lead: Latency,
    newest_delayed_tov_us: Option<u64>,
}

impl CurrentTimeScorer {
    /// None when the DBC has no current-time group.
    pub fn new(
        db: &Database,
        vehicle_start_us: u64,
        clock_steps: &[ClockStep],
    ) -> Result<Option<Self>, SimError> {
        if db.message_by_name(TIME).is_none() {
            return Ok(None);
        }
        Ok(Some(Self {
            group: GroupAssembler::new(
                db,
                &MEMBERS,
                TIME,
                [
                    "ADS_NowMode",
                    "ADS_NowTimeOfValidity",
                    "ADS_NowPendingCorrection",
                ],
            )?,
            stats: AssemblyStats::default(),
            unwrapper: Unwrapper::new(vehicle_start_us),
            vehicle_start_us,
            clock: ClockMap::new(clock_steps),
            pre: Phase::default(),
            post: Phase::default(),
            latency: Latency::default(),
            lead: Latency::default(),
            newest_delayed_tov_us: None,
        }))
    }

    /// A delayed output group valid at `tov_us` went by.
    pub fn note_delayed(&mut self, tov_us: u64) {
        self.newest_delayed_tov_us = Some(tov_us);
    }

    /// Feed one logged frame (any id; others are ignored).
    pub fn push(
        &mut self,
        frame: &CanFrame,
        log_us: i128,
        truth: &TruthDir,
        calibrated: bool,
        exclude_first_s: f64,
    ) {
        let GroupFrame::Completed(group) = self.group.push(frame, &mut self.stats) else {
            return;
        };
        let Some(q) = quaternion(&group.members) else {
            self.stats.incomplete_groups += 1;
            return;
        };
        let [mode, tov_raw, _pending] = group.header;
        let record = OutputRecord {
            counter: group.counter as u8,
            mode: mode as u8,
            health: 0,
            tov_us: tov_raw as u32,
            q_wxyz: Some(q),
            rate_arcsec_s: rate(&group.members),
            bias_arcsec_s: None,
            roll_yaw_pitch_deg: None,
            attitude_sigma_arcsec: None,
            bias_sigma_arcsec_s: None,
        };
        let tov = self.unwrapper.unwrap(tov_raw as u32);
        self.latency.add((log_us - tov as i128) as f64);
        if let Some(delayed) = self.newest_delayed_tov_us {
            self.lead.add(tov as f64 - delayed as f64);
        }
        self.score(truth, &record, tov, calibrated, exclude_first_s);
    }

    fn score(
        &mut self,
        truth: &TruthDir,
        record: &OutputRecord,
        tov: u64,
        calibrated: bool,
        exclude_first_s: f64,
    ) {
        let true_tov = self.clock.true_tov_us(tov, self.vehicle_start_us);
        let Some(error) = output_error(truth, record, true_tov) else {
            return;
        };
        if error.t_run < exclude_first_s {
            return;
        }
        let phase = if calibrated {
            &mut self.post
        } else {
            &mut self.pre
        };
        match error.mode {
            1 => {
                phase.astro.add(error.attitude_arcsec);
                if let Some(r) = error.rate_arcsec_s {
                    phase.rate_astro.add(r);
                }
            }
            2 => phase.inertial.add(error.attitude_arcsec),
            _ => {}
        }
    }

    /// The report (`calibrated`: whether a valid calibration was seen).
    pub fn report(&self, calibrated: bool) -> CurrentTimeReport {
        CurrentTimeReport {
            // One latency sample per completed group.
            groups: self.latency.count,
            pre_calibration: self.pre.report(),
            post_calibration: calibrated.then(|| self.post.report()),
            latency_mean_s: self.latency.mean_s(),
            latency_max_s: self.latency.max_s(),
            lead_mean_s: self.lead.mean_s(),
            lead_max_s: self.lead.max_s(),
            incomplete_groups: self.stats.incomplete_groups,
            crc_errors: self.stats.crc_errors,
            decode_errors: self.stats.decode_errors,
        }
    }
}

impl CurrentTimeReport {
    /// The lines `ads-sim score` prints for it.
    pub fn table(&self) -> String {
        let f3 = |v: Option<[f64; 3]>| {
            v.map_or("-".to_string(), |v| {
                format!("({:.4}, {:.4}, {:.4})", v[0], v[1], v[2])
            })
        };
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.2}", v * 1e3));
        let phase = self.post_calibration.unwrap_or(self.pre_calibration);
        let which = if self.post_calibration.is_some() {
            "post-calibration"
        } else {
            "pre-calibration"
        };
        format!(
            "current-time output (ADS_Now_*): {} groups; {which} attitude RMS astro {} arcsec ({} outputs), \
             inertial {} arcsec ({}); latency (log time - time of validity) mean {} ms, max {} ms; \
             lead over the newest delayed output: mean {} ms, max {} ms; incomplete {}, CRC errors {}, decode errors {}\n",
            self.groups,
            f3(phase.attitude_rms_arcsec_astro),
            phase.astro,
            f3(phase.attitude_rms_arcsec_inertial),
            phase.inertial,
            ms(self.latency_mean_s),
            ms(self.latency_max_s),
            ms(self.lead_mean_s),
            ms(self.lead_max_s),
            self.incomplete_groups,
            self.crc_errors,
            self.decode_errors,
        )
    }
}
