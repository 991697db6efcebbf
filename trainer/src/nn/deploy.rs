//! The trainer's deterministic policy computed by the runtime's own f32 kernels.
//!
//! [`DeployedActor`] holds an [`Mlp`]'s weights as the f32 blob stores them (row-major
//! little-endian bytes, what `trainer::export` writes with `--quantize none`) and runs them
//! through [`runtime::model::kernels::dense_f32`], between the same input clamp and output
//! stage as [`runtime::Policy::act`]. Evaluation and checkpoint selection (through
//! `ppo::MeanPilot`) therefore fly exactly the function the exported f32 blob computes: the
//! same bits by construction (and by `trainer/tests/f32_parity.rs`), not to a tolerance.
//!
//! Training keeps its own fast kernels ([`super::batch`]): they use FMA tiles and a
//! different summation order, so they agree with this path to rounding only.

use super::Mlp;
use runtime::action::{Action, ACTION_DIM};
use runtime::kinematics::clamp_unit;
use runtime::model::kernels::dense_f32;
use runtime::model::scaled_action;

/// The action scaling the exporter writes into every blob header (identity); the deployed
/// actor applies it through the runtime's [`scaled_action`] as the blob does.
pub const ACTION_SCALE: [f32; ACTION_DIM] = [1.0; ACTION_DIM];
/// The action offset the exporter writes into every blob header (none).
pub const ACTION_OFFSET: [f32; ACTION_DIM] = [0.0; ACTION_DIM];

/// One layer in the blob's f32 layout.
#[derive(Clone, Debug)]
struct Layer {
    /// Row-major `[outputs][inputs]` f32, little-endian.
    weights: Vec<u8>,
    /// `[outputs]` f32, little-endian.
    bias: Vec<u8>,
    outputs: usize,
}

/// An actor laid out for the runtime's f32 layer kernel, with its activation scratch.
/// Any widths and depth (the runtime's loader caps them; this type does not need to).
#[derive(Clone, Debug)]
pub struct DeployedActor {
    layers: Vec<Layer>,
    inputs: usize,
    a: Vec<f32>,
    b: Vec<f32>,
}

fn le_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

impl DeployedActor {
    /// Lays out `m` (an actor: [`ACTION_DIM`] outputs).
    ///
    /// # Panics
    /// If `m` has no layers or does not output [`ACTION_DIM`] values.
    pub fn new(m: &Mlp) -> DeployedActor {
        assert!(
            !m.layers.is_empty() && m.outputs() == ACTION_DIM,
            "an actor has {ACTION_DIM} outputs, this network {}",
            m.outputs()
        );
        DeployedActor {
            layers: m
                .layers
                .iter()
                .map(|l| Layer {
                    weights: le_bytes(&l.weights),
                    bias: le_bytes(&l.bias),
                    outputs: l.outputs,
                })
                .collect(),
            inputs: m.inputs(),
            a: Vec::new(),
            b: Vec::new(),
        }
    }

    /// The action for one observation, as [`runtime::Policy::act`] computes it from the f32
    /// blob of the same network: every feature clamped by [`clamp_unit`] (NaN reads as 0),
    /// [`dense_f32`] per layer (tanh on the hidden ones), then [`scaled_action`].
    pub fn act(&mut self, obs: &[f32]) -> Action {
        self.a.clear();
        // An actor of an older encoder version reads its prefix of the observation.
        self.a
            .extend(obs.iter().take(self.inputs).map(|&x| clamp_unit(x)));
        let depth = self.layers.len();
        for (k, l) in self.layers.iter().enumerate() {
            self.b.clear();
            self.b.resize(l.outputs, 0.0);
            dense_f32(&l.weights, &l.bias, &self.a, &mut self.b, k + 1 < depth);
            std::mem::swap(&mut self.a, &mut self.b);
        }
        let mut out = [0.0f32; ACTION_DIM];
        out.copy_from_slice(&self.a[..ACTION_DIM]);
        scaled_action(&out, &ACTION_SCALE, &ACTION_OFFSET)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::Dense;

    #[test]
    fn golden_two_layer_actor() {
        // 2 -> 1 (tanh) -> 4: hidden h = tanh(0.5 * 1 - 1 * 1) = tanh(-0.5) (the input 7 was
        // clamped to 1 first); the output layer has weights (1, -1, 3, 0) (3h = -1.39 is
        // clamped to -1) and biases
        // (0, 0, 0, -0.0): the last component is -0.0 + 0 * h + -0.0 = -0.0 before the output
        // stage and +0.0 after it, as in the blob.
        let m = Mlp {
            layers: vec![
                Dense {
                    inputs: 2,
                    outputs: 1,
                    weights: vec![0.5, -1.0],
                    bias: vec![0.0],
                },
                Dense {
                    inputs: 1,
                    outputs: 4,
                    weights: vec![1.0, -1.0, 3.0, 0.0],
                    bias: vec![0.0, 0.0, 0.0, -0.0],
                },
            ],
        };
        let h = runtime::model::kernels::tanh_f32(-0.5);
        let a = DeployedActor::new(&m).act(&[1.0, 7.0]);
        assert_eq!(a.0, [h, -h, -1.0, 0.0]);
        assert_eq!(a.0[3].to_bits(), 0);
        let nan = DeployedActor::new(&m).act(&[f32::NAN, f32::NAN]);
        assert_eq!(nan.0, [0.0; 4]);
    }
}
