//! A fixed-capacity replay buffer of transitions (ring buffer: the oldest is overwritten),
//! what an off-policy learner (TD3) samples its minibatches from. (The replay of failed
//! layouts, which re-flies whole episodes, is the slots' own: [`super::rollout::FailedLayout`].)
//!
//! In a TD3 training state the buffer is saved compactly ([`Saved`]): capacity, fill and
//! write position, then only the filled rows of the five arrays (observations, actions,
//! rewards, next observations, terminal flags) as f32, 4 x (2 x OBS_DIM + ACTION_DIM + 2)
//! = 424 bytes per transition. Reading checks that the three counters and the five
//! lengths fit together before the buffer is rebuilt.

use rand::Rng;
use runtime::action::ACTION_DIM;
use runtime::observation::OBS_DIM;
use serde::{Deserialize, Serialize};

/// Transitions in flat arrays, oldest overwritten once full.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(into = "Saved", try_from = "Saved")]
pub struct ReplayBuffer {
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

impl ReplayBuffer {
    /// An empty buffer for `cap` transitions (at least 1).
    pub fn new(cap: usize) -> ReplayBuffer {
        let cap = cap.max(1);
        ReplayBuffer {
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

/// The saved form of a [`ReplayBuffer`]: its counters and the filled rows only.
#[derive(Serialize, Deserialize)]
pub struct Saved {
    cap: u64,
    len: u64,
    pos: u64,
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next: Vec<f32>,
    terminal: Vec<f32>,
}

impl From<ReplayBuffer> for Saved {
    fn from(r: ReplayBuffer) -> Saved {
        let n = r.len;
        let cut = |mut v: Vec<f32>, w: usize| {
            v.truncate(n * w);
            v
        };
        Saved {
            cap: r.cap as u64,
            len: n as u64,
            pos: r.pos as u64,
            obs: cut(r.obs, OBS_DIM),
            act: cut(r.act, ACTION_DIM),
            rew: cut(r.rew, 1),
            next: cut(r.next, OBS_DIM),
            terminal: cut(r.terminal, 1),
        }
    }
}

/// A saved replay buffer whose counters and rows do not fit together.
#[derive(Debug, thiserror::Error)]
#[error("replay buffer: {0}")]
pub struct BadReplayBuffer(String);

impl TryFrom<Saved> for ReplayBuffer {
    type Error = BadReplayBuffer;

    fn try_from(s: Saved) -> Result<ReplayBuffer, BadReplayBuffer> {
        if s.cap == 0
            || s.cap > 10_000_000
            || s.len > s.cap
            || s.pos >= s.cap
            || (s.len < s.cap && s.pos != s.len)
        {
            return Err(BadReplayBuffer(format!(
                "fill {} / position {} impossible for capacity {}",
                s.len, s.pos, s.cap
            )));
        }
        let (cap, len) = (s.cap as usize, s.len as usize);
        let column = |mut v: Vec<f32>, w: usize, what: &str| {
            if v.len() != len * w {
                return Err(BadReplayBuffer(format!(
                    "{what}: {} values, expected {}",
                    v.len(),
                    len * w
                )));
            }
            v.resize(cap * w, 0.0);
            Ok(v)
        };
        Ok(ReplayBuffer {
            cap,
            len,
            pos: s.pos as usize,
            obs: column(s.obs, OBS_DIM, "observations")?,
            act: column(s.act, ACTION_DIM, "actions")?,
            rew: column(s.rew, 1, "rewards")?,
            next: column(s.next, OBS_DIM, "next observations")?,
            terminal: column(s.terminal, 1, "terminal flags")?,
        })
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
        let mut r = ReplayBuffer::new(3);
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
            let mut r = ReplayBuffer::new(cap);
            for k in 0..pushed {
                let v = k as f32 * 0.25;
                r.push(&obs(v), &[v; ACTION_DIM], -v, &obs(v + 1.0), k % 3 == 0);
            }
            let bytes = postcard::to_allocvec(&r).unwrap();
            // Three varint counters, five varint lengths, and the filled rows only.
            let n = r.len() * row;
            assert!(
                bytes.len() >= n && bytes.len() <= n + 3 + 5 * 2,
                "{cap} {pushed}: {}",
                bytes.len()
            );
            assert_eq!(postcard::from_bytes::<ReplayBuffer>(&bytes).unwrap(), r);
        }
        // A fill the rows do not match, or a position the fill makes impossible, is refused.
        let mut r = ReplayBuffer::new(4);
        r.push(&obs(1.0), &[0.0; ACTION_DIM], 0.0, &obs(2.0), false);
        let mut s = Saved::from(r.clone());
        s.len = 2;
        let e = ReplayBuffer::try_from(s).unwrap_err().to_string();
        assert!(e.contains("position 1 impossible for capacity 4"), "{e}");
        let mut s = Saved::from(r);
        s.rew.push(1.0);
        let e = ReplayBuffer::try_from(s).unwrap_err().to_string();
        assert_eq!(e, "replay buffer: rewards: 2 values, expected 1");
    }
}
