//! A fixed-capacity replay buffer of transitions (ring buffer: the oldest is overwritten).

use rand::Rng;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;

/// Transitions in flat arrays, oldest overwritten once full.
#[derive(Clone, Debug)]
pub struct Replay {
    cap: usize,
    len: usize,
    pos: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next: Vec<f32>,
    terminal: Vec<f32>,
}

/// A sampled minibatch, row-major.
#[derive(Clone, Debug, Default)]
pub struct Sample {
    /// Rows.
    pub n: usize,
    /// `n * OBS_DIM`.
    pub obs: Vec<f32>,
    /// `n * ACTION_DIM` (as applied, in `[-1, 1]`).
    pub act: Vec<f32>,
    /// Rewards (learning scale).
    pub rew: Vec<f32>,
    /// `n * OBS_DIM` next observations.
    pub next: Vec<f32>,
    /// 1 for a terminal transition (no bootstrap), 0 otherwise (time-limit ends included).
    pub terminal: Vec<f32>,
}

impl Replay {
    /// An empty buffer for `cap` transitions (at least 1).
    pub fn new(cap: usize) -> Replay {
        let cap = cap.max(1);
        Replay {
            cap,
            len: 0,
            pos: 0,
            obs: vec![0.0; cap * OBS_DIM],
            act: vec![0.0; cap * ACTION_DIM],
            rew: vec![0.0; cap],
            next: vec![0.0; cap * OBS_DIM],
            terminal: vec![0.0; cap],
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the buffer is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Capacity.
    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// Stores one transition, overwriting the oldest when full.
    pub fn push(&mut self, obs: &[f32], act: &[f32], rew: f32, next: &[f32], terminal: bool) {
        let i = self.pos;
        self.obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&obs[..OBS_DIM]);
        self.act[i * ACTION_DIM..(i + 1) * ACTION_DIM].copy_from_slice(&act[..ACTION_DIM]);
        self.rew[i] = rew;
        self.next[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&next[..OBS_DIM]);
        self.terminal[i] = if terminal { 1.0 } else { 0.0 };
        self.pos = (self.pos + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }

    /// Draws `n` transitions uniformly with replacement into `out` (nothing when empty).
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R, n: usize, out: &mut Sample) {
        out.n = 0;
        out.obs.clear();
        out.act.clear();
        out.rew.clear();
        out.next.clear();
        out.terminal.clear();
        if self.len == 0 {
            return;
        }
        out.n = n;
        for _ in 0..n {
            let i = rng.gen_range(0..self.len);
            out.obs
                .extend_from_slice(&self.obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
            out.act
                .extend_from_slice(&self.act[i * ACTION_DIM..(i + 1) * ACTION_DIM]);
            out.rew.push(self.rew[i]);
            out.next
                .extend_from_slice(&self.next[i * OBS_DIM..(i + 1) * OBS_DIM]);
            out.terminal.push(self.terminal[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn obs(v: f32) -> Vec<f32> {
        vec![v; OBS_DIM]
    }

    #[test]
    fn ring_overwrites_the_oldest_and_samples_only_stored_rows() {
        let mut r = Replay::new(3);
        assert!(r.is_empty());
        for k in 0..5 {
            let v = k as f32;
            r.push(&obs(v), &[v; ACTION_DIM], v, &obs(v + 0.5), k == 4);
        }
        assert_eq!(r.len(), 3);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut s = Sample::default();
        r.sample(&mut rng, 200, &mut s);
        assert_eq!(s.n, 200);
        let mut seen = std::collections::BTreeSet::new();
        for b in 0..s.n {
            let v = s.rew[b];
            // Only 2, 3, 4 remain; every field of a row belongs to the same transition.
            assert!([2.0, 3.0, 4.0].contains(&v), "{v}");
            assert_eq!(s.obs[b * OBS_DIM], v);
            assert_eq!(s.next[b * OBS_DIM + 7], v + 0.5);
            assert_eq!(s.act[b * ACTION_DIM + 3], v);
            assert_eq!(s.terminal[b], if v == 4.0 { 1.0 } else { 0.0 });
            seen.insert(v as i32);
        }
        assert_eq!(seen.len(), 3);
    }
}
