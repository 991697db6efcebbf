//! The MLP data layout and its scalar reference forward pass.
use serde::{Deserialize, Serialize};

/// One fully connected layer: `y = W x + b`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dense {
    /// Input width.
    pub inputs: usize,
    /// Output width.
    pub outputs: usize,
    /// Weights, row-major `[outputs][inputs]`.
    pub weights: Vec<f32>,
    /// Biases, `[outputs]`.
    pub bias: Vec<f32>,
}

/// A multilayer perceptron: tanh after every layer but the last, which is linear.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    /// Layers, input first.
    pub layers: Vec<Dense>,
}

impl Mlp {
    /// Input width.
    pub fn inputs(&self) -> usize {
        self.layers.first().map_or(0, |l| l.inputs)
    }

    /// Output width.
    pub fn outputs(&self) -> usize {
        self.layers.last().map_or(0, |l| l.outputs)
    }

    /// The scalar reference forward pass (f32, plain loops, f64-free): the yardstick every
    /// faster kernel and the runtime's inference are compared against.
    pub fn forward_reference(&self, x: &[f32]) -> Vec<f32> {
        let mut cur = x.to_vec();
        let last = self.layers.len().saturating_sub(1);
        for (k, l) in self.layers.iter().enumerate() {
            let mut next = l.bias.clone();
            for (o, n) in next.iter_mut().enumerate() {
                let row = &l.weights[o * l.inputs..(o + 1) * l.inputs];
                *n += row.iter().zip(&cur).map(|(w, v)| w * v).sum::<f32>();
            }
            if k < last {
                next.iter_mut().for_each(|v| *v = v.tanh());
            }
            cur = next;
        }
        cur
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_reference_golden() {
        // 2 -> 2 (tanh) -> 1: hidden = tanh([1*1 + 2*0 + 0, 0*1 + 1*2 - 1]) = tanh([1, 1]);
        // out = 0.5 * t + 0.5 * t + 0.25 = tanh(1) + 0.25.
        let m = Mlp {
            layers: vec![
                Dense {
                    inputs: 2,
                    outputs: 2,
                    weights: vec![1.0, 0.0, 0.0, 1.0],
                    bias: vec![0.0, -1.0],
                },
                Dense {
                    inputs: 2,
                    outputs: 1,
                    weights: vec![0.5, 0.5],
                    bias: vec![0.25],
                },
            ],
        };
        let y = m.forward_reference(&[1.0, 2.0]);
        assert!((y[0] - (1f32.tanh() + 0.25)).abs() < 1e-6);
    }
}
