//! E3B, exploration via elliptical episodic bonuses (code `E`; Henaff et al., *Exploration via
//! Elliptical Episodic Bonuses*, 2022).
//!
//! `I_t = phi(s_t)^T C_t^{-1} phi(s_t)`, `C_t = sum_{j in episode, j < t} phi(s_j) phi(s_j)^T +
//! lambda I` (lambda 0.1), one inverse per env, updated by Sherman-Morrison (computed blockwise, see
//! [`crate::ellipsoid`]) and persistent across rollouts. `phi` is trained by inverse dynamics
//! (cross-entropy of `IDM(phi(s_t), phi(s_{t+1}))` against `a_t`), after the rollout is scored.
//!
//! Deviation from RLeXplore (README, faithfulness table): the ellipsoid is reset *before* scoring
//! the first state of a new episode (`episode_start`); the library scores it against the previous
//! episode. HIRE table: obs RMS, reward RMS.

use std::path::Path;

use candle_core::Device;
use hire_core::norm::{ObsNorm, RewardNorm, RewardScaler};
use hire_core::{IntrinsicReward, ObsRef, ObsSpace, Result, RewardContext, RewardMatrix, Rollout, UpdateStats};
use hire_nn::HireResultExt;
use serde::{Deserialize, Serialize};

use crate::common::*;
use crate::ellipsoid::Ellipsoids;
use crate::nets::InverseDynamics;

/// E3B configuration (defaults: RLeXplore's, except as the README's faithfulness table says).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct E3bConfig {
    pub obs_norm: ObsNorm,
    pub rwd_norm: RewardNorm,
    /// `null`: 512 with the MiniGrid encoder, 128 otherwise.
    pub latent: Option<usize>,
    pub encoder: EncoderChoice,
    pub weight_init: WeightInit,
    pub init_gain: f64,
    /// Ridge of the covariance, `C_0 = lambda I`.
    pub lambda: f32,
    pub lr: f64,
    pub batch_size: usize,
    pub epochs: usize,
    pub update_proportion: f32,
}

impl Default for E3bConfig {
    fn default() -> Self {
        Self {
            obs_norm: ObsNorm::Rms,
            rwd_norm: RewardNorm::Rms,
            latent: None,
            encoder: EncoderChoice::Auto,
            weight_init: WeightInit::Orthogonal,
            init_gain: std::f64::consts::SQRT_2,
            lambda: 0.1,
            lr: 1e-3,
            batch_size: 256,
            epochs: 1,
            update_proportion: 1.0,
        }
    }
}

impl E3bConfig {
    fn train(&self) -> TrainSettings {
        TrainSettings {
            lr: self.lr,
            batch_size: self.batch_size,
            epochs: self.epochs,
            update_proportion: self.update_proportion,
        }
    }

    pub fn validate(&self) -> Result<()> {
        check(self.lambda.is_finite() && self.lambda > 0.0, "lambda", "must be > 0")?;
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

/// The E3B module.
pub struct E3b {
    cfg: E3bConfig,
    space: ObsSpace,
    envs: usize,
    seed: u64,
    updates: u64,
    dev: Device,
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    net: InverseDynamics,
    ell: Ellipsoids,
}

impl E3b {
    pub fn new(ctx: &RewardContext, cfg: E3bConfig) -> Result<Self> {
        cfg.validate()?;
        check(ctx.num_envs > 0, "num_envs", "must be at least 1")?;
        let dev = hire_nn::device(ctx.device)?;
        let kind = cfg.encoder.resolve(&ctx.obs_space);
        let latent = latent_for(cfg.latent, kind, 128);
        let init = cfg.weight_init.to_nn(cfg.init_gain);
        let net = InverseDynamics::new(&ctx.obs_space, ctx.action_space.n, kind, latent, init, cfg.lr, ctx.seed, &dev)?;
        Ok(Self {
            obs_norm: ObsNormalizer::new(cfg.obs_norm, &ctx.obs_space),
            scaler: RewardScaler::new(cfg.rwd_norm),
            ell: Ellipsoids::new(ctx.num_envs, latent, cfg.lambda, &dev)?,
            space: ctx.obs_space.clone(),
            envs: ctx.num_envs,
            seed: ctx.seed,
            updates: 0,
            dev,
            net,
            cfg,
        })
    }

    /// Raw bonuses of a rollout (updates the ellipsoids).
    pub fn raw(&mut self, r: &Rollout) -> Result<Vec<f32>> {
        check_rollout("e3b", r, self.envs, &self.space)?;
        self.obs_norm.update(r.obs.as_ref());
        let h = self.net.embed(&self.obs_norm.apply(r.obs.as_ref()))?;
        self.ell.score(&h, &r.episode_start, r.num_steps)
    }
}

impl IntrinsicReward for E3b {
    fn name(&self) -> &str {
        "e3b"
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
        check_rollout("e3b", r, self.envs, &self.space)?;
        let (x, next_idx) = prepare_pairs(&self.obs_norm, r);
        let train = self.cfg.train();
        let mut stats = UpdateStats::default();
        for _ in 0..train.epochs {
            let batches = train.minibatches(r.len(), &mut rng(update_seed(self.seed, self.updates)));
            stats = self.net.train(&x, &next_idx, &r.actions, &batches)?;
            self.updates += 1;
        }
        Ok(stats)
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let st = State { obs_norm: self.obs_norm.clone(), scaler: self.scaler.clone(), updates: self.updates };
        save_json(&dir.join("e3b.json"), &st)?;
        self.net.nets.save(dir, "nets")?;
        save_tensors(&dir.join("ellipsoids.safetensors"), &[("inverse_covariance", &self.ell.p)])
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        let st: State = load_json(&dir.join("e3b.json"))?;
        let mut t = load_tensors(&dir.join("ellipsoids.safetensors"), &self.dev)?;
        let p = take_tensor(&mut t, "inverse_covariance", &[self.ell.envs, self.ell.dim, self.ell.dim])?;
        self.net.nets.load(dir, "nets")?;
        self.ell.p = p.copy().hire()?;
        self.obs_norm = st.obs_norm;
        self.scaler = st.scaler;
        self.updates = st.updates;
        Ok(())
    }
}

fn default_config() -> serde_json::Value {
    serde_json::to_value(E3bConfig::default()).unwrap_or_default()
}

fn build(ctx: &RewardContext, cfg: &serde_json::Value) -> Result<Box<dyn IntrinsicReward>> {
    Ok(Box::new(E3b::new(ctx, parse_config("e3b", cfg)?)?))
}

hire_core::inventory::submit! {
    hire_core::RewardEntry {
        name: "e3b",
        code: Some("E"),
        display: "E3B",
        summary: "elliptical episodic bonus phi^T C^-1 phi over an inverse-dynamics embedding, per env",
        crate_name: env!("CARGO_PKG_NAME"),
        paper_order: Some(3),
        default_config,
        build,
    }
}
