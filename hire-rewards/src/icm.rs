//! ICM, the intrinsic curiosity module (code `I`; Pathak et al., *Curiosity-driven Exploration by
//! Self-supervised Prediction*, 2017).
//!
//! `I_t = mean_l (phi(s_{t+1}) - FDM(phi(s_t), a_t))_l^2` with the networks as they were during
//! the rollout. Training, one epoch after scoring: `CE(IDM(phi(s_t), phi(s_{t+1})), a_t) +
//! MSE(FDM(phi(s_t), a_t), sg[phi(s_{t+1})])`, weighted 1:1, masked by the update proportion.
//!
//! Deviation from RLeXplore (README, faithfulness table): the forward loss's target `phi(s_{t+1})`
//! is detached (the library lets the forward loss pull the target embedding, which can collapse
//! it). HIRE table: obs none (/max), reward RMS.

use std::path::Path;

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use hire_core::norm::{ObsNorm, RewardNorm, RewardScaler};
use hire_core::{IntrinsicReward, ObsRef, ObsSpace, Result, RewardContext, RewardMatrix, Rollout, UpdateStats};
use hire_nn::{Builder, Encoder, HireResultExt};
use serde::{Deserialize, Serialize};

use crate::common::*;
use crate::nets::{
    Mlp, Trained, accuracy, cross_entropy, encode_all, encoder, gather_input, masked_mean, mse, one_hot,
};

/// Rows per FDM pass while scoring.
const SCORE_CHUNK: usize = 4096;

/// ICM configuration (defaults: RLeXplore's, except as the README's faithfulness table says).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IcmConfig {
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

impl Default for IcmConfig {
    fn default() -> Self {
        Self {
            obs_norm: ObsNorm::None,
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

impl IcmConfig {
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

/// The ICM module.
pub struct Icm {
    cfg: IcmConfig,
    space: ObsSpace,
    envs: usize,
    actions: usize,
    seed: u64,
    updates: u64,
    dev: Device,
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    enc: Encoder,
    idm: Mlp,
    fdm: Mlp,
    nets: Trained,
}

impl Icm {
    pub fn new(ctx: &RewardContext, cfg: IcmConfig) -> Result<Self> {
        cfg.validate()?;
        check(ctx.num_envs > 0, "num_envs", "must be at least 1")?;
        check(ctx.action_space.n > 0, "action_space", "needs at least one action")?;
        let dev = hire_nn::device(ctx.device)?;
        let kind = cfg.encoder.resolve(&ctx.obs_space);
        let latent = latent_for(cfg.latent, kind, 128);
        let init = cfg.weight_init.to_nn(cfg.init_gain);
        let a = ctx.action_space.n;
        let vm = VarMap::new();
        let mut r = rng(ctx.seed);
        let mut b = Builder::new(&vm, &dev, &mut r);
        let enc = encoder(&mut b, "encoder", &ctx.obs_space, kind, latent, init)?;
        let idm = Mlp::new(&mut b, "idm", 2 * latent, a, init)?;
        let fdm = Mlp::new(&mut b, "fdm", latent + a, latent, init)?;
        Ok(Self {
            obs_norm: ObsNormalizer::new(cfg.obs_norm, &ctx.obs_space),
            scaler: RewardScaler::new(cfg.rwd_norm),
            nets: Trained::new(vm, cfg.lr)?,
            space: ctx.obs_space.clone(),
            envs: ctx.num_envs,
            actions: a,
            seed: ctx.seed,
            updates: 0,
            dev,
            enc,
            idm,
            fdm,
            cfg,
        })
    }

    /// Raw forward-model errors of a rollout.
    pub fn raw(&mut self, r: &Rollout) -> Result<Vec<f32>> {
        check_rollout("icm", r, self.envs, &self.space)?;
        self.obs_norm.update(r.obs.as_ref());
        let (x, next_idx) = prepare_pairs(&self.obs_norm, r);
        // One encoder pass over s_t plus the few s_{t+1} that are not some s_{t'}.
        let e = encode_all(&self.enc, &x, &self.space, &self.dev)?;
        let n = r.len();
        let mut out = Vec::with_capacity(n);
        for start in (0..n).step_by(SCORE_CHUNK) {
            let len = SCORE_CHUNK.min(n - start);
            let et = e.narrow(0, start, len).hire()?;
            let ix = Tensor::from_slice(&next_idx[start..start + len], len, &self.dev).hire()?;
            let en = e.index_select(&ix, 0).hire()?;
            let a = one_hot(&r.actions[start..start + len], self.actions, &self.dev)?;
            let pred = self.fdm.forward(&Tensor::cat(&[&et, &a], 1).hire()?).hire()?;
            out.extend(to_vec(&mse(&pred, &en)?)?);
        }
        Ok(out)
    }

    /// `phi` of the rollout's `s_t` rows followed by the `s_{t+1}` rows that are not among them,
    /// and each transition's `s_{t+1}` row (RIDE's embedding; updates the obs statistics as `raw`).
    pub(crate) fn embed_pairs(&mut self, r: &Rollout) -> Result<(Tensor, Vec<u32>)> {
        check_rollout("icm", r, self.envs, &self.space)?;
        self.obs_norm.update(r.obs.as_ref());
        let (x, next_idx) = prepare_pairs(&self.obs_norm, r);
        Ok((encode_all(&self.enc, &x, &self.space, &self.dev)?, next_idx))
    }
}

impl IntrinsicReward for Icm {
    fn name(&self) -> &str {
        "icm"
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
        check_rollout("icm", r, self.envs, &self.space)?;
        let (x, next_idx) = prepare_pairs(&self.obs_norm, r);
        let train = self.cfg.train();
        let (mut inv_sum, mut fwd_sum, mut acc_sum, mut nb) = (0.0f32, 0.0f32, 0.0f32, 0usize);
        for _ in 0..train.epochs {
            let batches = train.minibatches(r.len(), &mut rng(update_seed(self.seed, self.updates)));
            for (idx, mask) in &batches {
                let b = idx.len();
                let rows: Vec<u32> = idx.iter().copied().chain(idx.iter().map(|&k| next_idx[k as usize])).collect();
                let (e, tape) = self.enc.forward_tape(&gather_input(&x, &rows, &self.space, &self.dev)?).hire()?;
                let (et, en) = (e.narrow(0, 0, b).hire()?, e.narrow(0, b, b).hire()?);
                let acts: Vec<u32> = idx.iter().map(|&k| r.actions[k as usize]).collect();
                let logits = self.idm.forward(&Tensor::cat(&[&et, &en], 1).hire()?).hire()?;
                let inv = masked_mean(&cross_entropy(&logits, &acts, &self.dev)?, mask, &self.dev)?;
                let a = one_hot(&acts, self.actions, &self.dev)?;
                let pred = self.fdm.forward(&Tensor::cat(&[&et, &a], 1).hire()?).hire()?;
                let fwd = masked_mean(&mse(&pred, &en.detach())?, mask, &self.dev)?;
                self.nets.step(&(&inv + &fwd).hire()?, tape)?;
                inv_sum += inv.to_scalar::<f32>().hire()?;
                fwd_sum += fwd.to_scalar::<f32>().hire()?;
                acc_sum += accuracy(&logits, &acts)?;
                nb += 1;
            }
            self.updates += 1;
        }
        let nb = nb.max(1) as f32;
        Ok(UpdateStats {
            losses: vec![
                ("inverse_loss".into(), inv_sum / nb),
                ("forward_loss".into(), fwd_sum / nb),
                ("inverse_accuracy".into(), acc_sum / nb),
            ],
        })
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let st = State { obs_norm: self.obs_norm.clone(), scaler: self.scaler.clone(), updates: self.updates };
        save_json(&dir.join("icm.json"), &st)?;
        self.nets.save(dir, "nets")
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        let st: State = load_json(&dir.join("icm.json"))?;
        self.nets.load(dir, "nets")?;
        self.obs_norm = st.obs_norm;
        self.scaler = st.scaler;
        self.updates = st.updates;
        Ok(())
    }
}

fn default_config() -> serde_json::Value {
    serde_json::to_value(IcmConfig::default()).unwrap_or_default()
}

fn build(ctx: &RewardContext, cfg: &serde_json::Value) -> Result<Box<dyn IntrinsicReward>> {
    Ok(Box::new(Icm::new(ctx, parse_config("icm", cfg)?)?))
}

hire_core::inventory::submit! {
    hire_core::RewardEntry {
        name: "icm",
        code: Some("I"),
        display: "ICM",
        summary: "curiosity: forward-model error in an inverse-dynamics embedding",
        crate_name: env!("CARGO_PKG_NAME"),
        paper_order: Some(2),
        default_config,
        build,
    }
}
