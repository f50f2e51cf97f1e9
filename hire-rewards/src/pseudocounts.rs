//! PseudoCounts, NGU's episodic novelty as a reward of its own (Badia et al., *Never Give Up*,
//! 2020; a module of its own in RLeXplore).
//!
//! `I_t = 1 / (sqrt(sum_{j in N_k} K(phi(s_t), m_j)) + c)`, `K = eps / (d~ + eps)`,
//! `d~ = max(d^2 / mu - xi, 0)` over the `k` nearest embeddings `m_j` of the env's current-episode
//! memory (0 for the first state of an episode, and when the sum exceeds `sm`). `phi` is trained by
//! inverse dynamics after each rollout. See [`crate::episodic`] for the memory.
//!
//! Deviation from RLeXplore (README, faithfulness table): `mu` (the running mean of squared k-NN
//! distances, lagging one rollout) falls back to the current rollout's mean while there is no
//! history, instead of the library's 0 (which makes the first rollout's rewards ~1/c = 1000).
//! Library defaults: obs none, reward RMS, latent 32 (512 with the MiniGrid encoder).

use std::path::Path;

use candle_core::{Device, Tensor};
use hire_core::norm::{ObsNorm, RewardNorm, RewardScaler};
use hire_core::{Error, IntrinsicReward, ObsRef, ObsSpace, Result, RewardContext, RewardMatrix, Rollout, UpdateStats};
use hire_nn::HireResultExt;
use serde::{Deserialize, Serialize};

use crate::common::*;
use crate::episodic::{EpisodicMemory, Kernel};
use crate::nets::InverseDynamics;

/// PseudoCounts configuration (RLeXplore's defaults; the faithfulness decision above is the only
/// change).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PseudoCountsConfig {
    pub obs_norm: ObsNorm,
    pub rwd_norm: RewardNorm,
    /// `null`: 512 with the MiniGrid encoder, 32 otherwise.
    pub latent: Option<usize>,
    pub encoder: EncoderChoice,
    pub weight_init: WeightInit,
    pub init_gain: f64,
    pub k: usize,
    pub kernel_cluster_distance: f32,
    pub kernel_epsilon: f32,
    pub c: f32,
    pub sm: f32,
    pub lr: f64,
    pub batch_size: usize,
    pub epochs: usize,
    pub update_proportion: f32,
}

impl Default for PseudoCountsConfig {
    fn default() -> Self {
        Self {
            obs_norm: ObsNorm::None,
            rwd_norm: RewardNorm::Rms,
            latent: None,
            encoder: EncoderChoice::Auto,
            weight_init: WeightInit::Orthogonal,
            init_gain: std::f64::consts::SQRT_2,
            k: 10,
            kernel_cluster_distance: 0.008,
            kernel_epsilon: 1e-4,
            c: 1e-3,
            sm: 8.0,
            lr: 1e-3,
            batch_size: 256,
            epochs: 1,
            update_proportion: 1.0,
        }
    }
}

impl PseudoCountsConfig {
    pub(crate) fn train(&self) -> TrainSettings {
        TrainSettings {
            lr: self.lr,
            batch_size: self.batch_size,
            epochs: self.epochs,
            update_proportion: self.update_proportion,
        }
    }

    pub(crate) fn kernel(&self) -> Kernel {
        Kernel {
            k: self.k,
            cluster_distance: self.kernel_cluster_distance,
            epsilon: self.kernel_epsilon,
            c: self.c,
            sm: self.sm,
        }
    }

    pub fn validate(&self) -> Result<()> {
        check_kernel(self.k, self.kernel_cluster_distance, self.kernel_epsilon, self.c, self.sm)?;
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
    envs: usize,
    dim: usize,
    /// Rows per env memory.
    lens: Vec<usize>,
    dist_sum: f64,
    dist_count: u64,
}

/// The PseudoCounts module.
pub struct PseudoCounts {
    cfg: PseudoCountsConfig,
    space: ObsSpace,
    envs: usize,
    seed: u64,
    updates: u64,
    dev: Device,
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    net: InverseDynamics,
    memory: EpisodicMemory,
}

impl PseudoCounts {
    pub fn new(ctx: &RewardContext, cfg: PseudoCountsConfig) -> Result<Self> {
        cfg.validate()?;
        check(ctx.num_envs > 0, "num_envs", "must be at least 1")?;
        let dev = hire_nn::device(ctx.device)?;
        let kind = cfg.encoder.resolve(&ctx.obs_space);
        let latent = latent_for(cfg.latent, kind, 32);
        let init = cfg.weight_init.to_nn(cfg.init_gain);
        let net = InverseDynamics::new(&ctx.obs_space, ctx.action_space.n, kind, latent, init, cfg.lr, ctx.seed, &dev)?;
        Ok(Self {
            obs_norm: ObsNormalizer::new(cfg.obs_norm, &ctx.obs_space),
            scaler: RewardScaler::new(cfg.rwd_norm),
            memory: EpisodicMemory::new(ctx.num_envs, latent),
            space: ctx.obs_space.clone(),
            envs: ctx.num_envs,
            seed: ctx.seed,
            updates: 0,
            dev,
            net,
            cfg,
        })
    }

    /// Raw pseudo-count rewards of `s_t` (updates the episodic memories).
    pub fn raw(&mut self, r: &Rollout) -> Result<Vec<f32>> {
        check_rollout("pseudocounts", r, self.envs, &self.space)?;
        self.obs_norm.update(r.obs.as_ref());
        let e = self.net.embed(&self.obs_norm.apply(r.obs.as_ref()))?;
        self.memory.score(&e, &r.episode_start, r.num_steps, &self.cfg.kernel())
    }
}

impl IntrinsicReward for PseudoCounts {
    fn name(&self) -> &str {
        "pseudocounts"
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
        check_rollout("pseudocounts", r, self.envs, &self.space)?;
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
        let m = &self.memory;
        let st = State {
            obs_norm: self.obs_norm.clone(),
            scaler: self.scaler.clone(),
            updates: self.updates,
            envs: m.envs,
            dim: m.dim,
            lens: m.mem.iter().map(|v| v.len() / m.dim.max(1)).collect(),
            dist_sum: m.dist_sum,
            dist_count: m.dist_count,
        };
        save_json(&dir.join("pseudocounts.json"), &st)?;
        self.net.nets.save(dir, "nets")?;
        let rows: usize = st.lens.iter().sum();
        let flat: Vec<f32> = m.mem.iter().flatten().copied().collect();
        let t = Tensor::from_vec(flat, (rows, m.dim), &self.dev).hire()?;
        save_tensors(&dir.join("memory.safetensors"), &[("memory", &t)])
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        let st: State = load_json(&dir.join("pseudocounts.json"))?;
        if st.envs != self.memory.envs || st.dim != self.memory.dim || st.lens.len() != st.envs {
            return Err(Error::Invalid("pseudocounts state was saved with another shape".into()));
        }
        let rows: usize = st.lens.iter().sum();
        let mut t = load_tensors(&dir.join("memory.safetensors"), &self.dev)?;
        let flat = to_vec(&take_tensor(&mut t, "memory", &[rows, st.dim])?)?;
        self.net.nets.load(dir, "nets")?;
        let mut off = 0;
        for (i, &len) in st.lens.iter().enumerate() {
            self.memory.mem[i] = flat[off * st.dim..(off + len) * st.dim].to_vec();
            off += len;
        }
        self.memory.dist_sum = st.dist_sum;
        self.memory.dist_count = st.dist_count;
        self.obs_norm = st.obs_norm;
        self.scaler = st.scaler;
        self.updates = st.updates;
        Ok(())
    }
}

fn default_config() -> serde_json::Value {
    serde_json::to_value(PseudoCountsConfig::default()).unwrap_or_default()
}

fn build(ctx: &RewardContext, cfg: &serde_json::Value) -> Result<Box<dyn IntrinsicReward>> {
    Ok(Box::new(PseudoCounts::new(ctx, parse_config("pseudocounts", cfg)?)?))
}

hire_core::inventory::submit! {
    hire_core::RewardEntry {
        name: "pseudocounts",
        code: None,
        display: "PseudoCounts",
        summary: "NGU's episodic k-NN kernel pseudo-count over an inverse-dynamics embedding",
        crate_name: env!("CARGO_PKG_NAME"),
        paper_order: None,
        default_config,
        build,
    }
}
