//! Episodic visit counts of exact observations (or of the env's full states), `N_ep(s)`: how often `s` has been seen in the
//! current episode of its env (RIDE's `N_ep(s_{t+1})`, NovelD's `N_e(s_{t+1})`).
//!
//! An episode's visits are its first observation `s_0` and every `s_{t+1}` after it, so for the
//! transition `(s_t, a_t, s_{t+1})` the count `N_ep(s_{t+1})` includes this visit and is at least 1
//! (no division by zero, and `N_ep = 1` means "first time in this episode"). Counts reset where
//! `episode_start` is set, before the episode's first observation is counted, and carry over
//! from one rollout to the next while an episode runs on (they are part of the saved state).
//!
//! Observations are keyed by a 64-bit FNV-1a hash of their bytes (f32 by bit pattern), not stored:
//! a Procgen episode would otherwise keep 12 KB per step per env. Two different observations of
//! one episode share a key with probability about `n^2 / 2^65` (1e-14 for n = 1000 steps).

use std::collections::BTreeMap;
use std::path::Path;

use candle_core::Device;
use hire_core::{ObsData, Result, Rollout};
use serde::{Deserialize, Serialize};

use crate::common::{Memory, load_json, save_json};

/// FNV-1a, 64 bits, over a byte stream.
struct Fnv(u64);

impl Fnv {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;

    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 = (self.0 ^ x as u64).wrapping_mul(Self::PRIME);
        }
    }
}

/// Hash of observation row `row` (`len` scalars) of `data`.
pub fn obs_hash(data: &ObsData, len: usize, row: usize) -> u64 {
    let mut h = Fnv(Fnv::OFFSET);
    match data {
        ObsData::U8(v) => h.bytes(&v[row * len..(row + 1) * len]),
        ObsData::F32(v) => v[row * len..(row + 1) * len].iter().for_each(|x| h.bytes(&x.to_bits().to_le_bytes())),
    }
    h.0
}

/// Per-env visit counts of the running episodes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EpisodicCounts {
    /// `counts[i]`: observation hash -> visits in env `i`'s current episode.
    pub counts: Vec<BTreeMap<u64, u32>>,
}

impl EpisodicCounts {
    pub fn new(envs: usize) -> Self {
        Self { counts: vec![BTreeMap::new(); envs] }
    }

    /// `N_ep(s_{t+1})` of every transition of the rollout (`T x N`, step-major), counting each
    /// `s_{t+1}` as it is visited (and an episode's first `s_t` where it starts), states keyed
    /// by their observation.
    pub fn visit_next(&mut self, r: &Rollout) -> Vec<u32> {
        let len = r.obs_len();
        self.visit_next_by(r, |k| obs_hash(&r.obs, len, k), |k| obs_hash(&r.next_obs, len, k))
    }

    /// By full states where the rollout has them, else by observations (NovelD's
    /// `count = "auto"`, ICM's `first_visit` gate).
    pub fn visit_next_auto(&mut self, r: &Rollout) -> Vec<u32> {
        match self.visit_next_states(r) {
            Some(v) => v,
            None => self.visit_next(r),
        }
    }

    /// [`visit_next`](Self::visit_next) with states keyed by the env's full-state keys
    /// ([`Rollout::state_keys`]), which tell apart cells that look alike; `None` when the
    /// rollout has none.
    pub fn visit_next_states(&mut self, r: &Rollout) -> Option<Vec<u32>> {
        if r.state_keys.len() != r.len() || r.next_state_keys.len() != r.len() {
            return None;
        }
        Some(self.visit_next_by(r, |k| r.state_keys[k], |k| r.next_state_keys[k]))
    }

    /// The counts with `key(k)` the key of `s_t` and `next_key(k)` that of `s_{t+1}` of row `k`.
    fn visit_next_by(&mut self, r: &Rollout, key: impl Fn(usize) -> u64, next_key: impl Fn(usize) -> u64) -> Vec<u32> {
        let n = r.num_envs;
        let mut out = vec![0; r.len()];
        for (i, c) in self.counts.iter_mut().enumerate().take(n) {
            for t in 0..r.num_steps {
                let k = t * n + i;
                if r.episode_start[k] {
                    c.clear();
                }
                // Empty: an episode starts here (or the module is fresh): its first state is a visit.
                if c.is_empty() {
                    *c.entry(key(k)).or_insert(0) += 1;
                }
                let v = c.entry(next_key(k)).or_insert(0);
                *v += 1;
                out[k] = *v;
            }
        }
        out
    }
}

impl Memory for EpisodicCounts {
    /// Write `counts.json` under `dir`.
    fn save(&self, dir: &Path, _: &Device) -> Result<()> {
        save_json(&dir.join("counts.json"), self)
    }

    /// Restore what [`save`](Self::save) wrote.
    fn load(&mut self, dir: &Path, _: &Device) -> Result<()> {
        *self = load_json(&dir.join("counts.json"))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hire_core::{ActionSpace, ObsSpace};

    /// One env, obs of one byte: `obs[t]`, `next[t]`, starts.
    fn rollout(obs: &[u8], next: &[u8], starts: &[bool]) -> Rollout {
        let mut r = Rollout::new(obs.len(), 1, ObsSpace::image(1, 1, 1, 10.0), ActionSpace { n: 2 });
        r.obs = ObsData::U8(obs.to_vec());
        r.next_obs = ObsData::U8(next.to_vec());
        r.episode_start = starts.to_vec();
        r
    }

    #[test]
    fn counts_include_the_first_state_and_reset_at_episode_starts() {
        let mut c = EpisodicCounts::new(1);
        // Episode A: 1 -> 2 -> 1 -> 2 (ends), episode B: 1 -> 2.
        let r = rollout(&[1, 2, 1, 1, 2], &[2, 1, 2, 2, 1], &[true, false, false, true, false]);
        assert_eq!(c.visit_next(&r), vec![1, 2, 2, 1, 2]);
        // The episode runs on into the next rollout: its counts carry over.
        let r = rollout(&[1, 2], &[2, 3], &[false, false]);
        assert_eq!(c.visit_next(&r), vec![2, 1]);
        // A new episode forgets them.
        let r = rollout(&[3, 2], &[2, 3], &[true, false]);
        assert_eq!(c.visit_next(&r), vec![1, 2]);
    }

    /// Keyed by state, two equal observations of different states are two first visits; the
    /// counts follow the same rules as by observation.
    #[test]
    fn state_keys_tell_apart_states_that_look_alike() {
        let mut r = rollout(&[1, 1, 1], &[1, 1, 1], &[true, false, false]);
        assert_eq!(EpisodicCounts::new(1).visit_next(&r), vec![2, 3, 4]);
        assert_eq!(EpisodicCounts::new(1).visit_next_states(&r), None);
        r.state_keys = vec![10, 11, 12];
        r.next_state_keys = vec![11, 12, 10];
        assert_eq!(EpisodicCounts::new(1).visit_next_states(&r), Some(vec![1, 1, 2]));
    }

    #[test]
    fn f32_observations_hash_by_bits() {
        let d = ObsData::F32(vec![0.0, 1.0, -0.0, 1.0, 0.0, 1.0]);
        assert_eq!(obs_hash(&d, 2, 0), obs_hash(&d, 2, 2));
        assert_ne!(obs_hash(&d, 2, 0), obs_hash(&d, 2, 1));
    }
}
