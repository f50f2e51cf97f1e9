//! NovelD, novelty difference (Zhang et al., *NovelD: A Simple yet Effective Exploration
//! Criterion*, 2021).
//!
//! ```text
//! I_t = max(nov(s_{t+1}) - alpha * nov(s_t), 0) * 1[N_ep(s_{t+1}) = 1],    alpha = 0.5
//! nov(s) = ||f_pred(s) - f_target(s)||_2
//! ```
//!
//! `nov` is RND's novelty: a fixed random target network and a predictor trained to match it
//! (masked MSE on `s_{t+1}`, as hire's [`crate::rnd`]), both as they were during the rollout.
//! `N_ep(s_{t+1})` counts exact observations within the current episode of the env, reset at
//! episode starts ([`crate::visits`]): only the first visit of a state in an episode is paid.
//!
//! Choices (no library has NovelD; README, faithfulness table): `nov` is the paper's L2 norm of the
//! prediction error (not RND's mean of squares) and is not normalised before the difference; the
//! reward normaliser (RMS: divide by the running std) acts on `I_t` afterwards. Dividing `nov` by a
//! running scale first would change nothing after it, since `max(a - alpha b, 0)` is
//! 1-homogeneous, and centring `nov` would change what `alpha` means. `nov(s_t)` and
//! `nov(s_{t+1})` come from one pass over the rollout's distinct observations. Defaults: obs RMS
//! and reward RMS (RND's), latent 128 (512 with the MiniGrid encoder).

use std::path::Path;

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use hire_core::norm::{ObsNorm, RewardNorm, RewardScaler};
use hire_core::{IntrinsicReward, ObsRef, ObsSpace, Result, RewardContext, RewardMatrix, Rollout, UpdateStats};
use hire_nn::{Builder, Encoder, HireResultExt};
use serde::{Deserialize, Serialize};

use crate::common::*;
use crate::nets::{Trained, encode_all, encoder, gather_input, load_varmap, masked_mean, mse, save_varmap};
use crate::visits::EpisodicCounts;

/// NovelD configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NovelDConfig {
    pub obs_norm: ObsNorm,
    pub rwd_norm: RewardNorm,
    /// `null`: 512 with the MiniGrid encoder, 128 otherwise.
    pub latent: Option<usize>,
    pub encoder: EncoderChoice,
    pub weight_init: WeightInit,
    pub init_gain: f64,
    /// The weight of the current state's novelty (the paper's 0.5).
    pub alpha: f32,
    pub lr: f64,
    pub batch_size: usize,
    pub epochs: usize,
    pub update_proportion: f32,
}

impl Default for NovelDConfig {
    fn default() -> Self {
        Self {
            obs_norm: ObsNorm::Rms,
            rwd_norm: RewardNorm::Rms,
            latent: None,
            encoder: EncoderChoice::Auto,
            weight_init: WeightInit::Orthogonal,
            init_gain: std::f64::consts::SQRT_2,
            alpha: 0.5,
            lr: 1e-3,
            batch_size: 256,
            epochs: 1,
            update_proportion: 1.0,
        }
    }
}

impl NovelDConfig {
    fn train(&self) -> TrainSettings {
        TrainSettings {
            lr: self.lr,
            batch_size: self.batch_size,
            epochs: self.epochs,
            update_proportion: self.update_proportion,
        }
    }

    pub fn validate(&self) -> Result<()> {
        check(self.alpha.is_finite() && self.alpha >= 0.0, "alpha", "must be >= 0")?;
        check(self.latent != Some(0), "latent", "must be positive")?;
        check(self.init_gain.is_finite() && self.init_gain > 0.0, "init_gain", "must be positive")?;
        self.train().validate()
    }
}

/// The NovelD reward from the novelty of every row (row `k` is `s_t` of transition `k`, row
/// `next_idx[k]` its `s_{t+1}`) and the episodic counts `N_ep(s_{t+1})`.
pub fn novelty_difference(nov: &[f32], next_idx: &[u32], visits: &[u32], alpha: f32) -> Vec<f32> {
    next_idx
        .iter()
        .zip(visits)
        .enumerate()
        .map(|(k, (&j, &n))| if n == 1 { (nov[j as usize] - alpha * nov[k]).max(0.0) } else { 0.0 })
        .collect()
}

#[derive(Serialize, Deserialize)]
struct State {
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    counts: EpisodicCounts,
    updates: u64,
}

/// The normalised rows of the last scored rollout and the target's embeddings of them.
#[derive(Debug)]
struct TargetCache {
    key: (u64, u64, usize),
    x: Vec<f32>,
    next_idx: Vec<u32>,
    target: Tensor,
}

/// The NovelD module.
pub struct NovelD {
    cfg: NovelDConfig,
    space: ObsSpace,
    envs: usize,
    seed: u64,
    updates: u64,
    dev: Device,
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    counts: EpisodicCounts,
    predictor: Encoder,
    nets: Trained,
    target_vm: VarMap,
    target: Encoder,
    cache: Option<TargetCache>,
}

impl NovelD {
    pub fn new(ctx: &RewardContext, cfg: NovelDConfig) -> Result<Self> {
        cfg.validate()?;
        check(ctx.num_envs > 0, "num_envs", "must be at least 1")?;
        let dev = hire_nn::device(ctx.device)?;
        let kind = cfg.encoder.resolve(&ctx.obs_space);
        let latent = latent_for(cfg.latent, kind, 128);
        let init = cfg.weight_init.to_nn(cfg.init_gain);
        let (vm, target_vm) = (VarMap::new(), VarMap::new());
        let mut r = rng(ctx.seed);
        let predictor = encoder(&mut Builder::new(&vm, &dev, &mut r), "predictor", &ctx.obs_space, kind, latent, init)?;
        let target =
            encoder(&mut Builder::new(&target_vm, &dev, &mut r), "target", &ctx.obs_space, kind, latent, init)?;
        Ok(Self {
            obs_norm: ObsNormalizer::new(cfg.obs_norm, &ctx.obs_space),
            scaler: RewardScaler::new(cfg.rwd_norm),
            counts: EpisodicCounts::new(ctx.num_envs),
            nets: Trained::new(vm, cfg.lr)?,
            space: ctx.obs_space.clone(),
            envs: ctx.num_envs,
            seed: ctx.seed,
            updates: 0,
            dev,
            predictor,
            target_vm,
            target,
            cache: None,
            cfg,
        })
    }

    fn key(r: &Rollout) -> (u64, u64, usize) {
        (r.update, r.t0, r.len())
    }

    /// `nov` of every row of `x` (normalised observations) and the target's embeddings of them.
    fn novelty(&self, x: &[f32]) -> Result<(Vec<f32>, Tensor)> {
        let target = encode_all(&self.target, x, &self.space, &self.dev)?;
        let pred = encode_all(&self.predictor, x, &self.space, &self.dev)?;
        let sq = (&pred - &target).and_then(|d| d.sqr()).and_then(|d| d.sum(1)).hire()?;
        Ok((to_vec(&sq)?.into_iter().map(f32::sqrt).collect(), target))
    }

    /// Raw rewards of a rollout (before the reward normaliser); counts the rollout's visits.
    pub fn raw(&mut self, r: &Rollout) -> Result<Vec<f32>> {
        check_rollout("noveld", r, self.envs, &self.space)?;
        self.obs_norm.update(r.obs.as_ref());
        let (x, next_idx) = prepare_pairs(&self.obs_norm, r);
        let (nov, target) = self.novelty(&x)?;
        let visits = self.counts.visit_next(r);
        let out = novelty_difference(&nov, &next_idx, &visits, self.cfg.alpha);
        self.cache = Some(TargetCache { key: Self::key(r), x, next_idx, target });
        Ok(out)
    }
}

impl IntrinsicReward for NovelD {
    fn name(&self) -> &str {
        "noveld"
    }

    fn wants_obs_warmup(&self) -> bool {
        self.obs_norm.is_rms()
    }

    fn warmup(&mut self, obs: ObsRef<'_>, _count: usize) -> Result<()> {
        self.obs_norm.update(obs);
        Ok(())
    }

    fn compute(&mut self, r: &Rollout) -> Result<RewardMatrix> {
        let mut raw = self.raw(r)?;
        self.scaler.scale(&mut raw);
        RewardMatrix::from_vec(r.num_steps, r.num_envs, raw)
    }

    fn update(&mut self, r: &Rollout) -> Result<UpdateStats> {
        check_rollout("noveld", r, self.envs, &self.space)?;
        let cache = match self.cache.take() {
            Some(c) if c.key == Self::key(r) => c,
            _ => {
                let (x, next_idx) = prepare_pairs(&self.obs_norm, r);
                let target = encode_all(&self.target, &x, &self.space, &self.dev)?;
                TargetCache { key: Self::key(r), x, next_idx, target }
            }
        };
        // As RND: the predictor learns the target on s_{t+1}.
        let train = self.cfg.train();
        let (mut loss_sum, mut nb) = (0.0f32, 0usize);
        for _ in 0..train.epochs {
            let batches = train.minibatches(r.len(), &mut rng(update_seed(self.seed, self.updates)));
            for (idx, mask) in &batches {
                let rows: Vec<u32> = idx.iter().map(|&k| cache.next_idx[k as usize]).collect();
                let ix = Tensor::from_slice(&rows, rows.len(), &self.dev).hire()?;
                let tgt = cache.target.index_select(&ix, 0).hire()?;
                let (pred, tape) =
                    self.predictor.forward_tape(&gather_input(&cache.x, &rows, &self.space, &self.dev)?).hire()?;
                let loss = masked_mean(&mse(&pred, &tgt)?, mask, &self.dev)?;
                self.nets.step(&loss, tape)?;
                loss_sum += loss.to_scalar::<f32>().hire()?;
                nb += 1;
            }
            self.updates += 1;
        }
        Ok(UpdateStats { losses: vec![("distillation_loss".into(), loss_sum / nb.max(1) as f32)] })
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let st = State {
            obs_norm: self.obs_norm.clone(),
            scaler: self.scaler.clone(),
            counts: self.counts.clone(),
            updates: self.updates,
        };
        save_json(&dir.join("noveld.json"), &st)?;
        self.nets.save(dir, "predictor")?;
        save_varmap(&self.target_vm, &dir.join("target.safetensors"))
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        let st: State = load_json(&dir.join("noveld.json"))?;
        self.nets.load(dir, "predictor")?;
        load_varmap(&mut self.target_vm, &dir.join("target.safetensors"))?;
        self.obs_norm = st.obs_norm;
        self.scaler = st.scaler;
        self.counts = st.counts;
        self.updates = st.updates;
        self.cache = None;
        Ok(())
    }
}

fn default_config() -> serde_json::Value {
    serde_json::to_value(NovelDConfig::default()).unwrap_or_default()
}

fn build(ctx: &RewardContext, cfg: &serde_json::Value) -> Result<Box<dyn IntrinsicReward>> {
    Ok(Box::new(NovelD::new(ctx, parse_config("noveld", cfg)?)?))
}

hire_core::inventory::submit! {
    hire_core::RewardEntry {
        name: "noveld",
        code: None,
        display: "NovelD",
        summary: "max(nov(s') - 0.5 nov(s), 0) on a state's first visit in the episode, nov = RND error",
        crate_name: env!("CARGO_PKG_NAME"),
        paper_order: None,
        default_config,
        build,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hire_core::{ActionSpace, ObsData};

    #[test]
    fn novelty_difference_pays_first_visits_only_and_clips_at_zero() {
        // Rows' novelty: 4, 1, 3; transitions 0 -> 1, 1 -> 2, 2 -> 0, 0 -> 2 (a second visit).
        let nov = [4.0, 1.0, 3.0];
        let got = novelty_difference(&nov, &[1, 2, 0, 2], &[1, 1, 1, 2], 0.5);
        assert_eq!(got, vec![0.0, 3.0 - 0.5, 4.0 - 1.5, 0.0]);
    }

    #[test]
    fn module_scores_rnd_norm_differences_on_first_visits() {
        let ctx = RewardContext {
            obs_space: ObsSpace::vector(2),
            action_space: ActionSpace { n: 3 },
            num_envs: 2,
            num_steps: 3,
            seed: 5,
            device: hire_core::Device::Cpu,
        };
        let cfg = NovelDConfig { latent: Some(8), obs_norm: ObsNorm::None, ..Default::default() };
        let mut m = NovelD::new(&ctx, cfg).unwrap();
        let mut r = Rollout::new(3, 2, ObsSpace::vector(2), ActionSpace { n: 3 });
        // Env 0 walks a -> b -> c -> a; env 1 starts a new episode at t = 2 and revisits b.
        let (a, b, c) = ([0.0, 1.0], [1.0, 0.5], [-1.0, 2.0]);
        let obs = [a, a, b, b, c, b];
        let next = [b, b, c, a, a, b];
        r.obs = ObsData::F32(obs.concat());
        r.next_obs = ObsData::F32(next.concat());
        r.episode_start = vec![true, true, false, false, false, true];
        // Direct: nov from the two networks' outputs, one observation at a time.
        let nov = |s: [f32; 2]| {
            let x = Tensor::from_slice(&s, (1, 2), &Device::Cpu).unwrap();
            let d = (m.predictor.forward(&x).unwrap() - m.target.forward(&x).unwrap()).unwrap();
            d.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap().sqrt()
        };
        // N_ep(s_{t+1}) = 1 by hand (k = 2t + env): env 0 visits a, b, c, then a again; env 1
        // visits a, b, then a again, and its new episode starts at b and steps onto b again.
        let first = [true, true, true, false, false, false];
        let want: Vec<f32> =
            (0..6).map(|k| if first[k] { (nov(next[k]) - 0.5 * nov(obs[k])).max(0.0) } else { 0.0 }).collect();
        let got = m.raw(&r).unwrap();
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-5 * w.max(1.0), "{got:?} vs {want:?}");
        }
        assert!(want.iter().filter(|&&w| w > 0.0).count() >= 2, "{want:?}");
    }
}
