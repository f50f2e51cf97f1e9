//! An intrinsic reward written outside hire: a visit-count bonus `1 / sqrt(N(s))`.
//!
//! `N(s)` counts visits of the (hashed) next observation `s_{t+1}`, either within the current
//! episode of each env (`mode = "episodic"`, reset at episode boundaries) or over the whole run
//! (`mode = "lifelong"`, one table shared by all envs).
//!
//! It shows what a third-party reward writes with hire-rewards' adapter: a config with defaults,
//! the formula over a rollout, the state the adapter does not know about (a JSON file, with the
//! adapter's state-file helpers), and one `register_reward!`. The adapter supplies the reward
//! normaliser, the life cycle, the state file of the normaliser and the config parsing.
//!
//! A binary must name this crate (`use hire_count as _;`) or the linker drops the registration.

use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::path::Path;

use hire_core::norm::{ObsNorm, RewardNorm};
use hire_core::{ObsRef, Result, Rollout};
use hire_rewards::adapter::{Formula, Io, Module, ModuleConfig, Norms, Setup, Shared};
use hire_rewards::common::{load_json, save_json};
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
pub struct CountConfig {
    pub mode: CountMode,
    pub rwd_norm: RewardNorm,
}

impl Default for CountConfig {
    fn default() -> Self {
        Self { mode: CountMode::Episodic, rwd_norm: RewardNorm::None }
    }
}

impl ModuleConfig for CountConfig {
    /// Counts read raw observations: no observation normaliser, no networks.
    fn shared(&self) -> Shared<'_> {
        Shared { norms: Norms::new(ObsNorm::None, self.rwd_norm), net: None, train: None }
    }
}

/// The visit tables: one per env (episodic) or a single shared one (lifelong).
#[derive(Debug)]
pub struct Counts {
    mode: CountMode,
    tables: Vec<HashMap<u64, u32>>,
}

/// The visit-count reward.
pub type VisitCount = Module<Counts>;

fn hash_obs(obs: ObsRef<'_>) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    match obs {
        ObsRef::U8(v) => v.hash(&mut h),
        ObsRef::F32(v) => v.iter().for_each(|x| x.to_bits().hash(&mut h)),
    }
    h.finish()
}

impl Formula for Counts {
    type Config = CountConfig;
    type Prepared = ();
    const NAME: &'static str = "count";

    fn build(s: &mut Setup<'_>, cfg: &CountConfig) -> Result<Self> {
        let tables = match cfg.mode {
            CountMode::Episodic => s.ctx.num_envs,
            CountMode::Lifelong => 1,
        };
        Ok(Self { mode: cfg.mode, tables: vec![HashMap::new(); tables] })
    }

    /// `1 / sqrt(N(s_{t+1}))`, counting each `s_{t+1}` as it is visited, step by step.
    fn raw(&mut self, _: &Io<'_>, r: &Rollout) -> Result<(Vec<f32>, Option<()>)> {
        let (n, len) = (r.num_envs, r.obs_len());
        let mut out = Vec::with_capacity(r.len());
        for t in 0..r.num_steps {
            let step = r.transition(t);
            for i in 0..n {
                let table = &mut self.tables[if self.mode == CountMode::Episodic { i } else { 0 }];
                let visits = table.entry(hash_obs(step.next_obs.slice(i * len, (i + 1) * len))).or_insert(0);
                *visits += 1;
                out.push(1.0 / (*visits as f32).sqrt());
                if self.mode == CountMode::Episodic && (step.terminated[i] || step.truncated[i]) {
                    table.clear();
                }
            }
        }
        Ok((out, None))
    }

    fn save(&self, dir: &Path, _: &Io<'_>) -> Result<()> {
        save_json(&dir.join("tables.json"), &self.tables)
    }

    fn load(&mut self, dir: &Path, _: &Io<'_>) -> Result<()> {
        self.tables = load_json(&dir.join("tables.json"))?;
        Ok(())
    }
}

hire_rewards::register_reward! {
    VisitCount {
        display: "Count",
        summary: "visit-count bonus 1/sqrt(N(s)) over hashed observations (episodic or lifelong)",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hire_core::{ActionSpace, IntrinsicReward, ObsSpace, RewardContext, Transition};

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
        let mut r = VisitCount::new(&ctx(2), CountConfig { mode, rwd_norm: RewardNorm::None }).unwrap();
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

    #[test]
    fn tables_survive_save_and_load() {
        let (c, cfg) = (ctx(2), CountConfig { mode: CountMode::Lifelong, rwd_norm: RewardNorm::None });
        let mut a = VisitCount::new(&c, cfg.clone()).unwrap();
        let mut r = Rollout::new(3, 2, ObsSpace::image(1, 1, 1, 10.0), ActionSpace { n: 3 });
        r.next_obs = hire_core::ObsData::U8(vec![1, 1, 2, 1, 2, 3]);
        a.compute(&r).unwrap();
        let dir = std::env::temp_dir().join(format!("hire-count-state-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        a.save(&dir).unwrap();
        let mut b = VisitCount::new(&c, cfg).unwrap();
        b.load(&dir).unwrap();
        assert_eq!(a.compute(&r).unwrap().data, b.compute(&r).unwrap().data);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
