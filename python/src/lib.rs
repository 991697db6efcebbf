//! `recon_jammer._core`: the mission environment of the `trainer` crate for Python.
//!
//! - [`PyEnv`]: one `trainer::env::Env` (the Gymnasium env of `recon_jammer.env` wraps it),
//!   recording its tracks for `render()`.
//! - [`PyVecEnv`]: a batch of envs stepped in Rust in one call, the GIL released, on rayon
//!   threads, next-step autoreset (Gymnasium 1.x's default).
//! - [`export_mlp`]: an MLP from Python arrays through `trainer::export` to a model blob.
//! - [`PyBlobPolicy`] and [`reference_episode`]: the runtime's policy and the trainer's own
//!   episode loop, for tests that compare the binding with the Rust env step by step.

use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use plotters::prelude::*;
use pyo3::exceptions::{PyIOError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use runtime::action::ACTION_DIM;
use runtime::model::Quantization;
use runtime::{Action, Observation, Outcome, Vec2, OBS_DIM};
use std::path::PathBuf;
use trainer::checkpoint::PolicySnapshot;
use trainer::env::Env;
use trainer::eval::final_stats;
use trainer::nn::{Dense, Mlp};
use trainer::reward::{RewardConfig, RewardFileError};
use world::metrics::EpisodeStats;
use world::scenario::Scenario;

fn value_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The reward constants: a JSON object (a dict from Python, keys of the `[reward]` table),
/// or a TOML file (the `[reward]` table of a training config, or a bare table, as
/// `trainer eval --config` reads it), or the defaults. Validated like a training config.
fn reward_config(json: Option<&str>, path: Option<&str>) -> PyResult<RewardConfig> {
    let cfg = match (json, path) {
        (Some(j), _) => serde_json::from_str::<RewardConfig>(j)
            .map_err(|e| value_err(format!("reward: {e}")))?,
        // Read (capped, regular files only) and validated as `trainer eval --config` does.
        (None, Some(p)) => RewardConfig::from_file(p.as_ref()).map_err(|e| match e {
            RewardFileError::File(_) => PyIOError::new_err(e.to_string()),
            e => value_err(e),
        })?,
        (None, None) => RewardConfig::default(),
    };
    cfg.validate().map_err(value_err)?;
    Ok(cfg)
}

/// The scenario `arg` names, flown with `airframe` (`paper` or `fixed-wing`) when given,
/// else with the scenario file's own (docs/spec.md section 2a).
fn scenario_flown(arg: &str, airframe: Option<&str>) -> PyResult<Scenario> {
    let mut sc = Scenario::resolve(arg).map_err(value_err)?;
    if let Some(name) = airframe {
        sc.airframe = world::airframe::by_name(name).map_err(value_err)?;
    }
    Ok(sc)
}

fn scenario(arg: &str) -> PyResult<Scenario> {
    scenario_flown(arg, None)
}

/// Outcome as a small integer (the index in `Outcome::ALL`), -1 while running.
fn outcome_code(o: Option<Outcome>) -> i8 {
    o.and_then(|o| Outcome::ALL.iter().position(|&x| x == o))
        .map_or(-1, |i| i as i8)
}

/// The names of the outcomes, indexed by [`outcome_code`].
#[pyfunction]
fn outcome_names() -> Vec<&'static str> {
    Outcome::ALL.iter().map(|o| o.name()).collect()
}

/// The observation layout table (`runtime::observation::LAYOUT`), one dict per feature
/// of each group repetition, in index order: `name` (`group.feature`, or
/// `group[k].feature` in a repeated group), `group`, `slot` (`k`, or None), `feature`,
/// `offset`, `width`, `low`, `high`, `scale`, `unit` (`km`, `m/s`, `steps`, `flag` or
/// `""` for a pure number), `since` (the encoder version that added it) and `meaning`.
#[pyfunction]
fn observation_layout<'py>(py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
    runtime::observation::LAYOUT
        .slots()
        .map(|p| {
            let (g, f) = (p.group, p.feature);
            let d = PyDict::new(py);
            let repeated = g.count > 1;
            let name = if repeated {
                format!("{}[{}].{}", g.name, p.k, f.name)
            } else {
                format!("{}.{}", g.name, f.name)
            };
            d.set_item("name", name)?;
            d.set_item("group", g.name)?;
            d.set_item("slot", repeated.then_some(p.k))?;
            d.set_item("feature", f.name)?;
            d.set_item("offset", p.slot.start)?;
            d.set_item("width", p.slot.width)?;
            d.set_item("low", f.range.0)?;
            d.set_item("high", f.range.1)?;
            d.set_item("scale", f.scale)?;
            d.set_item("unit", f.unit.symbol())?;
            d.set_item("since", g.since)?;
            d.set_item("meaning", f.meaning)?;
            Ok(d)
        })
        .collect()
}

/// The input width of a policy trained against observation encoder `version`
/// (`runtime::observation::input_dim`: the prefix of the observation it reads), or None.
#[pyfunction]
fn observation_dim(version: u16) -> Option<usize> {
    runtime::observation::input_dim(version)
}

/// `(low, high)` of every observation feature (`runtime::observation::bounds`).
#[pyfunction]
fn observation_bounds<'py>(
    py: Python<'py>,
) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
    let b = runtime::observation::bounds();
    let lo: Vec<f32> = b.iter().map(|x| x.0).collect();
    let hi: Vec<f32> = b.iter().map(|x| x.1).collect();
    (lo.into_pyarray(py), hi.into_pyarray(py))
}

fn action_of(a: &[f32]) -> PyResult<Action> {
    if a.len() != ACTION_DIM {
        return Err(value_err(format!(
            "action has {} components, expected {ACTION_DIM}",
            a.len()
        )));
    }
    let mut x = [0.0; ACTION_DIM];
    x.copy_from_slice(a);
    Ok(Action(x))
}

fn obs_array<'py>(py: Python<'py>, o: &Observation) -> Bound<'py, PyArray1<f32>> {
    PyArray1::from_slice(py, &o.0)
}

fn stats_dict<'py>(py: Python<'py>, s: &EpisodeStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("seed", s.seed)?;
    d.set_item("steps", s.steps)?;
    d.set_item("exposed_steps", s.exposed_steps)?;
    d.set_item("ring_steps", s.ring_steps)?;
    d.set_item("jammer_exposed_steps", s.jammer_exposed_steps)?;
    d.set_item("recon_path_km", s.recon_path_km)?;
    d.set_item("fl_km", s.fl_km)?;
    d.set_item("episode_return", s.episode_return)?;
    d.set_item("outcome", s.outcome.map(|o| o.name()))?;
    d.set_item("shortest_safe_km", s.shortest_safe_km)?;
    Ok(d)
}

/// One mission environment (`trainer::env::Env`).
#[pyclass(module = "recon_jammer._core", name = "Env")]
struct PyEnv {
    env: Env,
    seed: u64,
    start: Vec2,
    record: bool,
    recon: Vec<Vec2>,
    jammer: Vec<Vec2>,
    exposed: Vec<Vec2>,
}

impl PyEnv {
    fn restart_tracks(&mut self) {
        self.start = self.env.state().recon.pos;
        self.recon.clear();
        self.jammer.clear();
        self.exposed.clear();
        if self.record {
            self.recon.push(self.env.state().recon.pos);
            self.jammer.push(self.env.state().jammer.pos);
        }
    }

    fn trajectory(&self) -> trainer::plot::Trajectory {
        let sc = self.env.scenario();
        trainer::plot::Trajectory {
            scenario: sc.name.clone(),
            seed: self.seed,
            radars: self.env.radars().to_vec(),
            target: sc.target,
            sam_radius_km: sc.sam_radius_km,
            recon: self.recon.clone(),
            jammer: self.jammer.clone(),
            exposed: self.exposed.clone(),
            outcome: self.env.outcome(),
            steps: self.env.stats().steps,
        }
    }
}

#[pymethods]
impl PyEnv {
    /// `scenario`: a name or `.toml` path (as `trainer --scenario`); reward from
    /// `reward_json` (an object of `[reward]` keys) or `reward_path` (TOML); `record` keeps
    /// the tracks for `render_rgb`; `airframe` (`paper`, `fixed-wing`) overrides the
    /// scenario's.
    #[new]
    #[pyo3(signature = (scenario, reward_json=None, reward_path=None, record=false, airframe=None))]
    fn new(
        scenario: &str,
        reward_json: Option<&str>,
        reward_path: Option<&str>,
        record: bool,
        airframe: Option<&str>,
    ) -> PyResult<Self> {
        let sc = self::scenario_flown(scenario, airframe)?;
        let reward = reward_config(reward_json, reward_path)?;
        let env = Env::new(sc, reward, 0).map_err(value_err)?;
        let mut e = PyEnv {
            env,
            seed: 0,
            start: Vec2::new(0.0, 0.0),
            record,
            recon: Vec::new(),
            jammer: Vec::new(),
            exposed: Vec::new(),
        };
        e.restart_tracks();
        Ok(e)
    }

    /// Starts episode `seed` (episode `i` of `trainer eval --seed S` is seed `S + i`).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let obs = self.env.reset(seed).map_err(value_err)?;
        self.seed = seed;
        self.restart_tracks();
        Ok(obs_array(py, &obs))
    }

    /// One decision: `(obs, reward, terminated, truncated, info)`. `info` holds the step's
    /// events; at the end also `outcome`, `is_success` and `metrics` (the episode's
    /// statistics as `trainer eval` computes them).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f32,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let a = match action.as_slice() {
            Ok(s) => action_of(s)?,
            Err(_) => action_of(&action.as_array().to_vec())?,
        };
        let was_done = self.env.done();
        let r = self.env.step(a);
        if self.record && !was_done {
            self.recon.push(self.env.state().recon.pos);
            self.jammer.push(self.env.state().jammer.pos);
            if r.events.recon_exposed {
                self.exposed.push(self.env.state().recon.pos);
            }
        }
        let info = PyDict::new(py);
        info.set_item(pyo3::intern!(py, "recon_exposed"), r.events.recon_exposed)?;
        info.set_item(pyo3::intern!(py, "jammer_exposed"), r.events.jammer_exposed)?;
        info.set_item(pyo3::intern!(py, "dwelled"), r.events.dwelled)?;
        if r.terminated || r.truncated {
            let s = final_stats(&self.env, self.start);
            info.set_item("outcome", s.outcome.map(|o| o.name()))?;
            info.set_item("is_success", s.outcome == Some(Outcome::Success))?;
            info.set_item("metrics", stats_dict(py, &s)?)?;
        }
        Ok((
            obs_array(py, &r.obs),
            r.reward,
            r.terminated,
            r.truncated,
            info,
        ))
    }

    /// The current observation.
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        obs_array(py, &self.env.observation())
    }

    /// The scenario's name.
    #[getter]
    fn scenario_name(&self) -> String {
        self.env.scenario().name.clone()
    }

    /// The current episode's seed.
    #[getter]
    fn episode_seed(&self) -> u64 {
        self.seed
    }

    /// Whether the episode has ended.
    fn done(&self) -> bool {
        self.env.done()
    }

    /// The episode's statistics so far (final ones once it has ended).
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        stats_dict(py, &final_stats(&self.env, self.start))
    }

    /// Recon and jammer positions `(x, y)` in km and headings in rad: `[[x, y, psi] * 2]`.
    fn uav_states(&self) -> [[f32; 3]; 2] {
        let s = self.env.state();
        [
            [s.recon.pos.x, s.recon.pos.y, s.recon.psi],
            [s.jammer.pos.x, s.jammer.pos.y, s.jammer.psi],
        ]
    }

    /// The episode so far drawn by the trainer's figure code (`trainer::plot::draw_on`, the
    /// figure of `trainer plot`) into an RGB array of shape `(height, width, 3)`.
    #[pyo3(signature = (width=600, height=600))]
    fn render_rgb<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if !self.record {
            return Err(value_err("render: the env was made without record=True"));
        }
        if !(64..=4096).contains(&width) || !(64..=4096).contains(&height) {
            return Err(value_err("render: width and height must be in 64..=4096"));
        }
        let t = self.trajectory();
        let mut buf = vec![255u8; (width * height * 3) as usize];
        py.allow_threads(|| -> Result<(), String> {
            let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
            trainer::plot::draw_on(&root, &t, &trainer::plot::title(&t)).map_err(|e| e.0)?;
            root.present().map_err(|e| e.to_string())
        })
        .map_err(value_err)?;
        let arr = Array2::from_shape_vec(((height * width) as usize, 3), buf)
            .map_err(value_err)?
            .into_pyarray(py);
        arr.reshape([height as usize, width as usize, 3])
    }
}

/// One sub-environment of the vector env.
struct Slot {
    env: Env,
    /// Seed of the sub-env's first episode; episode `k` is `first + k * num_envs`.
    first: u64,
    /// Episodes started since the last reset (0 for the first).
    k: u64,
    /// The episode ended at the previous step: this step resets it (next-step autoreset).
    pending: bool,
}

/// What one sub-env's step produced besides its observation.
#[derive(Clone, Copy, Default)]
struct Out {
    reward: f32,
    terminated: bool,
    truncated: bool,
    outcome: i8,
    steps: u32,
    ret: f32,
    seed: u64,
}

/// Sub-envs per rayon task (below this count the batch is stepped on one thread).
const CHUNK: usize = 128;

/// A batch of envs stepped together in Rust (next-step autoreset).
#[pyclass(module = "recon_jammer._core", name = "VecEnv")]
struct PyVecEnv {
    slots: Vec<Slot>,
    obs: Vec<f32>,
    out: Vec<Out>,
}

impl PyVecEnv {
    fn seed_of(s: &Slot, n: u64) -> u64 {
        s.first.wrapping_add(s.k.wrapping_mul(n))
    }
}

fn step_chunk(slots: &mut [Slot], obs: &mut [f32], out: &mut [Out], actions: &[f32], n: u64) {
    for (i, ((s, o), r)) in slots
        .iter_mut()
        .zip(obs.chunks_exact_mut(OBS_DIM))
        .zip(out.iter_mut())
        .enumerate()
    {
        *r = Out {
            outcome: -1,
            ..Out::default()
        };
        if s.pending {
            s.pending = false;
            s.k += 1;
            let seed = PyVecEnv::seed_of(s, n);
            // Every seed of a scenario that drew its first episode draws (the scenario's
            // layout search is bounded); should one fail, the sub-env keeps its state.
            let ob = s.env.reset(seed).unwrap_or_else(|_| s.env.observation());
            o.copy_from_slice(&ob.0);
            r.seed = seed;
            continue;
        }
        let mut a = [0.0; ACTION_DIM];
        a.copy_from_slice(&actions[i * ACTION_DIM..(i + 1) * ACTION_DIM]);
        let st = s.env.step(Action(a));
        o.copy_from_slice(&st.obs.0);
        r.reward = st.reward;
        r.terminated = st.terminated;
        r.truncated = st.truncated;
        r.seed = PyVecEnv::seed_of(s, n);
        if st.terminated || st.truncated {
            s.pending = true;
            r.outcome = outcome_code(s.env.outcome());
            r.steps = s.env.stats().steps;
            r.ret = s.env.stats().episode_return;
        }
    }
}

#[pymethods]
impl PyVecEnv {
    /// `num_envs` envs over one scenario and reward (as [`PyEnv::new`]).
    #[new]
    #[pyo3(signature = (scenario, num_envs, reward_json=None, reward_path=None, airframe=None))]
    fn new(
        scenario: &str,
        num_envs: usize,
        reward_json: Option<&str>,
        reward_path: Option<&str>,
        airframe: Option<&str>,
    ) -> PyResult<Self> {
        if num_envs == 0 || num_envs > 1 << 20 {
            return Err(value_err("num_envs must be in 1..=1048576"));
        }
        let sc = self::scenario_flown(scenario, airframe)?;
        let reward = reward_config(reward_json, reward_path)?;
        let env = Env::new(sc, reward, 0).map_err(value_err)?;
        let slots = (0..num_envs)
            .map(|_| Slot {
                env: env.clone(),
                first: 0,
                k: 0,
                pending: false,
            })
            .collect();
        Ok(PyVecEnv {
            slots,
            obs: vec![0.0; num_envs * OBS_DIM],
            out: vec![Out::default(); num_envs],
        })
    }

    /// Number of sub-envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// Resets the sub-envs whose `mask` is true (all when `mask` is None): sub-env `i`
    /// starts episode `seeds[i]`, and its `k`-th autoreset episode is
    /// `seeds[i] + k * num_envs`. Returns all observations `(num_envs, OBS_DIM)` and the
    /// episode seeds.
    #[pyo3(signature = (seeds, mask=None))]
    #[allow(clippy::type_complexity)]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<u64>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<u64>>)> {
        let n = self.slots.len();
        if seeds.len() != n || mask.as_ref().is_some_and(|m| m.len() != n) {
            return Err(value_err(format!(
                "reset: expected {n} seeds (and mask entries)"
            )));
        }
        for (i, s) in self.slots.iter_mut().enumerate() {
            if mask.as_ref().is_some_and(|m| !m[i]) {
                continue;
            }
            let ob = s.env.reset(seeds[i]).map_err(value_err)?;
            s.first = seeds[i];
            s.k = 0;
            s.pending = false;
            self.obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&ob.0);
        }
        let cur: Vec<u64> = self
            .slots
            .iter()
            .map(|s| Self::seed_of(s, n as u64))
            .collect();
        let obs = PyArray1::from_slice(py, &self.obs).reshape([n, OBS_DIM])?;
        Ok((obs, cur.into_pyarray(py)))
    }

    /// Steps every sub-env with its row of `actions` `(num_envs, 4)`, in Rust without the
    /// GIL. A sub-env whose episode ended at the previous step is reset instead (its
    /// action ignored, reward 0, both flags false). Returns `(obs, reward, terminated,
    /// truncated, outcome, episode_steps, episode_return, episode_seed)`; `outcome` is
    /// -1 unless the episode ended at this step (then the index in `outcome_names()`, and
    /// `episode_steps`, `episode_return` are the finished episode's).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<i8>>,
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyArray1<u64>>,
    )> {
        let n = self.slots.len();
        if actions.shape() != [n, ACTION_DIM] {
            return Err(value_err(format!(
                "actions have shape {:?}, expected ({n}, {ACTION_DIM})",
                actions.shape()
            )));
        }
        let owned;
        let acts: &[f32] = match actions.as_slice() {
            Ok(s) => s,
            Err(_) => {
                owned = actions.as_array().iter().copied().collect::<Vec<f32>>();
                &owned
            }
        };
        let (slots, obs, out) = (&mut self.slots, &mut self.obs, &mut self.out);
        py.allow_threads(|| {
            if n <= CHUNK {
                step_chunk(slots, obs, out, acts, n as u64);
            } else {
                slots
                    .par_chunks_mut(CHUNK)
                    .zip(obs.par_chunks_mut(CHUNK * OBS_DIM))
                    .zip(out.par_chunks_mut(CHUNK))
                    .zip(acts.par_chunks(CHUNK * ACTION_DIM))
                    .for_each(|(((s, o), r), a)| step_chunk(s, o, r, a, n as u64));
            }
        });
        let o = PyArray1::from_slice(py, &self.obs).reshape([n, OBS_DIM])?;
        let out = &self.out;
        Ok((
            o,
            PyArray1::from_iter(py, out.iter().map(|r| r.reward)),
            PyArray1::from_iter(py, out.iter().map(|r| r.terminated)),
            PyArray1::from_iter(py, out.iter().map(|r| r.truncated)),
            PyArray1::from_iter(py, out.iter().map(|r| r.outcome)),
            PyArray1::from_iter(py, out.iter().map(|r| r.steps)),
            PyArray1::from_iter(py, out.iter().map(|r| r.ret)),
            PyArray1::from_iter(py, out.iter().map(|r| r.seed)),
        ))
    }
}

fn quantization(q: &str) -> PyResult<Quantization> {
    match q {
        "int8" => Ok(Quantization::Int8),
        "none" | "f32" => Ok(Quantization::F32),
        _ => Err(value_err(format!(
            "quantize must be \"int8\" or \"none\", not {q:?}"
        ))),
    }
}

/// Exports an MLP (tanh after every layer but the last) as a runtime model blob through
/// `trainer::export` (the code of `trainer export`), written atomically to `out`.
/// `weights[k]` has shape `(outputs, inputs)` (PyTorch's `Linear.weight`), `biases[k]`
/// `(outputs,)`. int8 calibration: `calibration_obs` rows, or else `calibration_count`
/// observations recorded as `trainer export --calibration-obs` records them (0: plain
/// rounding). Returns the blob's size in bytes.
#[pyfunction]
#[pyo3(signature = (weights, biases, log_std, out, quantize, calibration_obs=None, calibration_count=0, format_version=runtime::model::format::FORMAT_VERSION))]
#[allow(clippy::too_many_arguments)]
fn export_mlp(
    py: Python<'_>,
    weights: Vec<PyReadonlyArray2<'_, f32>>,
    biases: Vec<PyReadonlyArray1<'_, f32>>,
    log_std: Vec<f32>,
    out: PathBuf,
    quantize: &str,
    calibration_obs: Option<PyReadonlyArray2<'_, f32>>,
    calibration_count: usize,
    format_version: u16,
) -> PyResult<usize> {
    let q = quantization(quantize)?;
    let max_obs = trainer::export::MAX_RECORDED_OBS;
    if calibration_count > max_obs {
        return Err(value_err(format!(
            "calibration_obs {calibration_count}: at most {max_obs} observations"
        )));
    }
    if weights.len() != biases.len() {
        return Err(value_err(format!(
            "{} weight matrices and {} bias vectors",
            weights.len(),
            biases.len()
        )));
    }
    let layers = weights
        .iter()
        .zip(&biases)
        .map(|(w, b)| {
            let sh = w.shape();
            Dense {
                inputs: sh[1],
                outputs: sh[0],
                weights: w.as_array().iter().copied().collect(),
                bias: b.as_array().iter().copied().collect(),
            }
        })
        .collect();
    let snap = PolicySnapshot::new(&Mlp { layers }, &log_std);
    trainer::export::check_shape(&snap.actor, OBS_DIM).map_err(value_err)?;
    let calib: Vec<Observation> = match &calibration_obs {
        Some(c) if q == Quantization::Int8 => {
            if c.shape()[1] != OBS_DIM {
                return Err(value_err(format!(
                    "calibration_obs has {} columns, expected {OBS_DIM}",
                    c.shape()[1]
                )));
            }
            c.as_array()
                .rows()
                .into_iter()
                .map(|r| {
                    let mut o = [0.0; OBS_DIM];
                    o.iter_mut().zip(r.iter()).for_each(|(d, s)| *d = *s);
                    Observation(o)
                })
                .collect()
        }
        None if q == Quantization::Int8 && calibration_count > 0 => {
            let scen = trainer::export::CHECK_SCENARIOS
                .iter()
                .map(|n| Scenario::by_name(n))
                .collect::<Result<Vec<_>, _>>()
                .map_err(value_err)?;
            py.allow_threads(|| {
                trainer::export::record_observations(&snap.actor, &scen, calibration_count, 1000)
            })
            .map_err(value_err)?
        }
        _ => Vec::new(),
    };
    let blob = py
        .allow_threads(|| trainer::export::export_blob_as(&snap, q, &calib, format_version))
        .map_err(value_err)?;
    world::files::write_atomic(&out, &blob)
        .map_err(|e| PyIOError::new_err(format!("writing {}: {e}", out.display())))?;
    Ok(blob.len())
}

/// A model blob run by `runtime::Policy` (exactly as the mission computer runs it).
#[pyclass(module = "recon_jammer._core", name = "BlobPolicy")]
struct PyBlobPolicy {
    bytes: Vec<u8>,
}

#[pymethods]
impl PyBlobPolicy {
    /// Loads and validates the blob at `path`.
    #[new]
    fn new(path: PathBuf) -> PyResult<Self> {
        let bytes = world::files::read_capped(&path, world::files::MAX_BLOB_BYTES)
            .map_err(|e| PyIOError::new_err(e.to_string()))?;
        runtime::Policy::from_bytes(&bytes).map_err(value_err)?;
        Ok(PyBlobPolicy { bytes })
    }

    /// Actions `(n, 4)` for observations `(n, OBS_DIM)` (a blob trained against an earlier
    /// observation encoder reads its version's first `observation_dim(version)` columns).
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if obs.shape()[1] != OBS_DIM {
            return Err(value_err(format!(
                "observations must have {OBS_DIM} columns"
            )));
        }
        let p = runtime::Policy::from_bytes(&self.bytes).map_err(value_err)?;
        let mut out = Vec::with_capacity(obs.shape()[0] * ACTION_DIM);
        for r in obs.as_array().rows() {
            let mut o = [0.0; OBS_DIM];
            o.iter_mut().zip(r.iter()).for_each(|(d, s)| *d = *s);
            out.extend_from_slice(&p.act(&Observation(o)).0);
        }
        let n = obs.shape()[0];
        PyArray1::from_vec(py, out).reshape([n, ACTION_DIM])
    }
}

/// Flies episode `seed` with a `trainer --policy` (`straight`, `planner`, `.ckpt`, `.bin`)
/// through the trainer's own loop (`trainer::env::Env`, as `trainer eval` flies it) and
/// returns every step: `obs` `(T + 1, OBS_DIM)`, `actions` `(T, 4)`, `rewards`, `terminated`,
/// `truncated` `(T,)`, and `metrics` (the episode's statistics).
#[pyfunction]
#[pyo3(signature = (scenario, policy, seed, reward_json=None, reward_path=None))]
fn reference_episode<'py>(
    py: Python<'py>,
    scenario: &str,
    policy: &str,
    seed: u64,
    reward_json: Option<&str>,
    reward_path: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = self::scenario(scenario)?;
    let reward = reward_config(reward_json, reward_path)?;
    let make = trainer::policies::resolve(policy).map_err(value_err)?;
    let mut env = Env::new(sc, reward, seed).map_err(value_err)?;
    let start = env.state().recon.pos;
    let mut pilot = make();
    pilot.reset(&env);
    let (mut obs, mut acts, mut rew, mut term, mut trunc) =
        (env.observation().0.to_vec(), vec![], vec![], vec![], vec![]);
    while !env.done() {
        let a = pilot.act(&env);
        let r = env.step(a);
        obs.extend_from_slice(&r.obs.0);
        acts.extend_from_slice(&a.0);
        rew.push(r.reward);
        term.push(r.terminated);
        trunc.push(r.truncated);
    }
    let t = rew.len();
    let d = PyDict::new(py);
    d.set_item(
        "obs",
        PyArray1::from_vec(py, obs).reshape([t + 1, OBS_DIM])?,
    )?;
    d.set_item(
        "actions",
        PyArray1::from_vec(py, acts).reshape([t, ACTION_DIM])?,
    )?;
    d.set_item("rewards", rew.into_pyarray(py))?;
    d.set_item("terminated", term.into_pyarray(py))?;
    d.set_item("truncated", trunc.into_pyarray(py))?;
    d.set_item("metrics", stats_dict(py, &final_stats(&env, start))?)?;
    Ok(d)
}

/// The observation encoder version of this build.
#[pyfunction]
fn encoder_version() -> u16 {
    runtime::ENCODER_VERSION
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEnv>()?;
    m.add_class::<PyVecEnv>()?;
    m.add_class::<PyBlobPolicy>()?;
    m.add_function(wrap_pyfunction!(outcome_names, m)?)?;
    m.add_function(wrap_pyfunction!(observation_bounds, m)?)?;
    m.add_function(wrap_pyfunction!(observation_layout, m)?)?;
    m.add_function(wrap_pyfunction!(observation_dim, m)?)?;
    m.add_function(wrap_pyfunction!(export_mlp, m)?)?;
    m.add_function(wrap_pyfunction!(reference_episode, m)?)?;
    m.add_function(wrap_pyfunction!(encoder_version, m)?)?;
    m.add("OBS_DIM", OBS_DIM)?;
    m.add("ACTION_DIM", ACTION_DIM)?;
    m.add("MAX_STEPS", runtime::mission::MAX_STEPS)?;
    Ok(())
}
