//! RE3, random-encoder state entropy (code `R`; Seo et al., *State Entropy Maximization with
//! Random Encoders for Efficient Exploration*, 2021).
//!
//! `I_t = (1/k) sum_{j=1..k} log(||psi(s_t) - psi(s_j)||_2 + 1)` over the `k` nearest neighbours of
//! `psi(s_t)` among the last `storage_size` embeddings of the same env (its own slot excluded),
//! `psi` a frozen, randomly initialised encoder. README faithfulness table: the paper's k-average
//! is the default; `estimator = "kth"` gives the library's single k-th neighbour. HIRE table: obs
//! RMS, reward Min-Max. No training.
//!
//! The library writes the buffer step by step in `watch`; here the whole rollout is encoded in one
//! batch in `compute` and written before scoring, which is the same buffer content (a rollout's
//! own states are in the buffer when it is scored). With obs RMS the embeddings use the statistics
//! updated by this rollout, so a state's own slot is an exact copy (the library's is approximate).

use std::path::Path;

use candle_core::Device;
use candle_nn::VarMap;
use hire_core::norm::{ObsNorm, RewardNorm, RewardScaler};
use hire_core::{IntrinsicReward, ObsRef, ObsSpace, Result, RewardContext, RewardMatrix, Rollout};
use hire_nn::{Builder, Encoder, HireResultExt};
use serde::{Deserialize, Serialize};

use crate::common::*;
use crate::nets::{encode_all, encoder, load_varmap, save_varmap};
use crate::ring::{Estimator, Ring, RingMeta};

/// RE3 configuration (defaults: RLeXplore's, except as the README's faithfulness table says).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Re3Config {
    pub obs_norm: ObsNorm,
    pub rwd_norm: RewardNorm,
    /// `null`: 512 with the MiniGrid encoder, 128 otherwise.
    pub latent: Option<usize>,
    pub encoder: EncoderChoice,
    pub weight_init: WeightInit,
    pub init_gain: f64,
    /// Neighbours (self excluded).
    pub k: usize,
    /// Per-env ring buffer size.
    pub storage_size: usize,
    pub estimator: Estimator,
}

impl Default for Re3Config {
    fn default() -> Self {
        Self {
            obs_norm: ObsNorm::Rms,
            rwd_norm: RewardNorm::MinMax,
            latent: None,
            encoder: EncoderChoice::Auto,
            weight_init: WeightInit::Orthogonal,
            init_gain: std::f64::consts::SQRT_2,
            k: 5,
            storage_size: 1000,
            estimator: Estimator::Mean,
        }
    }
}

impl Re3Config {
    pub fn validate(&self) -> Result<()> {
        check(self.k > 0, "k", "must be at least 1")?;
        check(self.storage_size > 0, "storage_size", "must be at least 1")?;
        check(self.latent != Some(0), "latent", "must be positive")?;
        check(self.init_gain.is_finite() && self.init_gain > 0.0, "init_gain", "must be positive")
    }
}

#[derive(Serialize, Deserialize)]
struct State {
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    ring: RingMeta,
}

/// The RE3 module.
pub struct Re3 {
    cfg: Re3Config,
    space: ObsSpace,
    envs: usize,
    dev: Device,
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    varmap: VarMap,
    enc: Encoder,
    ring: Ring,
}

impl Re3 {
    pub fn new(ctx: &RewardContext, cfg: Re3Config) -> Result<Self> {
        cfg.validate()?;
        check(ctx.num_envs > 0, "num_envs", "must be at least 1")?;
        let dev = hire_nn::device(ctx.device)?;
        let kind = cfg.encoder.resolve(&ctx.obs_space);
        let latent = latent_for(cfg.latent, kind, 128);
        let varmap = VarMap::new();
        let mut rng = rng(ctx.seed);
        let enc = encoder(
            &mut Builder::new(&varmap, &dev, &mut rng),
            "encoder",
            &ctx.obs_space,
            kind,
            latent,
            cfg.weight_init.to_nn(cfg.init_gain),
        )?;
        Ok(Self {
            obs_norm: ObsNormalizer::new(cfg.obs_norm, &ctx.obs_space),
            scaler: RewardScaler::new(cfg.rwd_norm),
            ring: Ring::new(ctx.num_envs, cfg.storage_size, latent, &dev)?,
            space: ctx.obs_space.clone(),
            envs: ctx.num_envs,
            dev,
            varmap,
            enc,
            cfg,
        })
    }

    /// Raw (unnormalised) rewards of a rollout; writes the rollout into the buffer.
    pub fn raw(&mut self, r: &Rollout) -> Result<Vec<f32>> {
        check_rollout("re3", r, self.envs, &self.space)?;
        self.obs_norm.update(r.obs.as_ref());
        let x = self.obs_norm.apply(r.obs.as_ref());
        let emb = to_vec(&encode_all(&self.enc, &x, &self.space, &self.dev)?)?;
        let slots = self.ring.insert(&emb, r.num_steps)?;
        self.ring.score(&emb, &slots, self.cfg.k, self.cfg.estimator)
    }
}

impl IntrinsicReward for Re3 {
    fn name(&self) -> &str {
        "re3"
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

    fn save(&self, dir: &Path) -> Result<()> {
        let st = State { obs_norm: self.obs_norm.clone(), scaler: self.scaler.clone(), ring: self.ring.meta.clone() };
        save_json(&dir.join("re3.json"), &st)?;
        save_varmap(&self.varmap, &dir.join("encoder.safetensors"))?;
        save_tensors(&dir.join("ring.safetensors"), &[("ring", &self.ring.data)])
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        let st: State = load_json(&dir.join("re3.json"))?;
        let mut t = load_tensors(&dir.join("ring.safetensors"), &self.dev)?;
        let m = &self.ring.meta;
        let data = take_tensor(&mut t, "ring", &[m.envs, m.capacity, m.dim])?;
        if st.ring.envs != m.envs || st.ring.capacity != m.capacity || st.ring.dim != m.dim {
            return Err(hire_core::Error::Invalid("re3 state was saved with another shape".into()));
        }
        load_varmap(&mut self.varmap, &dir.join("encoder.safetensors"))?;
        self.obs_norm = st.obs_norm;
        self.scaler = st.scaler;
        // Own the storage (slice_set writes in place).
        self.ring = Ring { meta: st.ring, data: data.copy().hire()? };
        Ok(())
    }
}

fn default_config() -> serde_json::Value {
    serde_json::to_value(Re3Config::default()).unwrap_or_default()
}

fn build(ctx: &RewardContext, cfg: &serde_json::Value) -> Result<Box<dyn IntrinsicReward>> {
    Ok(Box::new(Re3::new(ctx, parse_config("re3", cfg)?)?))
}

hire_core::inventory::submit! {
    hire_core::RewardEntry {
        name: "re3",
        code: Some("R"),
        display: "RE3",
        summary: "state entropy: k-NN distances of a frozen random encoder's embeddings, per-env buffer",
        crate_name: env!("CARGO_PKG_NAME"),
        paper_order: Some(1),
        default_config,
        build,
    }
}
