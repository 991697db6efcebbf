//! The learning curve (one schema for every algorithm) and the best validation.
//!
//! `curve.csv` has one row per `run.curve_every` environment steps and one at the end:
//! the training-window return and success (the paper's Fig. 6 quantity: the mean unscaled
//! return of the last `run.curve_window` training episodes), the validation MCR where one
//! ran, the learner's diagnostics where it computes them (empty cells otherwise), and the
//! wall-clock throughput, the only column that is not reproducible.

use super::learner::Stats;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// curve.csv's header.
pub const CURVE_HEADER: &str = "update,steps,episodes,mean_return,mcr_window,policy_loss,value_loss,entropy,approx_kl,clip_frac,lr,clip,eval_mcr,steps_per_s";

/// One row of curve.csv.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurveRow {
    /// Rounds (updates) done.
    pub update: u64,
    /// Environment steps done.
    pub steps: u64,
    /// Training episodes finished.
    pub episodes: u64,
    /// Mean unscaled return over the window of training episodes.
    pub mean_return: f32,
    /// Success % over the same window.
    pub mcr_window: f32,
    /// The learner's diagnostics of the round.
    pub stats: Stats,
    /// Mean MCR % of the validation, when one ran at this row.
    pub eval_mcr: Option<f32>,
    /// Wall-clock throughput since the previous row (env steps / s, learning included).
    pub steps_per_s: f32,
}

fn cell(out: &mut String, v: Option<f32>, fmt: fn(f32) -> String) {
    out.push(',');
    if let Some(v) = v {
        out.push_str(&fmt(v));
    }
}

impl CurveRow {
    /// The CSV line (no newline).
    pub fn csv(&self) -> String {
        let s = &self.stats;
        let mut out = format!(
            "{},{},{},{:.6},{:.2}",
            self.update, self.steps, self.episodes, self.mean_return, self.mcr_window
        );
        cell(&mut out, s.policy_loss, |v| format!("{v:.6}"));
        cell(&mut out, s.value_loss, |v| format!("{v:.6}"));
        cell(&mut out, s.entropy, |v| format!("{v:.5}"));
        cell(&mut out, s.approx_kl, |v| format!("{v:.6}"));
        cell(&mut out, s.clip_frac, |v| format!("{v:.4}"));
        cell(&mut out, s.lr, |v| format!("{v:.3e}"));
        cell(&mut out, s.clip, |v| format!("{v:.4}"));
        cell(&mut out, self.eval_mcr, |v| format!("{v:.2}"));
        let _ = write!(out, ",{:.0}", self.steps_per_s);
        out
    }
}

/// The whole curve as CSV text.
pub fn curve_csv(rows: &[CurveRow]) -> String {
    let mut s = String::with_capacity(64 + rows.len() * 120);
    s.push_str(CURVE_HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.csv());
        s.push('\n');
    }
    s
}

/// The best validation so far (the policy saved as policy.ckpt).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Best {
    /// Mean MCR % over the training scenarios.
    pub mcr: f64,
    /// Mean return (tie-break).
    pub mean_return: f64,
    /// Environment steps at which it was validated.
    pub steps: u64,
}

impl Best {
    /// Whether a validation score `(mcr, mean return)` replaces `best`: higher MCR, or equal
    /// MCR and a higher return (the first score always does).
    pub fn improved_by(best: Option<Best>, score: (f64, f64)) -> bool {
        match best {
            None => true,
            Some(b) => score.0 > b.mcr || (score.0 == b.mcr && score.1 > b.mean_return),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_selection_prefers_mcr_then_return() {
        let b = |mcr, mean_return| {
            Some(Best {
                mcr,
                mean_return,
                steps: 0,
            })
        };
        assert!(Best::improved_by(None, (50.0, -10.0)));
        assert!(Best::improved_by(b(50.0, 300.0), (60.0, -50.0)));
        assert!(!Best::improved_by(b(50.0, 300.0), (40.0, 900.0)));
        assert!(Best::improved_by(b(50.0, 300.0), (50.0, 301.0)));
        // A tie in both keeps the earlier checkpoint.
        assert!(!Best::improved_by(b(50.0, 300.0), (50.0, 300.0)));
    }

    #[test]
    fn rows_print_every_column_and_leave_what_a_learner_lacks_empty() {
        let mut r = CurveRow {
            update: 3,
            steps: 6144,
            episodes: 12,
            mean_return: -1.5,
            mcr_window: 25.0,
            stats: Stats {
                policy_loss: Some(0.125),
                value_loss: Some(2.0),
                entropy: Some(5.5),
                approx_kl: Some(0.01),
                clip_frac: Some(0.2),
                lr: Some(3e-4),
                clip: Some(0.2),
            },
            eval_mcr: Some(50.0),
            steps_per_s: 12345.4,
        };
        assert_eq!(
            r.csv(),
            "3,6144,12,-1.500000,25.00,0.125000,2.000000,5.50000,0.010000,0.2000,3.000e-4,0.2000,50.00,12345"
        );
        r.stats = Stats {
            lr: Some(7e-4),
            ..Stats::default()
        };
        r.eval_mcr = None;
        assert_eq!(r.csv(), "3,6144,12,-1.500000,25.00,,,,,,7.000e-4,,,12345");
        assert_eq!(r.csv().split(',').count(), CURVE_HEADER.split(',').count());
    }
}
