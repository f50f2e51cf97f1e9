//! What a reward module sees: one rollout of `T` steps by `N` envs, and single transitions.

use crate::error::{Error, Result};
use crate::space::{ActionSpace, ObsData, ObsRef, ObsSpace};

/// Mean of `x`, summed in f64 (0 for an empty slice).
pub fn mean(x: &[f32]) -> f32 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|&a| a as f64).sum::<f64>() / x.len() as f64) as f32
}

/// Population standard deviation of `x`, summed in f64 (0 for an empty slice).
pub fn std(x: &[f32]) -> f32 {
    if x.is_empty() {
        return 0.0;
    }
    let m = mean(x) as f64;
    (x.iter().map(|&a| (a as f64 - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt() as f32
}

/// A `T x N` matrix of f32, row-major (`data[t * n + i]`), row `t` = step, column `i` = env.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardMatrix {
    pub steps: usize,
    pub envs: usize,
    pub data: Vec<f32>,
}

impl RewardMatrix {
    /// All zeros.
    pub fn zeros(steps: usize, envs: usize) -> Self {
        Self { steps, envs, data: vec![0.0; steps * envs] }
    }
    /// From data (length must be `steps * envs`).
    pub fn from_vec(steps: usize, envs: usize, data: Vec<f32>) -> Result<Self> {
        if data.len() != steps * envs {
            return Err(Error::Invalid(format!(
                "reward matrix {steps}x{envs} needs {} values, got {}",
                steps * envs,
                data.len()
            )));
        }
        Ok(Self { steps, envs, data })
    }
    /// Element at step `t`, env `i`.
    pub fn at(&self, t: usize, i: usize) -> f32 {
        self.data[t * self.envs + i]
    }
    /// Mutable element.
    pub fn at_mut(&mut self, t: usize, i: usize) -> &mut f32 {
        &mut self.data[t * self.envs + i]
    }
    /// Row `t` (all envs at one step).
    pub fn row(&self, t: usize) -> &[f32] {
        &self.data[t * self.envs..(t + 1) * self.envs]
    }
    /// Mean of all values (0 for an empty matrix).
    pub fn mean(&self) -> f32 {
        mean(&self.data)
    }
    /// Population standard deviation of all values.
    pub fn std(&self) -> f32 {
        std(&self.data)
    }
    /// Are all values finite?
    pub fn is_finite(&self) -> bool {
        self.data.iter().all(|x| x.is_finite())
    }
}

/// One vector-env step as a reward module's `watch` sees it (all slices have one entry per env).
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    /// Observation the action was taken in, `N * obs_len`.
    pub obs: ObsRef<'a>,
    pub actions: &'a [u32],
    pub rewards: &'a [f32],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
    /// The true next observation (the final one where the episode ended, not the reset one).
    pub next_obs: ObsRef<'a>,
    /// `episode_start[i]`: `obs` of env `i` is the first of an episode.
    pub episode_start: &'a [bool],
}

/// A rollout of `num_steps x num_envs` transitions, stored step-major (`[t][i][..]`).
#[derive(Debug, Clone)]
pub struct Rollout {
    pub num_steps: usize,
    pub num_envs: usize,
    pub obs_space: ObsSpace,
    pub action_space: ActionSpace,
    /// `T * N * obs_len` observations `s_t`.
    pub obs: ObsData,
    /// `T * N * obs_len` next observations `s_{t+1}` (true final observation on episode ends).
    pub next_obs: ObsData,
    pub actions: Vec<u32>,
    pub rewards: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// `s_t` is the first state of an episode.
    pub episode_start: Vec<bool>,
    /// `T * N` keys of the full states of `s_t` and of `s_{t+1}` ([`crate::VecEnv::state_keys`]),
    /// where the env keeps them and a reward asked for them; empty otherwise.
    pub state_keys: Vec<u64>,
    pub next_state_keys: Vec<u64>,
    /// Index `u` of the PPO update this rollout feeds (0 for the first rollout).
    pub update: u64,
    /// Global time step of row 0 (`u * T`); row `t` has global step `t0 + t`.
    pub t0: u64,
}

impl Rollout {
    /// Empty (zeroed) rollout buffers of the given shape.
    pub fn new(num_steps: usize, num_envs: usize, obs_space: ObsSpace, action_space: ActionSpace) -> Self {
        let n = num_steps * num_envs;
        let len = obs_space.len();
        Self {
            num_steps,
            num_envs,
            obs: ObsData::zeros(obs_space.dtype, n * len),
            next_obs: ObsData::zeros(obs_space.dtype, n * len),
            obs_space,
            action_space,
            actions: vec![0; n],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            episode_start: vec![false; n],
            state_keys: Vec::new(),
            next_state_keys: Vec::new(),
            update: 0,
            t0: 0,
        }
    }
    /// Number of transitions `T * N`.
    pub fn len(&self) -> usize {
        self.num_steps * self.num_envs
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Scalars per observation.
    pub fn obs_len(&self) -> usize {
        self.obs_space.len()
    }
    /// Store the transition of row `t`.
    pub fn store(&mut self, t: usize, tr: &Transition<'_>) {
        let n = self.num_envs;
        let len = self.obs_len();
        self.obs.write_at(t * n * len, tr.obs);
        self.next_obs.write_at(t * n * len, tr.next_obs);
        self.actions[t * n..(t + 1) * n].copy_from_slice(tr.actions);
        self.rewards[t * n..(t + 1) * n].copy_from_slice(tr.rewards);
        self.terminated[t * n..(t + 1) * n].copy_from_slice(tr.terminated);
        self.truncated[t * n..(t + 1) * n].copy_from_slice(tr.truncated);
        self.episode_start[t * n..(t + 1) * n].copy_from_slice(tr.episode_start);
    }
    /// The transition of row `t`.
    pub fn transition(&self, t: usize) -> Transition<'_> {
        let n = self.num_envs;
        let len = self.obs_len();
        Transition {
            obs: self.obs.as_ref().slice(t * n * len, (t + 1) * n * len),
            next_obs: self.next_obs.as_ref().slice(t * n * len, (t + 1) * n * len),
            actions: &self.actions[t * n..(t + 1) * n],
            rewards: &self.rewards[t * n..(t + 1) * n],
            terminated: &self.terminated[t * n..(t + 1) * n],
            truncated: &self.truncated[t * n..(t + 1) * n],
            episode_start: &self.episode_start[t * n..(t + 1) * n],
        }
    }
    /// Next observation `s_{t+1}` of env `i`.
    pub fn next_obs_at(&self, t: usize, i: usize) -> ObsRef<'_> {
        let len = self.obs_len();
        let k = (t * self.num_envs + i) * len;
        self.next_obs.as_ref().slice(k, k + len)
    }
    /// Episode ended (terminated or truncated) at row `t`, env `i`.
    pub fn done(&self, t: usize, i: usize) -> bool {
        let k = t * self.num_envs + i;
        self.terminated[k] || self.truncated[k]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn std_is_the_population_standard_deviation() {
        assert_eq!(std(&[]), 0.0);
        assert_eq!(std(&[3.0, 3.0]), 0.0);
        assert!((std(&[1.0, 2.0, 3.0, 4.0]) - 1.25f32.sqrt()).abs() < 1e-7);
        let m = RewardMatrix::from_vec(2, 2, vec![1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!((m.mean(), m.std()), (2.5, std(&m.data)));
    }
}
