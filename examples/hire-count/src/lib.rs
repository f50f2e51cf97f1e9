//! An intrinsic reward written outside hire: a visit-count bonus `1 / sqrt(N(s))`.
//!
//! `N(s)` counts visits of the (hashed) next observation `s_{t+1}`, either within the current
//! episode of each env (`mode = "episodic"`, reset at episode boundaries) or over the whole run
//! (`mode = "lifelong"`, one table shared by all envs). It shows everything a third-party reward
//! needs: a config with defaults, `watch`/`compute`, state save/load, and one `inventory::submit!`.
//!
//! A binary must name this crate (`use hire_count as _;`) or the linker drops the registration.

use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::path::Path;

use hire_core::norm::{RewardNorm, RewardScaler};
use hire_core::{
    Error, IntrinsicReward, ObsRef, Result, RewardContext, RewardEntry, RewardMatrix, Rollout, Transition,
};
use serde::{Deserialize, Serialize};

/// Where visits are counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CountMode {
    Episodic,
    Lifelong,
}

/// Configuration of the `count` reward.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CountConfig {
    pub mode: CountMode,
    pub rwd_norm: RewardNorm,
}

impl Default for CountConfig {
    fn default() -> Self {
        Self { mode: CountMode::Episodic, rwd_norm: RewardNorm::None }
    }
}

/// The visit-count reward.
#[derive(Debug)]
pub struct VisitCount {
    cfg: CountConfig,
    num_envs: usize,
    obs_len: usize,
    /// One table per env (episodic) or a single shared one (lifelong).
    tables: Vec<HashMap<u64, u32>>,
    /// Raw bonuses recorded by `watch`, row by row, for the next `compute`.
    pending: Vec<f32>,
    scaler: RewardScaler,
}

fn hash_obs(obs: ObsRef<'_>) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    match obs {
        ObsRef::U8(v) => v.hash(&mut h),
        ObsRef::F32(v) => v.iter().for_each(|x| x.to_bits().hash(&mut h)),
    }
    h.finish()
}

impl VisitCount {
    /// A fresh counter for `ctx`.
    pub fn new(ctx: &RewardContext, cfg: CountConfig) -> Self {
        let tables = match cfg.mode {
            CountMode::Episodic => vec![HashMap::new(); ctx.num_envs],
            CountMode::Lifelong => vec![HashMap::new()],
        };
        Self {
            scaler: RewardScaler::new(cfg.rwd_norm),
            cfg,
            num_envs: ctx.num_envs,
            obs_len: ctx.obs_space.len(),
            tables,
            pending: Vec::new(),
        }
    }
}

impl IntrinsicReward for VisitCount {
    fn name(&self) -> &str {
        "count"
    }

    fn watch(&mut self, step: &Transition<'_>) -> Result<()> {
        for i in 0..self.num_envs {
            let table = match self.cfg.mode {
                CountMode::Episodic => &mut self.tables[i],
                CountMode::Lifelong => &mut self.tables[0],
            };
            let s = step.next_obs.slice(i * self.obs_len, (i + 1) * self.obs_len);
            let n = table.entry(hash_obs(s)).or_insert(0);
            *n += 1;
            self.pending.push(1.0 / (*n as f32).sqrt());
            if self.cfg.mode == CountMode::Episodic && (step.terminated[i] || step.truncated[i]) {
                table.clear();
            }
        }
        Ok(())
    }

    fn compute(&mut self, rollout: &Rollout) -> Result<RewardMatrix> {
        let want = rollout.len();
        if self.pending.len() != want {
            return Err(Error::reward(
                "count",
                format!("watched {} transitions but the rollout has {want}", self.pending.len()),
            ));
        }
        let mut data = std::mem::take(&mut self.pending);
        self.scaler.scale(&mut data);
        RewardMatrix::from_vec(rollout.num_steps, rollout.num_envs, data)
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let state = serde_json::json!({ "tables": self.tables, "scaler": self.scaler });
        let path = dir.join("count.json");
        std::fs::write(&path, state.to_string()).map_err(|e| Error::io(&path, e))
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        let path = dir.join("count.json");
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| Error::Config(format!("{}: {e}", path.display())))?;
        self.tables = serde_json::from_value(v["tables"].clone()).map_err(Error::backend)?;
        self.scaler = serde_json::from_value(v["scaler"].clone()).map_err(Error::backend)?;
        Ok(())
    }
}

fn build(ctx: &RewardContext, cfg: &serde_json::Value) -> Result<Box<dyn IntrinsicReward>> {
    let cfg: CountConfig =
        serde_json::from_value(cfg.clone()).map_err(|e| Error::Config(format!("reward `count`: {e}")))?;
    Ok(Box::new(VisitCount::new(ctx, cfg)))
}

hire_core::inventory::submit! {
    RewardEntry {
        name: "count",
        code: None,
        display: "Count",
        summary: "visit-count bonus 1/sqrt(N(s)) over hashed observations (episodic or lifelong)",
        crate_name: env!("CARGO_PKG_NAME"),
        paper_order: None,
        default_config: || serde_json::to_value(CountConfig::default()).unwrap_or_default(),
        build,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hire_core::{ActionSpace, ObsSpace};

    fn ctx(n: usize) -> RewardContext {
        RewardContext {
            obs_space: ObsSpace::image(1, 1, 1, 10.0),
            action_space: ActionSpace { n: 3 },
            num_envs: n,
            num_steps: 3,
            seed: 0,
            device: hire_core::Device::Cpu,
        }
    }

    fn run(mode: CountMode, next: &[[u8; 2]; 3], done: &[[bool; 2]; 3]) -> Vec<f32> {
        let mut r = VisitCount::new(&ctx(2), CountConfig { mode, rwd_norm: RewardNorm::None });
        let mut rollout = Rollout::new(3, 2, ObsSpace::image(1, 1, 1, 10.0), ActionSpace { n: 3 });
        for t in 0..3 {
            let tr = Transition {
                obs: ObsRef::U8(&[0, 0]),
                actions: &[0, 0],
                rewards: &[0.0, 0.0],
                terminated: &done[t],
                truncated: &[false, false],
                next_obs: ObsRef::U8(&next[t]),
                episode_start: &[false, false],
            };
            r.watch(&tr).unwrap();
            rollout.store(t, &tr);
        }
        r.compute(&rollout).unwrap().data
    }

    #[test]
    fn episodic_counts_reset_at_episode_end() {
        let next = [[1, 5], [1, 5], [1, 5]];
        let done = [[false, true], [false, false], [false, false]];
        let out = run(CountMode::Episodic, &next, &done);
        let s2 = 1.0 / 2f32.sqrt();
        let s3 = 1.0 / 3f32.sqrt();
        // env 0 sees state 1 three times; env 1's episode ends after the first visit.
        assert_eq!(out, vec![1.0, 1.0, s2, 1.0, s3, s2]);
    }

    #[test]
    fn lifelong_counts_are_shared_across_envs() {
        let next = [[1, 1], [2, 1], [2, 3]];
        let done = [[false; 2]; 3];
        let out = run(CountMode::Lifelong, &next, &done);
        assert_eq!(out, vec![1.0, 1.0 / 2f32.sqrt(), 1.0, 1.0 / 3f32.sqrt(), 1.0 / 2f32.sqrt(), 1.0]);
    }
}
