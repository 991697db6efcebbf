//! A fixed-capacity replay buffer of transitions (ring buffer: the oldest is overwritten).
//!
//! In a TD3 resume state ([`super::state`]) the buffer is saved compactly: capacity, fill
//! and write position (u64 each), then only the filled rows of the five arrays (observations,
//! actions, rewards, next observations, terminal flags), each a `u32` count and that many
//! little-endian f32s: `len * (2 * OBS_DIM + ACTION_DIM + 2) * 4` bytes, 424 per transition.

use crate::checkpoint::{Dec, Enc, R};
use rand::Rng;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;

/// Transitions in flat arrays, oldest overwritten once full.
#[derive(Clone, Debug, PartialEq)]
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

    /// Appends the buffer's filled part to a checkpoint payload (module docs).
    pub(crate) fn save(&self, e: &mut Enc) {
        e.u64(self.cap as u64);
        e.u64(self.len as u64);
        e.u64(self.pos as u64);
        e.f32s(&self.obs[..self.len * OBS_DIM]);
        e.f32s(&self.act[..self.len * ACTION_DIM]);
        e.f32s(&self.rew[..self.len]);
        e.f32s(&self.next[..self.len * OBS_DIM]);
        e.f32s(&self.terminal[..self.len]);
    }

    /// Reads what [`Replay::save`] wrote, for a buffer of capacity `cap` (the run's config).
    pub(crate) fn load(d: &mut Dec, cap: usize) -> R<Replay> {
        let saved = d.u64("replay capacity")?;
        let len = d.u64("replay length")?;
        let pos = d.u64("replay position")?;
        if saved != cap.max(1) as u64 {
            return Err(format!(
                "replay buffer of capacity {saved}, the config says {cap}"
            ));
        }
        if len > saved || pos >= saved || (len < saved && pos != len) {
            return Err(format!(
                "replay buffer fill {len} / position {pos} impossible for capacity {saved}"
            ));
        }
        let len = len as usize;
        let mut column = |width: usize, what: &str| -> R<Vec<f32>> {
            let n = d.count(4, what)?;
            if n != len * width {
                return Err(format!("{what}: {n} values, expected {}", len * width));
            }
            let mut v = d.f32s(n, what)?;
            v.resize(saved as usize * width, 0.0);
            Ok(v)
        };
        Ok(Replay {
            cap: saved as usize,
            len,
            pos: pos as usize,
            obs: column(OBS_DIM, "replay observations")?,
            act: column(ACTION_DIM, "replay actions")?,
            rew: column(1, "replay rewards")?,
            next: column(OBS_DIM, "replay next observations")?,
            terminal: column(1, "replay terminal flags")?,
        })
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

    #[test]
    fn save_keeps_only_the_filled_rows_and_loads_back_exactly() {
        let row = 4 * (2 * OBS_DIM + ACTION_DIM + 2);
        for (cap, pushed) in [(8usize, 0usize), (8, 5), (8, 8), (8, 13)] {
            let mut r = Replay::new(cap);
            for k in 0..pushed {
                let v = k as f32 * 0.25;
                r.push(&obs(v), &[v; ACTION_DIM], -v, &obs(v + 1.0), k % 3 == 0);
            }
            let mut e = Enc::default();
            r.save(&mut e);
            // Capacity, fill, position, five counts, and the filled rows only.
            assert_eq!(e.0.len(), 24 + 5 * 4 + r.len() * row, "{cap} {pushed}");
            let mut d = Dec::new(&e.0);
            assert_eq!(Replay::load(&mut d, cap).unwrap(), r);
            assert!(d.end().is_ok());
            // Another capacity, or a position the fill makes impossible, is refused.
            assert!(Replay::load(&mut Dec::new(&e.0), cap + 1).is_err());
            if pushed > 0 && pushed < cap {
                let mut bad = e.0.clone();
                bad[16] ^= 1;
                assert!(Replay::load(&mut Dec::new(&bad), cap).is_err());
            }
        }
    }
}
