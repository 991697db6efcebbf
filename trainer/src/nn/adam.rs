//! Adam (Kingma and Ba 2015) over a list of parameter slices, with bias correction, as
//! `torch.optim.Adam` computes it.

/// Adam moments and step count. The learning rate is passed per step (it is annealed).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Adam {
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator epsilon.
    pub eps: f32,
    /// Steps taken.
    pub t: u64,
    /// First moments, one vector per parameter slice.
    pub m: Vec<Vec<f32>>,
    /// Second moments.
    pub v: Vec<Vec<f32>>,
}

impl Adam {
    /// Fresh state for parameter slices of the given lengths.
    pub fn new(lens: &[usize], beta1: f32, beta2: f32, eps: f32) -> Adam {
        Adam {
            beta1,
            beta2,
            eps,
            t: 0,
            m: lens.iter().map(|&n| vec![0.0; n]).collect(),
            v: lens.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// The lengths this state was built for.
    pub fn lens(&self) -> Vec<usize> {
        self.m.iter().map(Vec::len).collect()
    }

    /// One step: `params[k] -= lr * mhat / (sqrt(vhat) + eps)`. `params` and `grads` must
    /// have the lengths given to [`Adam::new`], in the same order.
    pub fn step(&mut self, params: &mut [&mut [f32]], grads: &[&[f32]], lr: f32) {
        let step = self.next_step(lr, 1.0);
        for (((p, g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            step.apply(p, g, m, v);
        }
    }

    /// Counts one step and returns its coefficients, to be applied to every parameter slice
    /// with [`AdamStep::apply`] (possibly on several threads, each owning some slices).
    /// Gradients are multiplied by `grad_scale` first (the global-norm clip).
    pub fn next_step(&mut self, lr: f32, grad_scale: f32) -> AdamStep {
        self.t += 1;
        let bc1 = 1.0 - (self.beta1 as f64).powi(self.t as i32);
        let bc2 = 1.0 - (self.beta2 as f64).powi(self.t as i32);
        AdamStep {
            step: (lr as f64 / bc1) as f32,
            bc2_sqrt: bc2.sqrt() as f32,
            beta1: self.beta1,
            beta2: self.beta2,
            eps: self.eps,
            grad_scale,
        }
    }
}

/// The coefficients of one Adam step, the same for every parameter slice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamStep {
    step: f32,
    bc2_sqrt: f32,
    beta1: f32,
    beta2: f32,
    eps: f32,
    grad_scale: f32,
}

impl AdamStep {
    /// Updates one parameter slice `p` from its gradient `g` and moments `m`, `v`.
    pub fn apply(&self, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
        apply_step(self, p, g, m, v);
    }
}

/// [`AdamStep::apply`], vectorised with AVX2 where the CPU has it (same bits either way:
/// nothing here is a fused operation).
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn apply_step(s: &AdamStep, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
    let (b1, b2, eps) = (s.beta1, s.beta2, s.eps);
    // torch divides by sqrt(bc2); multiplying by its reciprocal saves a division per
    // parameter (the costliest operation here) and differs only in rounding.
    let (step, inv_bc2_sqrt, scale) = (s.step, 1.0 / s.bc2_sqrt, s.grad_scale);
    for (((p, g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        let g = g * scale;
        *m = b1 * *m + (1.0 - b1) * g;
        *v = b2 * *v + (1.0 - b2) * g * g;
        *p -= step * *m / (v.sqrt() * inv_bc2_sqrt + eps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_parameter_by_lr_against_its_gradient_sign() {
        // With bias correction, step 1 is lr * g / (|g| + eps) ~ lr * sign(g).
        let mut a = Adam::new(&[3], 0.9, 0.999, 1e-8);
        let mut p = vec![1.0f32, 2.0, 3.0];
        a.step(&mut [&mut p], &[&[0.5, -2.0, 0.0]], 0.1);
        assert!((p[0] - 0.9).abs() < 1e-6);
        assert!((p[1] - 2.1).abs() < 1e-6);
        assert_eq!(p[2], 3.0);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut a = Adam::new(&[2], 0.9, 0.999, 1e-8);
        let mut p = vec![3.0f32, -4.0];
        for _ in 0..2000 {
            let g = [2.0 * p[0], 2.0 * (p[1] + 1.0)];
            a.step(&mut [&mut p], &[&g], 0.01);
        }
        assert!(p[0].abs() < 1e-2 && (p[1] + 1.0).abs() < 1e-2, "{p:?}");
    }
}
