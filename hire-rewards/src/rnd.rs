//! RND, random network distillation (Burda et al., *Exploration by Random Network Distillation*,
//! 2019).
//!
//! `I_t = mean_l (f_pred(s_{t+1}) - f_target(s_{t+1}))_l^2`, computed before the update; the
//! predictor is then trained on the same `s_{t+1}` (masked MSE). Predictor and frozen target share
//! the encoder architecture. Deviation from RLeXplore (README, faithfulness table): trained on
//! `s_{t+1}` like it is scored (the library trains on `s_t`). Defaults: obs RMS, reward RMS, latent
//! 128 (512 with the MiniGrid encoder).
//!
//! The target's embeddings of the rollout are computed once in `compute` and reused by `update`.

use std::path::Path;

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use hire_core::norm::{ObsNorm, RewardNorm, RewardScaler};
use hire_core::{IntrinsicReward, ObsRef, ObsSpace, Result, RewardContext, RewardMatrix, Rollout, UpdateStats};
use hire_nn::{Builder, Encoder, HireResultExt};
use serde::{Deserialize, Serialize};

use crate::common::*;
use crate::nets::{Trained, encode_all, encoder, gather_input, load_varmap, masked_mean, mse, save_varmap};

/// RND configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RndConfig {
    pub obs_norm: ObsNorm,
    pub rwd_norm: RewardNorm,
    /// `null`: 512 with the MiniGrid encoder, 128 otherwise.
    pub latent: Option<usize>,
    pub encoder: EncoderChoice,
    pub weight_init: WeightInit,
    pub init_gain: f64,
    pub lr: f64,
    pub batch_size: usize,
    pub epochs: usize,
    pub update_proportion: f32,
}

impl Default for RndConfig {
    fn default() -> Self {
        Self {
            obs_norm: ObsNorm::Rms,
            rwd_norm: RewardNorm::Rms,
            latent: None,
            encoder: EncoderChoice::Auto,
            weight_init: WeightInit::Orthogonal,
            init_gain: std::f64::consts::SQRT_2,
            lr: 1e-3,
            batch_size: 256,
            epochs: 1,
            update_proportion: 1.0,
        }
    }
}

impl RndConfig {
    fn train(&self) -> TrainSettings {
        TrainSettings {
            lr: self.lr,
            batch_size: self.batch_size,
            epochs: self.epochs,
            update_proportion: self.update_proportion,
        }
    }

    pub fn validate(&self) -> Result<()> {
        check(self.latent != Some(0), "latent", "must be positive")?;
        check(self.init_gain.is_finite() && self.init_gain > 0.0, "init_gain", "must be positive")?;
        self.train().validate()
    }
}

#[derive(Serialize, Deserialize)]
struct State {
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    updates: u64,
}

/// The target's embeddings of the last scored rollout, keyed by its update index and size.
#[derive(Debug)]
struct TargetCache {
    key: (u64, u64, usize),
    x: Vec<f32>,
    target: Tensor,
}

/// The RND module.
pub struct Rnd {
    cfg: RndConfig,
    space: ObsSpace,
    envs: usize,
    seed: u64,
    updates: u64,
    dev: Device,
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    predictor: Encoder,
    nets: Trained,
    target_vm: VarMap,
    target: Encoder,
    cache: Option<TargetCache>,
}

impl Rnd {
    pub fn new(ctx: &RewardContext, cfg: RndConfig) -> Result<Self> {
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

    /// Raw prediction errors on `s_{t+1}` (before any normalisation).
    pub fn raw(&mut self, r: &Rollout) -> Result<Vec<f32>> {
        check_rollout("rnd", r, self.envs, &self.space)?;
        // The statistics follow what RND sees: next observations.
        self.obs_norm.update(r.next_obs.as_ref());
        let x = self.obs_norm.apply(r.next_obs.as_ref());
        let target = encode_all(&self.target, &x, &self.space, &self.dev)?;
        let pred = encode_all(&self.predictor, &x, &self.space, &self.dev)?;
        let err = to_vec(&mse(&pred, &target)?)?;
        self.cache = Some(TargetCache { key: Self::key(r), x, target });
        Ok(err)
    }
}

impl IntrinsicReward for Rnd {
    fn name(&self) -> &str {
        "rnd"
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
        check_rollout("rnd", r, self.envs, &self.space)?;
        let cache = match self.cache.take() {
            Some(c) if c.key == Self::key(r) => c,
            _ => {
                let x = self.obs_norm.apply(r.next_obs.as_ref());
                let target = encode_all(&self.target, &x, &self.space, &self.dev)?;
                TargetCache { key: Self::key(r), x, target }
            }
        };
        let train = self.cfg.train();
        let mut loss_sum = 0.0f32;
        let mut nb = 0usize;
        for _ in 0..train.epochs {
            let batches = train.minibatches(r.len(), &mut rng(update_seed(self.seed, self.updates)));
            for (idx, mask) in &batches {
                let inp = gather_input(&cache.x, idx, &self.space, &self.dev)?;
                let ix = Tensor::from_slice(idx, idx.len(), &self.dev).hire()?;
                let tgt = cache.target.index_select(&ix, 0).hire()?;
                let (pred, tape) = self.predictor.forward_tape(&inp).hire()?;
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
        let st = State { obs_norm: self.obs_norm.clone(), scaler: self.scaler.clone(), updates: self.updates };
        save_json(&dir.join("rnd.json"), &st)?;
        self.nets.save(dir, "predictor")?;
        save_varmap(&self.target_vm, &dir.join("target.safetensors"))
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        let st: State = load_json(&dir.join("rnd.json"))?;
        self.nets.load(dir, "predictor")?;
        load_varmap(&mut self.target_vm, &dir.join("target.safetensors"))?;
        self.obs_norm = st.obs_norm;
        self.scaler = st.scaler;
        self.updates = st.updates;
        self.cache = None;
        Ok(())
    }
}

fn default_config() -> serde_json::Value {
    serde_json::to_value(RndConfig::default()).unwrap_or_default()
}

fn build(ctx: &RewardContext, cfg: &serde_json::Value) -> Result<Box<dyn IntrinsicReward>> {
    Ok(Box::new(Rnd::new(ctx, parse_config("rnd", cfg)?)?))
}

hire_core::inventory::submit! {
    hire_core::RewardEntry {
        name: "rnd",
        code: None,
        display: "RND",
        summary: "random network distillation error on s_{t+1}",
        crate_name: env!("CARGO_PKG_NAME"),
        paper_order: None,
        default_config,
        build,
    }
}
