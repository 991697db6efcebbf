//! The int8 weight grid of the exporter, for quantisation-aware training.
//!
//! `trainer export --quantize int8` gives each output channel one scale
//! ([`weight_scale`]) and rounds its weights to `-127..=127` steps of it. A network whose
//! weights already sit on that grid ([`on_weight_grid`]) exports to exactly those int8
//! weights whichever rounding the exporter uses (nearest or GPTQ: an on-grid weight has no
//! rounding error to compensate), so the policy a quantisation-aware run selects and saves
//! is the policy its blob flies, up to the Q4.12 activations.
use super::Mlp;

/// The int8 scale of one output channel: `max(max|w| / 127, |b| * 2^-18, 2^-30)` (the second
/// term keeps the int32 bias within +-2^30, the third keeps an all-zero row valid).
pub fn weight_scale(row: &[f32], bias: f32) -> f32 {
    let amax = row.iter().fold(0.0f32, |m, w| m.max(w.abs()));
    (amax / 127.0)
        .max(bias.abs() * (2f32).powi(-18))
        .max((2f32).powi(-30))
}

/// `m` with every weight rounded to nearest on its channel's int8 grid (biases as they are).
/// Its gradients stand in for those of `m` (the straight-through estimator).
pub fn on_weight_grid(m: &Mlp) -> Mlp {
    let mut q = m.clone();
    round_onto_grid(&mut q);
    q
}

/// The network a learner flies and differentiates: `m` itself, or when `quant_aware` its
/// rounded copy, written into `scratch` (reused, so a training step allocates nothing).
pub fn as_trained<'a>(m: &'a Mlp, quant_aware: bool, scratch: &'a mut Mlp) -> &'a Mlp {
    if !quant_aware {
        return m;
    }
    scratch.clone_from(m);
    round_onto_grid(scratch);
    scratch
}

/// [`on_weight_grid`] in place.
pub fn round_onto_grid(m: &mut Mlp) {
    for l in &mut m.layers {
        for (row, &b) in l.weights.chunks_exact_mut(l.inputs).zip(&l.bias) {
            let s = weight_scale(row, b) as f64;
            for w in row {
                *w = ((*w as f64 / s).round().clamp(-127.0, 127.0) * s) as f32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::Dense;

    #[test]
    fn weights_land_on_their_channels_grid_and_stay_there() {
        let m = Mlp {
            layers: vec![Dense {
                inputs: 3,
                outputs: 2,
                // Row 0: scale 1.27 / 127 = 0.01, so 0.004 -> 0, 0.026 -> 0.03 (2.6 steps).
                // Row 1: all zero, scale 2^-30, stays zero.
                weights: vec![1.27, 0.004, -0.026, 0.0, 0.0, 0.0],
                bias: vec![0.5, 0.0],
            }],
        };
        let q = on_weight_grid(&m);
        let w = &q.layers[0].weights;
        assert!((w[0] - 1.27).abs() < 1e-6, "{w:?}");
        assert_eq!(w[1], 0.0);
        assert!((w[2] + 0.03).abs() < 1e-6, "{w:?}");
        assert_eq!(&w[3..], &[0.0, 0.0, 0.0]);
        assert_eq!(q.layers[0].bias, m.layers[0].bias);
        assert_eq!(on_weight_grid(&q), q, "rounding is idempotent");
        let mut scratch = Mlp::default();
        assert!(std::ptr::eq(as_trained(&m, false, &mut scratch), &m));
        assert_eq!(*as_trained(&m, true, &mut scratch), q);
    }
}
