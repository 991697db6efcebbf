//! The judge: scores the mission on the vehicles' *true* positions, which the mission
//! computer never sees (it has only telemetry). It does not fly, sense or talk; the vehicles
//! ([`crate::fleet`]) announce what it decides.
//!
//! Once per decision period (at `k * 1 s`) the judge copies the vehicles' true positions,
//! course and airspeed into its own [`MissionState`] and applies the runtime's mission rules
//! with [`MissionState::after_move`]: exactly one decision counted, the same exposure, track,
//! dwell and outcome order as in training. Metrics are recorded with the same
//! [`EpisodeStats::record`] the trainer uses (from the `world` crate), so `steps`,
//! `exposed_steps`, `ring_steps` and `fl_km` have the trainer's definitions.
//!
//! It also summarises the load factor each vehicle truly pulled ([`LoadFactor`]: from its
//! airframe's state after every physics step, `sqrt(1 + (v psi_dot / g)^2)`), for the
//! report.
//!
//! Its events go out as the vehicles' STATUSTEXT: recon exposure starting and ending
//! (system 1), suppression of each threat starting and ending (system 2, the jammer), dwell
//! complete and the outcome (system 1).

use crate::vehicle::{Outgoing, Vehicle};
use mavlink::dialects::common::MavSeverity;
use runtime::mission::{MissionState, Outcome, DWELL_STEPS, RING_KM};
use runtime::{Suppression, Vec2};
use serde::Serialize;
use world::metrics::EpisodeStats;

/// The load factor one vehicle pulled during a run, from its true states.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LoadFactor {
    /// Median over the physics steps.
    pub p50: f32,
    /// 95th percentile.
    pub p95: f32,
    /// Largest.
    pub max: f32,
    /// The limit it is judged against: `1 / cos(bank_max)` of the flight's envelope (of
    /// `fixed-wing` under `paper`, which has none), g.
    pub limit: f32,
    /// Time above `limit`, s.
    pub above_limit_s: f32,
}

impl LoadFactor {
    /// The summary of `samples`, one per `dt_s`, against `limit` (nearest-rank
    /// percentiles; all zero without samples).
    pub fn of(samples: &[f32], dt_s: f32, limit: f32) -> LoadFactor {
        let mut s = samples.to_vec();
        s.sort_unstable_by(f32::total_cmp);
        let rank = |q: usize| s.get(s.len().saturating_sub(1) * q / 100).copied();
        // A limit met exactly (a settled full-bank turn) is not above it.
        let above = s.iter().filter(|&&n| n > limit * (1.0 + 1e-5)).count();
        LoadFactor {
            p50: rank(50).unwrap_or(0.0),
            p95: rank(95).unwrap_or(0.0),
            max: s.last().copied().unwrap_or(0.0),
            limit,
            above_limit_s: above as f32 * dt_s,
        }
    }
}

/// The judge's mission state and statistics, and what it last announced.
pub struct Judge {
    state: MissionState,
    stats: EpisodeStats,
    prev_exposed: bool,
    prev_suppression: Suppression,
}

impl Judge {
    /// A judge of episode `seed` starting from `start`.
    pub fn new(start: &MissionState, seed: u64) -> Judge {
        Judge {
            stats: EpisodeStats::start(seed, start),
            prev_suppression: start.suppression,
            state: start.clone(),
            prev_exposed: false,
        }
    }

    /// The statistics so far (trainer definitions).
    pub fn stats(&self) -> &EpisodeStats {
        &self.stats
    }

    /// The mission state (true positions at the last decision).
    pub fn state(&self) -> &MissionState {
        &self.state
    }

    /// How the mission ended, once it has.
    pub fn outcome(&self) -> Option<Outcome> {
        self.stats.outcome
    }

    /// Scores one decision on where `vehicles` (recon, jammer) truly are in `wind`, and
    /// pushes to `out` the STATUSTEXT they announce for it.
    pub fn decide(&mut self, vehicles: &mut [Vehicle; 2], wind: Vec2, out: &mut Vec<Outgoing>) {
        let before = self.state.recon.pos;
        for (slot, v) in vehicles.iter().enumerate() {
            let vel = v.air.ground_velocity(wind);
            let u = runtime::Uav {
                pos: v.air.pos,
                psi: vel.heading(),
                speed_mps: v.air.airspeed_mps,
            };
            if slot == 0 {
                self.state.recon = u;
            } else {
                self.state.jammer = u;
            }
        }
        let ev = self.state.after_move();
        self.stats.record(before, &self.state, &ev, 0.0, RING_KM);
        let step = self.state.step;
        let [recon, jammer] = vehicles;
        if ev.recon_exposed != self.prev_exposed {
            out.push(if ev.recon_exposed {
                recon.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("EXPOSED step {step} track {}/5", self.state.recon_track),
                )
            } else {
                recon.text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("clear step {step}"),
                )
            });
            self.prev_exposed = ev.recon_exposed;
        }
        for i in 0..self.state.threats.all().len() {
            let (was, is) = (self.prev_suppression.is(i), ev.suppression.is(i));
            if was != is {
                let name = if i == 0 {
                    "SAM".to_string()
                } else {
                    format!("radar {i}")
                };
                let what = if is { "SUPPRESSED" } else { "released" };
                out.push(jammer.text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("{name} {what} step {step}"),
                ));
            }
        }
        self.prev_suppression = ev.suppression;
        if ev.dwelled && self.state.dwell == DWELL_STEPS {
            out.push(recon.text(
                MavSeverity::MAV_SEVERITY_NOTICE,
                &format!("DWELL COMPLETE step {step}"),
            ));
        }
        if let Some(o) = ev.outcome {
            let sev = if o == Outcome::Success {
                MavSeverity::MAV_SEVERITY_NOTICE
            } else {
                MavSeverity::MAV_SEVERITY_CRITICAL
            };
            out.push(recon.text(sev, &format!("MISSION END {} step {step}", o.name())));
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::fleet::{Environment, Fleet};

    #[test]
    fn the_judge_scores_one_decision_per_second_on_true_positions() {
        let s = world::scenario::Scenario::resolve("paper-3").unwrap();
        let mut fleet = Fleet::new(&s.episode(0).unwrap().state, 0, Environment::default());
        for k in 0..=40 {
            fleet.poll(k * 50_000);
        }
        assert_eq!(fleet.stats().steps, 2);
        assert_eq!(fleet.judge().step, 2);
        // Where the recon truly is, not where its (noiseless here) telemetry says.
        assert_eq!(fleet.judge().recon.pos, fleet.vehicles[0].air.pos);
        assert!(fleet.outcome().is_none());
    }
}
