//! Orthogonal initialisation (Saxe et al. 2014, as `torch.nn.init.orthogonal_`) and the
//! standard normal sampler every random draw of the trainer uses.

use super::{Dense, Mlp};
use rand::Rng;

/// One standard normal draw (Box-Muller, one value per two uniforms; deterministic for a
/// given generator state).
pub fn normal<R: Rng + ?Sized>(rng: &mut R) -> f32 {
    // u1 in (0, 1] so that ln(u1) is finite.
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen::<f64>();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// A `rows x cols` matrix (row-major) with orthonormal rows (if `rows <= cols`) or columns,
/// times `gain`. Zero biases are the caller's business.
pub fn orthogonal<R: Rng + ?Sized>(rows: usize, cols: usize, gain: f32, rng: &mut R) -> Vec<f32> {
    // Work on the tall orientation: `big x small` with orthonormal columns, as columns of q.
    let (big, small) = (rows.max(cols), rows.min(cols));
    // q[j] is column j (length big), Gaussian, then modified Gram-Schmidt in f64.
    let mut q: Vec<Vec<f64>> = (0..small)
        .map(|_| (0..big).map(|_| normal(rng) as f64).collect())
        .collect();
    for j in 0..small {
        for i in 0..j {
            let (done, rest) = q.split_at_mut(j);
            let proj: f64 = done[i].iter().zip(&rest[0]).map(|(a, b)| a * b).sum();
            for (v, u) in rest[0].iter_mut().zip(&done[i]) {
                *v -= proj * u;
            }
        }
        let norm: f64 = q[j].iter().map(|v| v * v).sum::<f64>().sqrt();
        // A Gaussian column is almost surely independent of the others; guard anyway.
        let norm = if norm > 1e-12 { norm } else { 1.0 };
        q[j].iter_mut().for_each(|v| *v /= norm);
    }
    let mut w = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            // Tall case (rows >= cols): w[r][c] = q[c][r]; wide: w[r][c] = q[r][c].
            let v = if rows >= cols { q[c][r] } else { q[r][c] };
            w[r * cols + c] = gain * v as f32;
        }
    }
    w
}

/// Gains for [`orthogonal_mlp`].
#[derive(Clone, Copy, Debug)]
pub struct InitGains {
    /// Hidden layers (sqrt 2 in the PPO literature).
    pub hidden: f32,
    /// The output layer (0.01 for a policy head, 1 for a value head).
    pub output: f32,
}

/// An MLP with layer widths `sizes` (input first), orthogonal weights and zero biases.
pub fn orthogonal_mlp<R: Rng + ?Sized>(sizes: &[usize], gains: InitGains, rng: &mut R) -> Mlp {
    let n = sizes.len().saturating_sub(1);
    Mlp {
        layers: (0..n)
            .map(|k| {
                let (i, o) = (sizes[k], sizes[k + 1]);
                let gain = if k + 1 == n {
                    gains.output
                } else {
                    gains.hidden
                };
                Dense {
                    inputs: i,
                    outputs: o,
                    weights: orthogonal(o, i, gain, rng),
                    bias: vec![0.0; o],
                }
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn gram(w: &[f32], rows: usize, cols: usize, by_rows: bool) -> Vec<f64> {
        let k = if by_rows { rows } else { cols };
        let at = |r: usize, c: usize| w[r * cols + c] as f64;
        let mut g = vec![0.0; k * k];
        for a in 0..k {
            for b in 0..k {
                g[a * k + b] = if by_rows {
                    (0..cols).map(|c| at(a, c) * at(b, c)).sum()
                } else {
                    (0..rows).map(|r| at(r, a) * at(r, b)).sum()
                };
            }
        }
        g
    }

    #[test]
    fn orthogonal_rows_or_columns_are_orthonormal_times_gain() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (rows, cols, gain) in [
            (64, 50, 2f32.sqrt()),
            (4, 64, 0.01),
            (1, 64, 1.0),
            (8, 8, 1.0),
        ] {
            let w = orthogonal(rows, cols, gain, &mut rng);
            let by_rows = rows <= cols;
            let g = gram(&w, rows, cols, by_rows);
            let k = rows.min(cols);
            for a in 0..k {
                for b in 0..k {
                    let want = if a == b { (gain * gain) as f64 } else { 0.0 };
                    assert!(
                        (g[a * k + b] - want).abs() < 1e-5,
                        "{rows}x{cols} ({a},{b})"
                    );
                }
            }
        }
    }

    #[test]
    fn normal_has_unit_moments() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| normal(&mut rng) as f64).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.02, "{var}");
    }
}
