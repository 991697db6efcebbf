//! Model export: a [`PolicySnapshot`] in, a runtime model blob out (format version 3 by
//! default, 1 or 2 on request; `docs/model-format.md`), plus the host-side checks that
//! go with it: int8-vs-f32 parity over observations recorded from evaluation episodes, and
//! test vectors for the firmware.
//!
//! Quantisation (`Quantization::Int8`), per layer and output channel `o`:
//!
//! - weight scale `s[o] = max(max_j |W[o][j]| / 127, |b[o]| * 2^-18, 2^-30)` (the second
//!   term keeps the int32 bias within ±2^30, the third keeps an all-zero row valid);
//! - weights `q[o][j] = round(W[o][j] / s[o])` in `-127..=127` (symmetric, no zero point);
//! - bias `bq[o] = round(b[o] * 4096 / s[o])` (units of the accumulator: the inputs are
//!   Q4.12, so one accumulator step is `s[o] * 2^-12`), plus `0.5 / s[o]` in hidden layers
//!   (half a Q4.12 step: the runtime's requantisation truncates);
//! - hidden layers: requantisation multiplier `m[o] = round(s[o] * 2^shift[o])` normalised
//!   into `[2^30, 2^31)`, `shift` in 32..=63: the runtime computes
//!   `z = floor(acc * m * 2^-shift)`, the pre-activation in Q4.12, and applies a table tanh.

use crate::checkpoint::PolicySnapshot;
use crate::env::Env;
use crate::nn::quant::weight_scale;
use crate::nn::{Dense, Mlp};
use crate::reward::RewardConfig;
use rand::{Rng, SeedableRng};
use runtime::action::ACTION_DIM;
use runtime::model::format::{self, WeightLayout, ACT_FRAC_BITS, WIRE_MAX_DIMS};
use runtime::model::{
    Activation, Header, LayerRecord, Policy, Quantization, MAX_LAYERS, MAX_WIDTH,
};
use runtime::observation::input_dim;
use runtime::{Action, Observation, ENCODER_VERSION, OBS_DIM};
use world::scenario::Scenario;

/// Why a snapshot could not be exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The snapshot was trained against another observation encoder.
    #[error("snapshot uses observation encoder {found}, this build reads 1 to {ENCODER_VERSION}")]
    EncoderVersion {
        /// The snapshot's version.
        found: u16,
    },
    /// The actor does not fit the runtime or is inconsistent.
    #[error("actor shape: {0}")]
    Shape(String),
    /// A weight or bias is NaN or infinite (or too large to quantise).
    #[error("layer {layer}: {what}")]
    Value {
        /// Layer index.
        layer: usize,
        /// What is wrong.
        what: String,
    },
    /// A format version the exporter does not write.
    #[error("format version {0} is not one this build writes ({} to {})", format::SUPPORTED_VERSIONS[0], format::FORMAT_VERSION)]
    FormatVersion(u16),
    /// The blob written does not load (a bug in the exporter; never expected).
    #[error("the written blob does not load: {0}")]
    SelfCheck(runtime::LoadError),
}

/// Checks that `mlp` is an actor the runtime can run: `inputs` inputs (the width of its
/// encoder version), `ACTION_DIM` outputs, 1..=`MAX_LAYERS` layers of width <=
/// `MAX_WIDTH`, consistent shapes.
pub fn check_shape(mlp: &Mlp, inputs: usize) -> Result<(), ExportError> {
    let n = mlp.layers.len();
    if n == 0 || n > MAX_LAYERS {
        return Err(ExportError::Shape(format!(
            "{n} layers, the runtime runs 1 to {MAX_LAYERS}"
        )));
    }
    if mlp.inputs() != inputs || mlp.outputs() != ACTION_DIM {
        return Err(ExportError::Shape(format!(
            "{} inputs and {} outputs, expected {inputs} and {ACTION_DIM}",
            mlp.inputs(),
            mlp.outputs()
        )));
    }
    let mut prev = inputs;
    for (k, l) in mlp.layers.iter().enumerate() {
        if l.inputs != prev
            || l.weights.len() != l.inputs * l.outputs
            || l.bias.len() != l.outputs
            || l.outputs == 0
            || l.outputs > MAX_WIDTH
        {
            return Err(ExportError::Shape(format!(
                "layer {k}: {}x{} with {} weights and {} biases (previous width {prev}, max width {MAX_WIDTH})",
                l.outputs,
                l.inputs,
                l.weights.len(),
                l.bias.len()
            )));
        }
        if l.weights.iter().chain(&l.bias).any(|v| !v.is_finite()) {
            return Err(ExportError::Value {
                layer: k,
                what: "non-finite weight or bias".into(),
            });
        }
        prev = l.outputs;
    }
    Ok(())
}

/// The per-channel quantisation of one layer (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct QuantLayer {
    /// int8 weights, row-major (the blob stores them in its version's
    /// `runtime::model::format::WeightLayout`).
    pub weights: Vec<i8>,
    /// int32 biases.
    pub bias: Vec<i32>,
    /// Weight scales.
    pub scales: Vec<f32>,
    /// Requantisation `(multiplier, shift)` per channel (hidden layers; empty for the last).
    pub requant: Vec<(i32, u8)>,
}

/// `(m, shift)` with `m` in `[2^30, 2^31)` and `m * 2^-shift = s` (to 2^-31 relative).
pub fn fixed_multiplier(s: f32) -> (i32, u8) {
    let s = s as f64;
    let e = s.log2().floor() as i32;
    let mut shift = 30 - e;
    let mut m = (s * 2f64.powi(shift)).round();
    if m >= 2f64.powi(31) {
        m /= 2.0;
        shift -= 1;
    }
    (m as i32, shift as u8)
}

/// The inverse-Hessian factor GPTQ rounds with: `U` upper triangular with
/// `U^T U = (X^T X / N + damp I)^-1` over the calibration inputs `xs` (rows of `n`).
#[allow(clippy::needless_range_loop)] // dense matrix code reads best with indices
fn gptq_factor(xs: &[Vec<f32>], n: usize) -> Option<Vec<Vec<f64>>> {
    let mut h = vec![vec![0.0f64; n]; n];
    for x in xs {
        for i in 0..n {
            for j in 0..=i {
                h[i][j] += x[i] as f64 * x[j] as f64;
            }
        }
    }
    let inv_n = 1.0 / xs.len().max(1) as f64;
    let mean_diag = (0..n).map(|i| h[i][i] * inv_n).sum::<f64>() / n as f64;
    for i in 0..n {
        for j in 0..=i {
            h[i][j] *= inv_n;
            h[j][i] = h[i][j];
        }
        h[i][i] += 0.001 * mean_diag + 1e-9;
    }
    let chol = |a: &Vec<Vec<f64>>| -> Option<Vec<Vec<f64>>> {
        let mut l = vec![vec![0.0f64; n]; n];
        for i in 0..n {
            for j in 0..=i {
                let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
                if i == j {
                    let d = a[i][i] - s;
                    if d <= 0.0 {
                        return None;
                    }
                    l[i][i] = d.sqrt();
                } else {
                    l[i][j] = (a[i][j] - s) / l[j][j];
                }
            }
        }
        Some(l)
    };
    // H^-1 from the Cholesky factor of H, then the upper factor of H^-1.
    let l = chol(&h)?;
    let mut linv = vec![vec![0.0f64; n]; n];
    for i in 0..n {
        linv[i][i] = 1.0 / l[i][i];
        for j in 0..i {
            let s: f64 = (j..i).map(|k| l[i][k] * linv[k][j]).sum();
            linv[i][j] = -s / l[i][i];
        }
    }
    let mut hinv = vec![vec![0.0f64; n]; n];
    for i in 0..n {
        for j in 0..n {
            hinv[i][j] = (i.max(j)..n).map(|k| linv[k][i] * linv[k][j]).sum();
        }
    }
    let lh = chol(&hinv)?;
    Some((0..n).map(|i| (0..n).map(|j| lh[j][i]).collect()).collect())
}

/// Quantises one layer with plain rounding to nearest.
pub fn quantize_layer(l: &Dense, hidden: bool, layer: usize) -> Result<QuantLayer, ExportError> {
    quantize_layer_calibrated(l, hidden, layer, None)
}

/// Quantises one layer. With calibration inputs (this layer's f32 inputs on observations
/// from evaluation episodes) the weights are rounded GPTQ-style: column by column, each
/// rounding error is compensated on the row's remaining weights through the inverse of the
/// inputs' second-moment matrix, which minimises the expected output error rather than
/// the weight error. Scales and biases are the same either way.
pub fn quantize_layer_calibrated(
    l: &Dense,
    hidden: bool,
    layer: usize,
    calib: Option<&[Vec<f32>]>,
) -> Result<QuantLayer, ExportError> {
    let factor = calib.and_then(|xs| gptq_factor(xs, l.inputs));
    let mut q = QuantLayer {
        weights: Vec::with_capacity(l.weights.len()),
        bias: Vec::with_capacity(l.outputs),
        scales: Vec::with_capacity(l.outputs),
        requant: Vec::new(),
    };
    let one = (1u32 << ACT_FRAC_BITS) as f64;
    for (row, &b) in l.weights.chunks_exact(l.inputs).zip(&l.bias) {
        let s = weight_scale(row, b);
        if s.is_nan() || s > format::SCALE_LIMIT {
            return Err(ExportError::Value {
                layer,
                what: format!("weights or bias too large to quantise (scale {s})"),
            });
        }
        match &factor {
            None => q.weights.extend(
                row.iter()
                    .map(|&w| ((w as f64 / s as f64).round().clamp(-127.0, 127.0)) as i8),
            ),
            Some(u) => {
                let mut w: Vec<f64> = row.iter().map(|&w| w as f64).collect();
                for j in 0..w.len() {
                    let qj = (w[j] / s as f64).round().clamp(-127.0, 127.0);
                    let err = (w[j] - qj * s as f64) / u[j][j];
                    for k in j + 1..w.len() {
                        w[k] -= err * u[j][k];
                    }
                    q.weights.push(qj as i8);
                }
            }
        }
        // Hidden layers: + half a Q4.12 step (0.5 / s accumulator units), so that the
        // runtime's truncating requantisation rounds to nearest.
        let half = if hidden { 0.5 / s as f64 } else { 0.0 };
        q.bias
            .push((b as f64 * one / s as f64 + half).round() as i32);
        q.scales.push(s);
        if hidden {
            let (m, sh) = fixed_multiplier(s);
            if !(format::SHIFT_RANGE.0..=format::SHIFT_RANGE.1).contains(&sh) {
                return Err(ExportError::Value {
                    layer,
                    what: format!(
                        "weight scale {s} outside the int8 requantisation range [2^-33, 0.5) (weights up to 63, biases up to 2^17)"
                    ),
                });
            }
            q.requant.push((m, sh));
        }
    }
    Ok(q)
}

/// Row-major int8 weights as the blob stores them in `layout`
/// (`runtime::model::format::lay_out_int8_weights`).
pub fn weight_bytes(layout: WeightLayout, w: &[i8], inputs: usize, outputs: usize) -> Vec<u8> {
    let mut out = vec![0u8; format::int8_weights_len(layout, inputs, outputs)];
    format::lay_out_int8_weights(layout, w, inputs, outputs, &mut out);
    out
}

fn le_bytes<T: Copy, const N: usize>(v: &[T], f: impl Fn(T) -> [u8; N]) -> Vec<u8> {
    v.iter().flat_map(|&x| f(x)).collect()
}

/// Exports `snap` as a model blob with the given quantisation (int8: plain rounding). The
/// blob is loaded back with [`Policy::from_bytes`] before it is returned.
pub fn export_blob(snap: &PolicySnapshot, q: Quantization) -> Result<Vec<u8>, ExportError> {
    export_blob_calibrated(snap, q, &[])
}

/// Each layer's f32 inputs on `obs` (the reference forward pass up to that layer).
pub fn layer_inputs(mlp: &Mlp, obs: &[Observation], layer: usize) -> Vec<Vec<f32>> {
    obs.iter()
        .map(|o| {
            let mut cur = o.0[..mlp.inputs()].to_vec();
            for l in &mlp.layers[..layer] {
                let mut next = l.bias.clone();
                for (r, n) in next.iter_mut().enumerate() {
                    let row = &l.weights[r * l.inputs..(r + 1) * l.inputs];
                    *n += row.iter().zip(&cur).map(|(w, v)| w * v).sum::<f32>();
                }
                next.iter_mut().for_each(|v| *v = v.tanh());
                cur = next;
            }
            cur
        })
        .collect()
}

/// As [`export_blob`], with int8 weights rounded GPTQ-style against calibration
/// observations (`calib`, e.g. from [`record_observations`]; empty: plain rounding).
pub fn export_blob_calibrated(
    snap: &PolicySnapshot,
    q: Quantization,
    calib: &[Observation],
) -> Result<Vec<u8>, ExportError> {
    export_blob_as(snap, q, calib, format::FORMAT_VERSION)
}

/// As [`export_blob_calibrated`], in a chosen format version (one of
/// `runtime::model::SUPPORTED_VERSIONS`: 1 or 2 for runtimes built before version 3; the
/// versions differ only in the order and encoding of int8 weights and in version 3's
/// alignment fields, and compute identical actions).
pub fn export_blob_as(
    snap: &PolicySnapshot,
    q: Quantization,
    calib: &[Observation],
    format_version: u16,
) -> Result<Vec<u8>, ExportError> {
    let layout = WeightLayout::of_version(format_version)
        .ok_or(ExportError::FormatVersion(format_version))?;
    let inputs = input_dim(snap.encoder_version).ok_or(ExportError::EncoderVersion {
        found: snap.encoder_version,
    })?;
    let mlp = &snap.actor;
    check_shape(mlp, inputs)?;
    let mut dims = heapless::Vec::<u16, WIRE_MAX_DIMS>::new();
    dims.push(inputs as u16).expect("capacity");
    for l in &mlp.layers {
        dims.push(l.outputs as u16).expect("checked by check_shape");
    }
    let header = Header {
        magic: format::MAGIC,
        format_version,
        encoder_version: snap.encoder_version,
        quantization: q,
        hidden_activation: Activation::Tanh,
        activation_frac_bits: ACT_FRAC_BITS,
        dims,
        action_scale: [1.0; ACTION_DIM],
        action_offset: [0.0; ACTION_DIM],
    };
    let mut body = postcard::to_allocvec(&header).expect("serialising to a Vec cannot fail");
    let last = mlp.layers.len() - 1;
    for (k, l) in mlp.layers.iter().enumerate() {
        let fields: [Vec<u8>; 5] = match q {
            Quantization::F32 => [
                le_bytes(&l.weights, f32::to_le_bytes),
                le_bytes(&l.bias, f32::to_le_bytes),
                vec![],
                vec![],
                vec![],
            ],
            Quantization::Int8 => {
                let xs = (!calib.is_empty()).then(|| layer_inputs(mlp, calib, k));
                let ql = quantize_layer_calibrated(l, k < last, k, xs.as_deref())?;
                [
                    weight_bytes(layout, &ql.weights, l.inputs, l.outputs),
                    le_bytes(&ql.bias, i32::to_le_bytes),
                    le_bytes(&ql.scales, f32::to_le_bytes),
                    ql.requant.iter().flat_map(|r| r.0.to_le_bytes()).collect(),
                    ql.requant.iter().map(|r| r.1).collect(),
                ]
            }
        };
        let rec = LayerRecord {
            weights: &fields[0],
            bias: &fields[1],
            scales: &fields[2],
            multipliers: &fields[3],
            shifts: &fields[4],
        };
        body.extend(&format::alignment_field(
            format_version,
            body.len(),
            rec.weights.len(),
        ));
        body.extend(postcard::to_allocvec(&rec).expect("serialising to a Vec cannot fail"));
    }
    let crc = format::crc32(&body);
    body.extend(crc.to_le_bytes());
    Policy::from_bytes(&body).map_err(ExportError::SelfCheck)?;
    Ok(body)
}

/// The trainer-side reference action: `Mlp::forward_reference` then the runtime's
/// sanitising clamp (what the runtime's f32 path must reproduce).
pub fn reference_action(mlp: &Mlp, obs: &Observation) -> Action {
    let y = mlp.forward_reference(&obs.0[..mlp.inputs()]);
    let mut a = [0.0; ACTION_DIM];
    a.copy_from_slice(&y[..ACTION_DIM]);
    Action(a).sanitized()
}

/// A seeded random actor of the given hidden widths (uniform `±1/sqrt(inputs)` weights,
/// small biases): for CI, tests and demos before a trained policy exists.
pub fn synthetic_snapshot(hidden: &[usize], seed: u64) -> PolicySnapshot {
    synthetic_snapshot_for(ENCODER_VERSION, hidden, seed)
}

/// As [`synthetic_snapshot`], against observation encoder `encoder_version` (its input
/// width; this build's width for an unknown version, which export then refuses).
pub fn synthetic_snapshot_for(encoder_version: u16, hidden: &[usize], seed: u64) -> PolicySnapshot {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut widths = vec![input_dim(encoder_version).unwrap_or(OBS_DIM)];
    widths.extend_from_slice(hidden);
    widths.push(ACTION_DIM);
    let layers = widths
        .windows(2)
        .map(|w| {
            let bound = 1.0 / (w[0] as f32).sqrt();
            Dense {
                inputs: w[0],
                outputs: w[1],
                weights: (0..w[0] * w[1])
                    .map(|_| rng.gen_range(-bound..bound))
                    .collect(),
                bias: (0..w[1]).map(|_| rng.gen_range(-0.1..0.1)).collect(),
            }
        })
        .collect();
    PolicySnapshot {
        encoder_version,
        actor: Mlp { layers },
        log_std: vec![-0.5; ACTION_DIM],
    }
}

/// The scenarios the parity and MCR checks use: `paper-1..4` and `random-1..4`.
pub const CHECK_SCENARIOS: [&str; 8] = [
    "paper-1", "paper-2", "paper-3", "paper-4", "random-1", "random-2", "random-3", "random-4",
];

/// The most observations recorded for one int8 calibration, parity check or set of test
/// vectors (`trainer export --calibration-obs`, `--parity-obs`, `--fixture-obs`; Python's
/// `calibration_obs`): 100 000 observations take 63 MB, ten times the largest parity
/// check the docs run. Callers check a count against it before anything is allocated.
pub const MAX_RECORDED_OBS: usize = 100_000;

/// Records `n` observations from evaluation episodes flown by `policy` (the f32 reference
/// of the exported actor, deterministic mean actions), round-robin over `scenarios`,
/// episode seeds `seed, seed + 1, ..`.
pub fn record_observations(
    mlp: &Mlp,
    scenarios: &[Scenario],
    n: usize,
    seed: u64,
) -> Result<Vec<Observation>, world::scenario::ScenarioError> {
    // Reserved up to the cap only: a caller that skipped the check cannot abort on it.
    let mut out = Vec::with_capacity(n.min(MAX_RECORDED_OBS));
    let mut ep = 0u64;
    while out.len() < n && !scenarios.is_empty() {
        let sc = &scenarios[ep as usize % scenarios.len()];
        let mut env = Env::new(sc.clone(), RewardConfig::default(), seed + ep)?;
        while !env.done() && out.len() < n {
            let obs = env.observation();
            out.push(obs);
            env.step(reference_action(mlp, &obs));
        }
        ep += 1;
    }
    Ok(out)
}

/// Largest and mean absolute difference between two policies' actions over observations.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Parity {
    /// Observations compared.
    pub observations: usize,
    /// Largest |a - b| over all observations and components.
    pub max_abs_diff: f32,
    /// Mean |a - b| over all observations and components.
    pub mean_abs_diff: f32,
}

/// Compares `a` and `b` on every observation.
pub fn parity(
    a: impl Fn(&Observation) -> Action,
    b: impl Fn(&Observation) -> Action,
    obs: &[Observation],
) -> Parity {
    let (mut max, mut sum) = (0.0f32, 0.0f64);
    for o in obs {
        let (x, y) = (a(o), b(o));
        for (p, q) in x.0.iter().zip(y.0.iter()) {
            let d = (p - q).abs();
            max = max.max(d);
            sum += d as f64;
        }
    }
    Parity {
        observations: obs.len(),
        max_abs_diff: max,
        mean_abs_diff: (sum / (obs.len().max(1) * ACTION_DIM) as f64) as f32,
    }
}

/// Adversarial observations appended to the firmware's test vectors: NaN, infinities,
/// out-of-range values and extremes.
pub fn adversarial_observations() -> Vec<Observation> {
    let mut v = Vec::new();
    for fill in [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        1e30,
        -1e30,
        0.0,
        1.0,
        -1.0,
    ] {
        v.push(Observation([fill; OBS_DIM]));
    }
    let mut mixed = [0.0f32; OBS_DIM];
    for (i, x) in mixed.iter_mut().enumerate() {
        *x = [f32::NAN, 2.0, -7.5, f32::INFINITY, 0.5][i % 5];
    }
    v.push(Observation(mixed));
    v
}

/// Firmware test vectors: observations as f32 little-endian (`OBS_DIM` per record) and the
/// blob's actions for them as f32 little-endian (`ACTION_DIM` per record).
pub fn fixture_bytes(policy: &Policy<'_>, obs: &[Observation]) -> (Vec<u8>, Vec<u8>) {
    let o = obs
        .iter()
        .flat_map(|x| x.0.iter().flat_map(|v| v.to_le_bytes()))
        .collect();
    let a = obs
        .iter()
        .flat_map(|x| policy.act(x).0.into_iter().flat_map(f32::to_le_bytes))
        .collect();
    (o, a)
}

/// Folds an input normalisation `x' = (x - mean) / std` into the first layer, so that the
/// blob needs no separate normalisation step (everything the policy needs rides inside the
/// weights). `std` entries must be positive.
pub fn fold_input_normalisation(mlp: &mut Mlp, mean: &[f32], std: &[f32]) {
    let Some(l) = mlp.layers.first_mut() else {
        return;
    };
    for (row, b) in l.weights.chunks_exact_mut(l.inputs).zip(l.bias.iter_mut()) {
        for ((w, &m), &s) in row.iter_mut().zip(mean).zip(std) {
            *w /= s;
            *b -= *w * m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::model::LoadError;

    fn obs_samples(n: usize) -> Vec<Observation> {
        let snap = synthetic_snapshot(&[16], 9);
        let sc: Vec<Scenario> = ["paper-3", "random-2"]
            .iter()
            .map(|s| Scenario::resolve(s).unwrap())
            .collect();
        record_observations(&snap.actor, &sc, n, 0).unwrap()
    }

    #[test]
    fn fixed_multiplier_is_normalised_and_exact() {
        for s in [1e-9f32, 0.003, 0.25, 0.49, 0.5, 1.0, 3.7, 1000.0] {
            let (m, sh) = fixed_multiplier(s);
            assert!(m >= 1 << 30, "{s}: {m}");
            let back = m as f64 * 2f64.powi(-(sh as i32));
            assert!((back / s as f64 - 1.0).abs() < 1e-9, "{s}: {back}");
        }
    }

    #[test]
    fn f32_blob_matches_forward_reference() {
        // The runtime's f32 path sums in the trainer's order; the only difference is its
        // branch-free tanh (a few ulp), so the documented tolerance is 1e-5.
        let obs = obs_samples(600);
        for hidden in [&[64, 32][..], &[48, 48], &[64, 64, 64], &[8]] {
            let snap = synthetic_snapshot(hidden, 3);
            let blob = export_blob(&snap, Quantization::F32).unwrap();
            let p = Policy::from_bytes(&blob).unwrap();
            let r = parity(|o| p.act(o), |o| reference_action(&snap.actor, o), &obs);
            assert!(r.max_abs_diff <= 1e-5, "{hidden:?}: {r:?}");
        }
    }

    #[test]
    fn int8_blob_is_close_to_f32() {
        let obs = obs_samples(600);
        let snap = synthetic_snapshot(&[64, 32], 5);
        let b8 = export_blob(&snap, Quantization::Int8).unwrap();
        let p8 = Policy::from_bytes(&b8).unwrap();
        let r = parity(|o| p8.act(o), |o| reference_action(&snap.actor, o), &obs);
        assert!(r.max_abs_diff <= 0.02, "{r:?}");
        // The MCU's flash budget for a model: at most 16 KiB.
        assert!(b8.len() <= 16_384, "{} bytes", b8.len());
    }

    #[test]
    fn adversarial_inputs_give_finite_unit_actions() {
        for q in [Quantization::Int8, Quantization::F32] {
            let snap = synthetic_snapshot(&[32, 32], 1);
            let blob = export_blob(&snap, q).unwrap();
            let p = Policy::from_bytes(&blob).unwrap();
            for o in adversarial_observations() {
                for a in p.act(&o).0 {
                    assert!(a.is_finite() && (-1.0..=1.0).contains(&a), "{q:?}: {a}");
                }
            }
        }
    }

    #[test]
    fn shapes_beyond_capacity_are_export_errors() {
        let wide = synthetic_snapshot(&[65], 0);
        assert!(matches!(
            export_blob(&wide, Quantization::Int8),
            Err(ExportError::Shape(_))
        ));
        let deep = synthetic_snapshot(&[8, 8, 8, 8], 0);
        assert!(matches!(
            export_blob(&deep, Quantization::Int8),
            Err(ExportError::Shape(_))
        ));
        let mut old = synthetic_snapshot(&[8], 0);
        old.encoder_version = ENCODER_VERSION + 1;
        assert!(matches!(
            export_blob(&old, Quantization::Int8),
            Err(ExportError::EncoderVersion { .. })
        ));
    }

    #[test]
    fn zero_rows_and_large_biases_still_quantise() {
        let mut snap = synthetic_snapshot(&[8], 2);
        let l = &mut snap.actor.layers[0];
        let n = l.inputs;
        l.weights[..n].iter_mut().for_each(|w| *w = 0.0);
        l.bias[0] = 0.0;
        l.bias[1] = 5000.0;
        l.weights[n] = 40.0;
        let blob = export_blob(&snap, Quantization::Int8).unwrap();
        let p = Policy::from_bytes(&blob).unwrap();
        let obs = obs_samples(50);
        let r = parity(|o| p.act(o), |o| reference_action(&snap.actor, o), &obs);
        assert!(r.max_abs_diff <= 0.02, "{r:?}");
    }

    #[test]
    fn normalisation_folds_into_the_first_layer() {
        let snap = synthetic_snapshot(&[8], 4);
        let mean: Vec<f32> = (0..OBS_DIM).map(|i| i as f32 * 0.01).collect();
        let std: Vec<f32> = (0..OBS_DIM).map(|i| 0.5 + i as f32 * 0.02).collect();
        let mut folded = snap.actor.clone();
        fold_input_normalisation(&mut folded, &mean, &std);
        for o in obs_samples(20) {
            let x: Vec<f32> = (0..OBS_DIM).map(|i| (o.0[i] - mean[i]) / std[i]).collect();
            let want = snap.actor.forward_reference(&x);
            let got = folded.forward_reference(&o.0);
            for (a, b) in want.iter().zip(&got) {
                assert!((a - b).abs() < 1e-4, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn exporter_reproduces_the_shipped_blobs() {
        // runtime's corruption tests and benches use these files; regenerate with `trainer
        // export --synthetic H --encoder-version 1 --seed S --quantize Q --calibration-obs 0
        // --format-version V --out runtime/tests/data/F` (nearest rounding, as
        // `export_blob_as(.., &[], V)`). They are observation-encoder-1 blobs (50 inputs):
        // the runtime's tests thereby also prove that such blobs keep loading.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../runtime/tests/data");
        // (file, hidden widths, seed, quantisation, format version: `--format-version`)
        let cases: [(&str, &[usize], u64, Quantization, u16); 7] = [
            (
                "synthetic-64-32-int8.bin",
                &[64, 32],
                1,
                Quantization::Int8,
                1,
            ),
            (
                "synthetic-48-48-int8.bin",
                &[48, 48],
                3,
                Quantization::Int8,
                1,
            ),
            ("synthetic-16-f32.bin", &[16], 2, Quantization::F32, 1),
            (
                "synthetic-64-32-int8-v2.bin",
                &[64, 32],
                1,
                Quantization::Int8,
                2,
            ),
            (
                "synthetic-63-33-int8-v2.bin",
                &[63, 33],
                4,
                Quantization::Int8,
                2,
            ),
            (
                "synthetic-64-32-int8-v3.bin",
                &[64, 32],
                1,
                Quantization::Int8,
                3,
            ),
            (
                "synthetic-63-33-int8-v3.bin",
                &[63, 33],
                4,
                Quantization::Int8,
                3,
            ),
        ];
        for (file, hidden, seed, q, version) in cases {
            let want = std::fs::read(dir.join(file)).unwrap();
            let snap = synthetic_snapshot_for(1, hidden, seed);
            let got = export_blob_as(&snap, q, &[], version).unwrap();
            assert!(
                got == want,
                "{file}: exporter output changed (format or quantisation drift)"
            );
        }
    }

    #[test]
    fn both_format_versions_compute_identical_actions() {
        // Same quantised weights in every layout: the runtime's three int8 paths must agree
        // bit for bit (odd widths exercise the paired layouts' padding), and the folded
        // layout is what the default blob ships in.
        let shapes: [&[usize]; 5] = [&[64, 32], &[63, 33], &[7], &[1, 3, 5], &[64, 64, 64]];
        let mut obs = obs_samples(200);
        obs.extend(adversarial_observations());
        for (i, hidden) in shapes.into_iter().enumerate() {
            let snap = synthetic_snapshot(hidden, 10 + i as u64);
            let v1 = export_blob_as(&snap, Quantization::Int8, &[], 1).unwrap();
            let v2 = export_blob_as(&snap, Quantization::Int8, &[], 2).unwrap();
            let v3 = export_blob_as(&snap, Quantization::Int8, &[], 3).unwrap();
            let (p1, p2, p3) = (
                Policy::from_bytes(&v1).unwrap(),
                Policy::from_bytes(&v2).unwrap(),
                Policy::from_bytes(&v3).unwrap(),
            );
            let versions = (
                p1.format_version(),
                p2.format_version(),
                p3.format_version(),
            );
            assert_eq!(versions, (1, 2, 3));
            for o in &obs {
                let (a1, a2, a3) = (p1.act(o).0, p2.act(o).0, p3.act(o).0);
                assert_eq!(a1.map(f32::to_bits), a2.map(f32::to_bits), "{hidden:?}");
                assert_eq!(a1.map(f32::to_bits), a3.map(f32::to_bits), "{hidden:?}");
            }
        }
        assert!(matches!(
            export_blob_as(&synthetic_snapshot(&[8], 0), Quantization::Int8, &[], 4),
            Err(ExportError::FormatVersion(4))
        ));
    }

    #[test]
    fn golden_bytes_of_the_header() {
        let snap = synthetic_snapshot(&[8], 0);
        let blob = export_blob(&snap, Quantization::Int8).unwrap();
        // magic, version 3, the encoder version, Int8 = 1, Tanh = 0, 12 frac bits, 3 dims:
        // OBS_DIM 8 4 (OBS_DIM is in 128..16384: a two-byte postcard varint, low 7 bits
        // first with the continuation bit), then action scale 1.0 x4 (00 00 80 3f) and
        // offset 0.0 x4. The width itself is pinned in the runtime's tests.
        assert!(ENCODER_VERSION < 128 && (128..16_384).contains(&OBS_DIM));
        let width = [(OBS_DIM & 0x7f) as u8 | 0x80, (OBS_DIM >> 7) as u8];
        let mut want = b"UAVM".to_vec();
        want.extend([
            3,
            ENCODER_VERSION as u8,
            1,
            0,
            12,
            3,
            width[0],
            width[1],
            8,
            4,
        ]);
        for _ in 0..4 {
            want.extend(1.0f32.to_le_bytes());
        }
        want.extend([0u8; 16]);
        assert_eq!(&blob[..want.len()], &want[..]);
        // A flipped encoder version is caught by the checksum first.
        let mut bad = blob.clone();
        bad[5] = 1;
        assert!(matches!(
            Policy::from_bytes(&bad),
            Err(LoadError::EnvelopeChecksum { .. })
        ));
    }
}
