//! The mission environment: one episode of docs/spec.md at a time, stepped by the policy.
//!
//! Kinematics, exposure, track, dwell and the episode-end order come from
//! [`runtime::mission`]; observations from [`runtime::encode`]; the reward from
//! [`crate::reward`]. This module adds what only training needs: seeded episode draws,
//! the reward, the termination/truncation split, and per-episode statistics.
//!
//! Threats that change in flight fly as the episode's [`ThreatScene`] says: the rules judge
//! the truth ([`MissionState::after_move_in`]); after each move the UAVs' emitter sensor
//! listens ([`Knowledge::listen`]) and the observation is encoded from what is known
//! ([`Knowledge::view`]), never from an unsensed threat. A scene that does not change is
//! flown and observed exactly as before (the truth is the briefing).
//!
//! Both UAVs fly through the scenario's [`runtime::Airframe`] (`paper`: eq. 1 bit for bit;
//! an envelope: bank, roll, airspeed and acceleration limits); each UAV's bank lives in
//! the mission state (the observation reads it), the load factor of the last decision here.

use crate::reward::RewardConfig;
use runtime::airframe::FlightState;
use runtime::mission::{StepEvents, RING_KM};
use runtime::{Action, Airframe, Knowledge, MissionState, Observation, Outcome, ThreatScene};
use world::metrics::EpisodeStats;
use world::scenario::{Radar, Scenario, ScenarioError};

/// The result of one step.
#[derive(Clone, Copy, Debug)]
pub struct StepResult {
    /// Observation after the step (of the final state when the episode ended).
    pub obs: Observation,
    /// Reward for the step.
    pub reward: f32,
    /// The mission reached a terminal state (success or failure): no bootstrapping.
    pub terminated: bool,
    /// The episode hit the time limit: bootstrap from the value of `obs`.
    pub truncated: bool,
    /// Rule events of the step.
    pub events: StepEvents,
}

/// A mission environment over one scenario.
#[derive(Clone, Debug)]
pub struct Env {
    scenario: Scenario,
    reward: RewardConfig,
    state: MissionState,
    radars: Vec<Radar>,
    /// The threats with their rules (the truth the judge flies).
    scene: ThreatScene,
    /// What the crews know: the briefing plus the sensor's reports.
    knowledge: Knowledge,
    obs: Observation,
    stats: EpisodeStats,
    done: bool,
    /// Largest load factor of (recon, jammer) during the last decision (1 at the start).
    load_factor: [f32; 2],
}

impl Env {
    /// An environment over `scenario`, reset to episode `seed`.
    pub fn new(scenario: Scenario, reward: RewardConfig, seed: u64) -> Result<Env, ScenarioError> {
        let ep = scenario.episode(seed)?;
        let mut knowledge = Knowledge::briefed(&ep.scene, seed);
        let obs = observe(&ep.scene, &mut knowledge, &ep.state);
        Ok(Env {
            stats: EpisodeStats::start(seed, &ep.state),
            scenario,
            reward,
            state: ep.state,
            radars: ep.radars,
            scene: ep.scene,
            knowledge,
            obs,
            done: false,
            load_factor: [1.0; 2],
        })
    }

    /// Starts episode `seed` (its layout and jitter drawn from that seed alone).
    pub fn reset(&mut self, seed: u64) -> Result<Observation, ScenarioError> {
        let ep = self.scenario.episode(seed)?;
        self.knowledge = Knowledge::briefed(&ep.scene, seed);
        self.obs = observe(&ep.scene, &mut self.knowledge, &ep.state);
        self.stats = EpisodeStats::start(seed, &ep.state);
        self.state = ep.state;
        self.radars = ep.radars;
        self.scene = ep.scene;
        self.done = false;
        self.load_factor = [1.0; 2];
        Ok(self.obs)
    }

    /// Flies one decision. After the episode has ended, further steps change nothing and
    /// return the final observation with zero reward and the same end flags.
    pub fn step(&mut self, action: Action) -> StepResult {
        if self.done {
            let outcome = self.stats.outcome;
            return StepResult {
                obs: self.obs,
                reward: 0.0,
                terminated: outcome.is_some_and(|o| !o.is_truncation()),
                truncated: outcome.is_some_and(|o| o.is_truncation()),
                events: StepEvents {
                    recon_exposed: false,
                    jammer_exposed: false,
                    dwelled: false,
                    suppression: self.state.suppression,
                    outcome,
                },
            };
        }
        let before_recon = self.state.recon.pos;
        let before = self.needs_before().then(|| self.state.clone());
        let events = self.fly(action);
        self.obs = observe(&self.scene, &mut self.knowledge, &self.state);
        let terms = self.reward.terms(
            before.as_ref().unwrap_or(&self.state),
            &self.state,
            &self.obs,
            &events,
        );
        let reward = self.reward.total(&terms);
        self.stats
            .record(before_recon, &self.state, &events, reward, RING_KM);
        let (terminated, truncated) = match events.outcome {
            Some(o) => {
                self.done = true;
                (!o.is_truncation(), o.is_truncation())
            }
            None => (false, false),
        };
        StepResult {
            obs: self.obs,
            reward,
            terminated,
            truncated,
            events,
        }
    }

    /// Flies both UAVs one decision through the airframe, then applies the rules.
    fn fly(&mut self, action: Action) -> StepEvents {
        // Under `paper` this is `MissionState::apply(action.decode())` bit for bit:
        // `Airframe::advance` is `Uav::advance` of `Command::from_unit` of the same
        // sanitised components.
        let airframe = self.scenario.airframe;
        let a = action.sanitized().0;
        let s = &mut self.state;
        for (k, uav) in [&mut s.recon, &mut s.jammer].into_iter().enumerate() {
            let mut f = FlightState {
                uav: *uav,
                bank_rad: s.bank_rad[k],
            };
            self.load_factor[k] = airframe.advance(&mut f, a[2 * k], a[2 * k + 1]);
            *uav = f.uav;
            s.bank_rad[k] = f.bank_rad;
        }
        if self.scene.changes() {
            self.state.after_move_in(&self.scene)
        } else {
            self.state.after_move()
        }
    }

    /// The airframe both UAVs fly.
    pub fn airframe(&self) -> Airframe {
        self.scenario.airframe
    }

    /// Bank angles of (recon, jammer), rad (under `paper` the bank a coordinated turn at
    /// the implied rate would need).
    pub fn bank_rad(&self) -> [f32; 2] {
        self.state.bank_rad
    }

    /// Largest load factor of (recon, jammer) during the last decision (under `paper` the
    /// one implied by the turn: `sqrt(1 + (v dpsi / tau / g)^2)`).
    pub fn load_factor(&self) -> [f32; 2] {
        self.load_factor
    }

    fn needs_before(&self) -> bool {
        self.reward.approach == crate::reward::ApproachForm::Shaped
    }

    /// The current observation.
    pub fn observation(&self) -> Observation {
        self.obs
    }

    /// The mission state (for planners that know the map, and for plots).
    pub fn state(&self) -> &MissionState {
        &self.state
    }

    /// The radars of the current episode: every one, briefed or not, at its start centre
    /// (the truth: for a clairvoyant planner and for plots).
    pub fn radars(&self) -> &[Radar] {
        &self.radars
    }

    /// The episode's threats with their rules (the truth).
    pub fn scene(&self) -> &ThreatScene {
        &self.scene
    }

    /// What the crews know of the threats: the briefing plus the sensor's reports.
    pub fn knowledge(&self) -> &Knowledge {
        &self.knowledge
    }

    /// The mission as the crews know it (what the observation is encoded from): the state
    /// itself when the threats do not change.
    pub fn known_state(&self) -> MissionState {
        if self.scene.changes() {
            self.knowledge.view(&self.state)
        } else {
            self.state.clone()
        }
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Statistics of the current episode so far.
    pub fn stats(&self) -> &EpisodeStats {
        &self.stats
    }

    /// Whether the episode has ended.
    pub fn done(&self) -> bool {
        self.done
    }

    /// The outcome, once the episode has ended.
    pub fn outcome(&self) -> Option<Outcome> {
        self.stats.outcome
    }
}

/// Listens (when the threats change) and encodes what is known.
fn observe(scene: &ThreatScene, knowledge: &mut Knowledge, state: &MissionState) -> Observation {
    if scene.changes() {
        knowledge.listen(scene, state);
        runtime::encode(&knowledge.view(state))
    } else {
        runtime::encode(state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::scenario::Scenario;

    /// `name` without start jitter, under `paper` (the hand-computed cases are eq. 1's).
    fn exact(name: &str) -> Scenario {
        Scenario {
            jitter_km: 0.0,
            jitter_heading_deg: 0.0,
            airframe: Airframe::Paper,
            ..Scenario::by_name(name).unwrap()
        }
    }

    #[test]
    fn straight_flight_on_paper_3_is_detected_at_the_hand_computed_step() {
        // Zero jitter: both UAVs fly the diagonal y = x at 200 m/s (0.2 km per step).
        // The recon starts at (23, 23); the radar at (35, 40) is 5/sqrt 2 = 3.5355 km off
        // the line, its foot at (37.5, 37.5), 14.5 sqrt 2 = 20.506 km along the track.
        // The jammer, 3 sqrt 2 km behind, stays within 25 km of that radar all along
        // (its distance at the start is exactly 25 km), so the radar is suppressed:
        // effective radius 7.5 km, half chord sqrt(7.5^2 - 12.5) = 6.6144 km.
        // The recon is first strictly inside at 20.506 - 6.614 = 13.891 km, i.e. after
        // step 70 (13.8 km < 13.891 < 14.0 km), exposed from step 70 on: detected at 74.
        let mut env = Env::new(exact("paper-3"), RewardConfig::default(), 0).unwrap();
        let straight = Action([0.0, 1.0, 0.0, 1.0]);
        let mut first_exposed = None;
        let mut steps = 0;
        loop {
            let r = env.step(straight);
            steps += 1;
            if r.events.recon_exposed && first_exposed.is_none() {
                first_exposed = Some(steps);
            }
            if r.terminated || r.truncated {
                break;
            }
        }
        assert_eq!(first_exposed, Some(70));
        assert_eq!(env.outcome(), Some(Outcome::ReconDetected));
        assert_eq!(steps, 74);
        assert_eq!(env.stats().steps, 74);
        assert_eq!(env.stats().exposed_steps, 5);
    }

    #[test]
    fn timeout_is_a_truncation_and_failures_terminate() {
        // Circle at minimum speed, full turn: never leaves the start area -> timeout.
        let mut env = Env::new(exact("paper-1"), RewardConfig::default(), 0).unwrap();
        let circle = Action([1.0, -1.0, -1.0, -1.0]);
        let mut last = env.step(circle);
        while !(last.terminated || last.truncated) {
            last = env.step(circle);
        }
        assert!(last.truncated && !last.terminated);
        assert_eq!(env.outcome(), Some(Outcome::Timeout));
        assert_eq!(env.stats().steps, runtime::mission::MAX_STEPS);
        // Stepping after the end changes nothing.
        let again = env.step(circle);
        assert_eq!(again.reward, 0.0);
        assert!(again.truncated);
        assert_eq!(env.stats().steps, runtime::mission::MAX_STEPS);
    }

    #[test]
    fn same_seed_same_episode() {
        let s = Scenario::by_name("random-3").unwrap();
        let run = |seed| {
            let mut env = Env::new(s.clone(), RewardConfig::default(), seed).unwrap();
            let mut total = 0.0;
            for k in 0..200 {
                let a = Action([((k as f32) * 0.1).sin(), 0.5, 0.1, 1.0]);
                let r = env.step(a);
                total += r.reward;
                if r.terminated || r.truncated {
                    break;
                }
            }
            (total, env.state().recon.pos, env.stats().outcome)
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5).1, run(6).1);
    }

    #[test]
    fn a_popup_radar_is_not_observed_until_its_sensor_report_and_then_it_is() {
        use runtime::observation::layout::{ENTITIES, ENTITY_PRESENT};
        let present = |o: &Observation| {
            (0..ENTITIES.count)
                .filter(|&k| o.get(ENTITIES.slot(k, &ENTITY_PRESENT))[0] == 1.0)
                .count()
        };
        // A briefed radar off the diagonal, a pop-up on it that switches on at 25 km.
        let text = "[start]\njitter_km = 0.0\njitter_heading_deg = 0.0\n\
                    [[radar]]\nx_km = 70.0\ny_km = 30.0\n\
                    [[radar]]\nx_km = 50.0\ny_km = 50.0\nbriefed = false\nactive_within_km = 25.0\n";
        let s = Scenario::from_toml_str(text, "popup.toml", "popup").unwrap();
        let mut env = Env::new(s, RewardConfig::default(), 3).unwrap();
        let briefed = 2; // the SAM and one radar
        let all = env.radars().len() + 1;
        assert!(all > briefed);
        assert_eq!(present(&env.observation()), briefed);
        let mut heard_at = None;
        // Fly straight at the target: the pop-ups switch on and are heard on the way.
        for _ in 0..400 {
            let r = env.step(Action([
                crate::pilot::steer_toward(&env.state().recon, env.state().target),
                1.0,
                crate::pilot::steer_toward(&env.state().jammer, env.state().target),
                1.0,
            ]));
            let known = env.knowledge().reports();
            let seen = present(&r.obs);
            // Never more observed than known; never an unsensed threat.
            assert_eq!(seen, env.known_state().threats.all().len());
            if known > 0 && heard_at.is_none() {
                heard_at = Some(env.state().step);
                assert!(seen > briefed);
                // Heard on switching on: 25 km from the pop-up, inside the 30 km range.
                let d = env.state().recon.pos.dist(runtime::Vec2::new(50.0, 50.0));
                assert!((24.0..=25.0).contains(&d), "{d}");
            } else if known == 0 {
                assert_eq!(seen, briefed);
            }
            if env.done() {
                break;
            }
        }
        assert!(heard_at.is_some(), "a pop-up was heard");
    }
}
