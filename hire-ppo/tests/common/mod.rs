//! Shared test helpers: envs from hire-envs, an extrinsic-only hook and a small count-based
//! intrinsic hook (with warm-up and saved state) to exercise the hook paths.
#![allow(dead_code)]

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use hire_core::hybrid::{ComponentStats, HookOutput};
use hire_core::{
    EnvOptions, Error, HybridReward, ObsRef, Result, RewardContext, RewardHook, RewardMatrix, Rollout, Spec,
    Transition, VecEnv,
};

pub fn env(id: &str, n: usize) -> Box<dyn VecEnv> {
    hire_envs::make(id, &EnvOptions { num_envs: n, ..Default::default() }).unwrap()
}

/// The hook of the spec `extrinsic` (no modules).
pub fn extrinsic_hook(env: &dyn VecEnv, steps: usize) -> Box<dyn RewardHook> {
    let ctx = RewardContext {
        obs_space: env.obs_space(),
        action_space: env.action_space(),
        num_envs: env.num_envs(),
        num_steps: steps,
        seed: 0,
        device: hire_core::Device::Cpu,
    };
    Box::new(HybridReward::build(&Spec::Extrinsic, &ctx, &BTreeMap::new()).unwrap())
}

/// `1 / sqrt(n(s'))` over hashes of next observations, counted in `watch`; warm-up observations
/// are counted too. Its state is saved, so resume tests cover `hook.save`/`load`.
#[derive(Default)]
pub struct CountHook {
    pub counts: HashMap<u64, u32>,
    pub warmup_seen: usize,
    pub watched: usize,
}

fn hash(o: ObsRef<'_>) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for i in 0..o.len() {
        h = (h ^ o.get_f32(i) as u64).wrapping_mul(0x100000001b3);
    }
    h
}

impl RewardHook for CountHook {
    fn is_extrinsic(&self) -> bool {
        false
    }
    fn component_names(&self) -> Vec<String> {
        vec!["count".into()]
    }
    fn watch(&mut self, step: &Transition<'_>) -> Result<()> {
        let n = step.actions.len();
        let len = step.next_obs.len() / n;
        for i in 0..n {
            *self.counts.entry(hash(step.next_obs.slice(i * len, (i + 1) * len))).or_default() += 1;
        }
        self.watched += 1;
        Ok(())
    }
    fn wants_obs_warmup(&self) -> bool {
        true
    }
    fn warmup(&mut self, obs: ObsRef<'_>, count: usize) -> Result<()> {
        if !obs.len().is_multiple_of(count) {
            return Err(Error::Invalid("warm-up batch".into()));
        }
        self.warmup_seen += count;
        Ok(())
    }
    fn compute(&mut self, r: &Rollout) -> Result<HookOutput> {
        let mut m = RewardMatrix::zeros(r.num_steps, r.num_envs);
        for t in 0..r.num_steps {
            for i in 0..r.num_envs {
                let c = self.counts.get(&hash(r.next_obs_at(t, i))).copied().unwrap_or(1).max(1);
                *m.at_mut(t, i) = 1.0 / (c as f32).sqrt();
            }
        }
        let components = vec![ComponentStats { name: "count".into(), mean: m.mean(), std: m.std() }];
        Ok(HookOutput { fused: m, components, parts: Vec::new(), compute_s: 0.0 })
    }
    fn save(&self, dir: &Path) -> Result<()> {
        let mut v: Vec<(u64, u32)> = self.counts.iter().map(|(k, v)| (*k, *v)).collect();
        v.sort();
        let text = serde_json::to_string(&(v, self.warmup_seen, self.watched)).unwrap();
        std::fs::write(dir.join("count.json"), text).map_err(|e| Error::io(dir, e))
    }
    fn load(&mut self, dir: &Path) -> Result<()> {
        let text = std::fs::read_to_string(dir.join("count.json")).map_err(|e| Error::io(dir, e))?;
        let (v, w, n): (Vec<(u64, u32)>, usize, usize) = serde_json::from_str(&text).unwrap();
        self.counts = v.into_iter().collect();
        self.warmup_seen = w;
        self.watched = n;
        Ok(())
    }
}
