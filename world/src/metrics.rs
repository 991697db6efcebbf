//! The paper's evaluation metrics (docs/spec.md section 7) over a set of episodes.
//!
//! - MCR: % of episodes ending in `success`.
//! - RT: % of all steps (over all episodes) in which the recon was exposed.
//! - PRC: % of all steps in which the recon was inside the ring and not exposed.
//! - FL: mean recon path length from start to first entering the ring, over successful
//!   episodes (the crossing point is interpolated inside the step that crosses the ring).
//! - FL ratio: the mean, over successful episodes, of each episode's FL divided by its
//!   shortest path from start to ring outside every nominal radar disc
//!   ([`crate::path::shortest_path_to_ring`]).
//!
//! Also: the outcome breakdown, mean episode length, jammer exposure % (steps inside the
//! SAM's effective radius), mean return.

use runtime::mission::{MissionState, StepEvents};
use runtime::{Outcome, Vec2};
use serde::Serialize;
use std::collections::BTreeMap;

/// What one episode did.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeStats {
    /// Episode seed.
    pub seed: u64,
    /// Decisions flown.
    pub steps: u32,
    /// Steps with the recon exposed.
    pub exposed_steps: u32,
    /// Steps with the recon in the ring and unexposed.
    pub ring_steps: u32,
    /// Steps with the jammer inside the SAM's effective radius.
    pub jammer_exposed_steps: u32,
    /// Recon path length so far, km.
    pub recon_path_km: f32,
    /// Recon path length at first entering the ring, km.
    pub fl_km: Option<f32>,
    /// Sum of rewards.
    pub episode_return: f32,
    /// How it ended (None while running).
    pub outcome: Option<Outcome>,
    /// Shortest safe path length for this episode's start and radars, km (filled by
    /// evaluation).
    pub shortest_safe_km: Option<f32>,
}

impl EpisodeStats {
    /// Statistics at the start of an episode.
    pub fn start(seed: u64, s: &MissionState) -> EpisodeStats {
        let in_ring = s.recon.pos.dist(s.target) <= runtime::mission::RING_KM;
        EpisodeStats {
            seed,
            steps: 0,
            exposed_steps: 0,
            ring_steps: 0,
            jammer_exposed_steps: 0,
            recon_path_km: 0.0,
            fl_km: in_ring.then_some(0.0),
            episode_return: 0.0,
            outcome: None,
            shortest_safe_km: None,
        }
    }

    /// Records one step that moved the recon from `before` to `s.recon.pos`.
    pub fn record(
        &mut self,
        before: Vec2,
        s: &MissionState,
        ev: &StepEvents,
        reward: f32,
        ring_km: f32,
    ) {
        self.steps += 1;
        self.exposed_steps += ev.recon_exposed as u32;
        self.ring_steps += ev.dwelled as u32;
        self.jammer_exposed_steps += ev.jammer_exposed as u32;
        self.episode_return += reward;
        let after = s.recon.pos;
        let seg = before.dist(after);
        if self.fl_km.is_none() && after.dist(s.target) <= ring_km {
            // Fraction of the step flown before crossing the ring.
            let d = after - before;
            let f = before - s.target;
            let (a, b, c) = (d.norm2(), 2.0 * f.dot(d), f.norm2() - ring_km * ring_km);
            let t = if a > 0.0 {
                ((-b - (b * b - 4.0 * a * c).max(0.0).sqrt()) / (2.0 * a)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            self.fl_km = Some(self.recon_path_km + t * seg);
        }
        self.recon_path_km += seg;
        if ev.outcome.is_some() {
            self.outcome = ev.outcome;
        }
    }
}

/// Aggregate metrics over episodes, in the shape `trainer eval --json` prints.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Number of episodes.
    pub episodes: usize,
    /// Mission complete rate, %.
    pub mcr_pct: f64,
    /// Risk times: % of steps exposed.
    pub rt_pct: f64,
    /// Proportion of reconnaissance completed: % of steps in the ring unexposed.
    pub prc_pct: f64,
    /// Mean flight length to the ring over successes, km (null without successes).
    pub fl_km: Option<f64>,
    /// Mean FL / shortest safe path over successes (null without successes).
    pub fl_ratio: Option<f64>,
    /// Mean episode length, steps.
    pub mean_steps: f64,
    /// Count of each outcome.
    pub outcomes: BTreeMap<String, usize>,
    /// % of steps with the jammer inside the SAM's effective radius.
    pub jammer_exposure_pct: f64,
    /// Mean episode return.
    pub mean_return: f64,
}

impl Summary {
    /// Aggregates finished episodes.
    pub fn of(scenario: &str, eps: &[EpisodeStats]) -> Summary {
        let n = eps.len();
        let steps: u64 = eps.iter().map(|e| e.steps as u64).sum();
        let pct = |k: u64, d: u64| {
            if d == 0 {
                0.0
            } else {
                100.0 * k as f64 / d as f64
            }
        };
        let mut outcomes: BTreeMap<String, usize> = Outcome::ALL
            .iter()
            .map(|o| (o.name().to_string(), 0))
            .collect();
        for e in eps {
            if let Some(o) = e.outcome {
                *outcomes.get_mut(o.name()).expect("all outcomes listed") += 1;
            }
        }
        let wins: Vec<&EpisodeStats> = eps
            .iter()
            .filter(|e| e.outcome == Some(Outcome::Success))
            .collect();
        let fls: Vec<f64> = wins.iter().filter_map(|e| e.fl_km.map(f64::from)).collect();
        let ratios: Vec<f64> = wins
            .iter()
            .filter_map(|e| match (e.fl_km, e.shortest_safe_km) {
                (Some(f), Some(s)) if s > 0.0 => Some(f as f64 / s as f64),
                _ => None,
            })
            .collect();
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        Summary {
            scenario: scenario.to_string(),
            episodes: n,
            mcr_pct: pct(wins.len() as u64, n as u64),
            rt_pct: pct(eps.iter().map(|e| e.exposed_steps as u64).sum(), steps),
            prc_pct: pct(eps.iter().map(|e| e.ring_steps as u64).sum(), steps),
            fl_km: mean(&fls),
            fl_ratio: mean(&ratios),
            mean_steps: if n == 0 { 0.0 } else { steps as f64 / n as f64 },
            outcomes,
            jammer_exposure_pct: pct(
                eps.iter().map(|e| e.jammer_exposed_steps as u64).sum(),
                steps,
            ),
            mean_return: if n == 0 {
                0.0
            } else {
                eps.iter().map(|e| e.episode_return as f64).sum::<f64>() / n as f64
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(
        outcome: Outcome,
        steps: u32,
        exposed: u32,
        ring: u32,
        fl: Option<f32>,
        best: Option<f32>,
    ) -> EpisodeStats {
        EpisodeStats {
            seed: 0,
            steps,
            exposed_steps: exposed,
            ring_steps: ring,
            jammer_exposed_steps: 0,
            recon_path_km: 0.0,
            fl_km: fl,
            episode_return: 1.0,
            outcome: Some(outcome),
            shortest_safe_km: best,
        }
    }

    #[test]
    fn summary_golden() {
        let eps = [
            ep(Outcome::Success, 400, 10, 90, Some(60.0), Some(50.0)),
            ep(Outcome::Success, 300, 0, 90, Some(80.0), Some(80.0)),
            ep(Outcome::ReconDetected, 100, 5, 0, None, Some(70.0)),
            ep(Outcome::Timeout, 200, 5, 20, Some(70.0), Some(70.0)),
        ];
        let s = Summary::of("x", &eps);
        assert_eq!(s.mcr_pct, 50.0);
        assert_eq!(s.rt_pct, 100.0 * 20.0 / 1000.0);
        assert_eq!(s.prc_pct, 100.0 * 200.0 / 1000.0);
        assert_eq!(s.fl_km, Some(70.0));
        assert_eq!(s.fl_ratio, Some((1.2 + 1.0) / 2.0));
        assert_eq!(s.mean_steps, 250.0);
        assert_eq!(s.outcomes["success"], 2);
        assert_eq!(s.outcomes["collision"], 0);
        assert_eq!(s.outcomes.len(), 7);
    }

    #[test]
    fn no_success_gives_null_flight_length() {
        let s = Summary::of("x", &[ep(Outcome::Collision, 10, 0, 0, None, None)]);
        assert_eq!(s.fl_km, None);
        assert_eq!(s.fl_ratio, None);
        let j = serde_json::to_value(&s).unwrap();
        assert!(j["fl_km"].is_null());
    }

    #[test]
    fn ring_crossing_is_interpolated_inside_the_step() {
        use runtime::mission::Uav;
        use runtime::threat::ThreatMap;
        let target = Vec2::new(80.0, 80.0);
        let u = |x, y| Uav {
            pos: Vec2::new(x, y),
            psi: 0.0,
            speed_mps: 200.0,
        };
        let mut s = MissionState::new(
            u(80.0, 59.9),
            u(10.0, 10.0),
            target,
            ThreatMap::new(target, 20.0).unwrap(),
        );
        let mut st = EpisodeStats::start(0, &s);
        st.recon_path_km = 10.0;
        let before = s.recon.pos;
        s.recon.pos = Vec2::new(80.0, 60.1);
        let ev = s.after_move();
        st.record(before, &s, &ev, 0.0, 20.0);
        assert!((st.fl_km.unwrap() - 10.1).abs() < 1e-4, "{:?}", st.fl_km);
        assert!((st.recon_path_km - 10.2).abs() < 1e-4);
    }
}
