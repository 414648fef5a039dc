//! Whether the gateway's health reached the bus at 1 Hz throughout: the
//! longest time without an ADS_Status frame of a page, over the whole run.
//!
//! The gateway sends its status as a set of pages (ADS_StatusPage, one
//! frame each) once a second, whatever the sensors do. For each page seen,
//! the gaps are those between consecutive frames of that page plus the
//! stretch from the run's start to its first frame and from its last frame
//! to the run's end (a gateway that falls silent at the end of a run is
//! silent, not done); the figure is the longest over all pages. Frame times
//! are their log times on the run's time base (vehicle clock steps undone,
//! [`crate::clock_map`]).

use std::collections::BTreeMap;

use serde::Serialize;

/// Longest gap accepted for "status frames at 1 Hz throughout" (s): a
/// missed second shows as 2 s; a quarter second of slack for timer jitter.
pub const STATUS_GAP_BAR_S: f64 = 1.25;

/// Per page: (last frame time, longest gap so far, frames).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StatusCadence {
    pages: BTreeMap<u8, (f64, f64, u64)>,
    run_start_s: f64,
}

/// The cadence over a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CadenceReport {
    /// Longest time without a frame of some page (s); None if no status
    /// frame came at all (then the whole run was silent).
    pub longest_gap_s: Option<f64>,
    /// The page with that gap.
    pub longest_gap_page: Option<u8>,
    pub pages: u64,
    pub bar_s: f64,
    /// longest_gap_s ≤ bar_s.
    pub at_1_hz: bool,
}

impl StatusCadence {
    pub fn new(run_start_s: f64) -> Self {
        Self {
            pages: BTreeMap::new(),
            run_start_s,
        }
    }

    /// One status frame of `page` at run time `t_s` (frames in log order).
    pub fn push(&mut self, page: u8, t_s: f64) {
        let start = self.run_start_s;
        let entry = self.pages.entry(page).or_insert((start, 0.0, 0));
        entry.1 = entry.1.max(t_s - entry.0);
        entry.0 = t_s;
        entry.2 += 1;
    }

    /// The report for a run that ended at `run_end_s`.
    pub fn report(&self, run_end_s: f64) -> CadenceReport {
        let longest = self
            .pages
            .iter()
            .map(|(&page, &(last, gap, _))| (page, gap.max(run_end_s - last)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let gap = longest.map(|l| l.1);
        CadenceReport {
            longest_gap_s: gap,
            longest_gap_page: longest.map(|l| l.0),
            pages: self.pages.len() as u64,
            bar_s: STATUS_GAP_BAR_S,
            at_1_hz: gap.is_some_and(|g| g <= STATUS_GAP_BAR_S),
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn a_steady_1_hz_stream_passes_and_a_missed_second_fails() {
        let mut steady = StatusCadence::new(0.0);
        for k in 0..10 {
            for page in 0..3 {
                steady.push(page, 0.5 + f64::from(k));
            }
        }
        let r = steady.report(10.0);
        assert_eq!((r.longest_gap_s, r.pages), (Some(1.0), 3));
        assert!(r.at_1_hz);

        let mut missed = steady.clone();
        missed.push(1, 11.5);
        missed.push(1, 13.5); // page 1 skipped 12.5
        let r = missed.report(14.0);
        assert_eq!(r.longest_gap_s, Some(4.5)); // pages 0 and 2 silent since 9.5 s
        let r = missed.report(10.0);
        assert_eq!((r.longest_gap_s, r.longest_gap_page), (Some(2.0), Some(1)));
        assert!(!r.at_1_hz);
    }

    #[test]
    fn silence_at_the_start_or_end_counts_and_no_frame_at_all_fails() {
        let mut late = StatusCadence::new(0.0);
        late.push(0, 3.0);
        late.push(0, 4.0);
        assert_eq!(late.report(4.5).longest_gap_s, Some(3.0));
        assert_eq!(late.report(9.0).longest_gap_s, Some(5.0));
        let none = StatusCadence::new(0.0).report(100.0);
        assert_eq!((none.longest_gap_s, none.at_1_hz), (None, false));
    }
}
