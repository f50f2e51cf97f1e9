//! Disagreement, self-supervised exploration via disagreement (Pathak et al., *Self-Supervised
//! Exploration via Disagreement*, 2019).
//!
//! ```text
//! I_t = E_k || f_k(phi(s_t), a_t) - E_j f_j(phi(s_t), a_t) ||_2^2,    k, j = 1..K (K = 5)
//! ```
//!
//! the variance of an ensemble of forward models `f_k` predicting `phi(s_{t+1})`, summed over the
//! embedding's dimensions, with the models as they were during the rollout. Each `f_k` is
//! `Linear(latent + A, 256) -> ReLU -> Linear(256, latent)` (ICM's forward model) and is trained,
//! after scoring, on its own bootstrap of every mini-batch (as many draws, with replacement, as the
//! batch has samples): masked `MSE(f_k(phi(s_t), a_t), phi(s_{t+1}))`.
//!
//! Choices (README, faithfulness table): `phi` is a fixed random encoder, never trained. The
//! paper's experiments use random features (Burda et al. found them as good as learned ones for
//! curiosity), RLeXplore's Disagreement does the same, and a still embedding keeps the target of
//! the models stationary, so their disagreement measures only what they have not learnt yet
//! rather than an embedding on the move; it also leaves the update to the K small models, which
//! keeps the module within ICM's cost. RLeXplore trains one model per mini-batch in turn (each
//! sees 1/K of the data, no bootstrap) with 4 models, and reports the per-dimension unbiased
//! variance averaged over dimensions (a constant factor from this sum, which the reward
//! normaliser cancels). Defaults: obs none (a stationary random embedding; divided by the
//! space's maximum for images), reward RMS, latent 128 (512 with the MiniGrid encoder).
//!
//! The embeddings of a rollout are computed once in `compute` and reused by `update`.

use std::path::Path;

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use hire_core::norm::{ObsNorm, RewardNorm, RewardScaler};
use hire_core::{IntrinsicReward, ObsRef, ObsSpace, Result, RewardContext, RewardMatrix, Rollout, UpdateStats};
use hire_nn::{Builder, Encoder, EncoderKind, HireResultExt};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::common::*;
use crate::nets::{Trained, encode_all, encoder, load_varmap, masked_mean, mse, one_hot, save_varmap};

/// Disagreement configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisagreementConfig {
    pub obs_norm: ObsNorm,
    pub rwd_norm: RewardNorm,
    /// `null`: 512 with the MiniGrid encoder, 128 otherwise.
    pub latent: Option<usize>,
    pub encoder: EncoderChoice,
    pub weight_init: WeightInit,
    pub init_gain: f64,
    /// Number of forward models `K`.
    pub ensemble_size: usize,
    pub lr: f64,
    pub batch_size: usize,
    pub epochs: usize,
    pub update_proportion: f32,
}

impl Default for DisagreementConfig {
    fn default() -> Self {
        Self {
            obs_norm: ObsNorm::None,
            rwd_norm: RewardNorm::Rms,
            latent: None,
            encoder: EncoderChoice::Auto,
            weight_init: WeightInit::Orthogonal,
            init_gain: std::f64::consts::SQRT_2,
            ensemble_size: 5,
            lr: 1e-3,
            batch_size: 256,
            epochs: 1,
            update_proportion: 1.0,
        }
    }
}

impl DisagreementConfig {
    fn train(&self) -> TrainSettings {
        TrainSettings {
            lr: self.lr,
            batch_size: self.batch_size,
            epochs: self.epochs,
            update_proportion: self.update_proportion,
        }
    }

    pub fn validate(&self) -> Result<()> {
        check(self.ensemble_size >= 2, "ensemble_size", "must be at least 2 (a variance needs two models)")?;
        check(self.latent != Some(0), "latent", "must be positive")?;
        check(self.init_gain.is_finite() && self.init_gain > 0.0, "init_gain", "must be positive")?;
        self.train().validate()
    }
}

/// `E_k ||p_k - E_j p_j||^2` per row of the models' predictions `preds[k]` (`dim` per row).
pub fn ensemble_variance(preds: &[Vec<f32>], dim: usize) -> Vec<f32> {
    let k = preds.len().max(1) as f32;
    let rows = preds.first().map_or(0, |p| p.len() / dim.max(1));
    let mut mean = vec![0.0f32; dim];
    (0..rows)
        .map(|r| {
            let span = r * dim..(r + 1) * dim;
            mean.fill(0.0);
            for p in preds {
                mean.iter_mut().zip(&p[span.clone()]).for_each(|(m, v)| *m += v);
            }
            mean.iter_mut().for_each(|m| *m /= k);
            let sq: f32 = preds
                .iter()
                .map(|p| p[span.clone()].iter().zip(&mean).map(|(v, m)| (v - m) * (v - m)).sum::<f32>())
                .sum();
            sq / k
        })
        .collect()
}

#[derive(Serialize, Deserialize)]
struct State {
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    updates: u64,
}

/// The models' inputs `[phi(s_t), onehot(a_t)]` and targets `phi(s_{t+1})` of the last scored
/// rollout.
#[derive(Debug)]
struct Cache {
    key: (u64, u64, usize),
    inputs: Tensor,
    targets: Tensor,
}

/// The Disagreement module.
pub struct Disagreement {
    cfg: DisagreementConfig,
    space: ObsSpace,
    envs: usize,
    actions: usize,
    seed: u64,
    updates: u64,
    dev: Device,
    obs_norm: ObsNormalizer,
    scaler: RewardScaler,
    embed_vm: VarMap,
    embed: Encoder,
    models: Vec<Encoder>,
    nets: Trained,
    cache: Option<Cache>,
}

impl Disagreement {
    pub fn new(ctx: &RewardContext, cfg: DisagreementConfig) -> Result<Self> {
        cfg.validate()?;
        check(ctx.num_envs > 0, "num_envs", "must be at least 1")?;
        check(ctx.action_space.n > 0, "action_space", "needs at least one action")?;
        let dev = hire_nn::device(ctx.device)?;
        let kind = cfg.encoder.resolve(&ctx.obs_space);
        let latent = latent_for(cfg.latent, kind, 128);
        let init = cfg.weight_init.to_nn(cfg.init_gain);
        let a = ctx.action_space.n;
        let (vm, embed_vm) = (VarMap::new(), VarMap::new());
        let mut r = rng(ctx.seed);
        let embed =
            encoder(&mut Builder::new(&embed_vm, &dev, &mut r), "embedding", &ctx.obs_space, kind, latent, init)?;
        // The MLP encoder is ICM's forward model, on the tape path.
        let input = ObsSpace::vector(latent + a);
        let mut b = Builder::new(&vm, &dev, &mut r);
        let models = (0..cfg.ensemble_size)
            .map(|k| encoder(&mut b, &format!("model{k}"), &input, EncoderKind::Mlp, latent, init))
            .collect::<Result<Vec<_>>>()?;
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
            embed_vm,
            embed,
            models,
            cache: None,
            cfg,
        })
    }

    fn key(r: &Rollout) -> (u64, u64, usize) {
        (r.update, r.t0, r.len())
    }

    /// The models' inputs and targets for the rollout (obs statistics as they are).
    fn pairs(&self, r: &Rollout) -> Result<Cache> {
        let (x, next_idx) = prepare_pairs(&self.obs_norm, r);
        let phi = encode_all(&self.embed, &x, &self.space, &self.dev)?;
        let n = r.len();
        let a = one_hot(&r.actions, self.actions, &self.dev)?;
        let inputs = Tensor::cat(&[&phi.narrow(0, 0, n).hire()?, &a], 1).hire()?;
        let ix = Tensor::from_slice(&next_idx, n, &self.dev).hire()?;
        let targets = phi.index_select(&ix, 0).hire()?;
        Ok(Cache { key: Self::key(r), inputs, targets })
    }

    /// Each model's predictions of `phi(s_{t+1})` for the rollout, and the latent size.
    pub fn predictions(&mut self, r: &Rollout) -> Result<(Vec<Vec<f32>>, usize)> {
        check_rollout("disagreement", r, self.envs, &self.space)?;
        self.obs_norm.update(r.obs.as_ref());
        let c = self.pairs(r)?;
        let preds = self.models.iter().map(|m| to_vec(&m.infer(&c.inputs).hire()?)).collect::<Result<_>>()?;
        let dim = c.targets.dims()[1];
        self.cache = Some(c);
        Ok((preds, dim))
    }

    /// Raw rewards of a rollout (before the reward normaliser).
    pub fn raw(&mut self, r: &Rollout) -> Result<Vec<f32>> {
        let (preds, dim) = self.predictions(r)?;
        Ok(ensemble_variance(&preds, dim))
    }
}

impl IntrinsicReward for Disagreement {
    fn name(&self) -> &str {
        "disagreement"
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
        check_rollout("disagreement", r, self.envs, &self.space)?;
        let c = match self.cache.take() {
            Some(c) if c.key == Self::key(r) => c,
            _ => self.pairs(r)?,
        };
        let train = self.cfg.train();
        let (mut loss_sum, mut nb) = (0.0f32, 0usize);
        for _ in 0..train.epochs {
            let mut g = rng(update_seed(self.seed, self.updates));
            let batches = train.minibatches(r.len(), &mut g);
            for (idx, mask) in &batches {
                let b = idx.len();
                let (mut total, mut tapes): (Option<Tensor>, _) = (None, Vec::with_capacity(self.models.len()));
                for m in &self.models {
                    // This model's bootstrap of the mini-batch: b draws with replacement.
                    let draw: Vec<usize> = (0..b).map(|_| g.random_range(0..b)).collect();
                    let rows: Vec<u32> = draw.iter().map(|&j| idx[j]).collect();
                    let m_mask: Vec<f32> = draw.iter().map(|&j| mask[j]).collect();
                    let ix = Tensor::from_slice(&rows, b, &self.dev).hire()?;
                    let inp = c.inputs.index_select(&ix, 0).hire()?;
                    let tgt = c.targets.index_select(&ix, 0).hire()?;
                    let (pred, tape) = m.forward_tape(&inp).hire()?;
                    let loss = masked_mean(&mse(&pred, &tgt)?, &m_mask, &self.dev)?;
                    loss_sum += loss.to_scalar::<f32>().hire()?;
                    total = Some(match total {
                        None => loss,
                        Some(t) => (&t + &loss).hire()?,
                    });
                    tapes.extend(tape);
                }
                if let Some(total) = total {
                    // The models share no weights: one backward through the sum trains each on its own loss.
                    let grads = hire_nn::tape::backward(&total, tapes).hire()?;
                    self.nets.adam.step(&grads)?;
                }
                nb += self.models.len();
            }
            self.updates += 1;
        }
        Ok(UpdateStats { losses: vec![("forward_loss".into(), loss_sum / nb.max(1) as f32)] })
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let st = State { obs_norm: self.obs_norm.clone(), scaler: self.scaler.clone(), updates: self.updates };
        save_json(&dir.join("disagreement.json"), &st)?;
        self.nets.save(dir, "ensemble")?;
        save_varmap(&self.embed_vm, &dir.join("embedding.safetensors"))
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        let st: State = load_json(&dir.join("disagreement.json"))?;
        self.nets.load(dir, "ensemble")?;
        load_varmap(&mut self.embed_vm, &dir.join("embedding.safetensors"))?;
        self.obs_norm = st.obs_norm;
        self.scaler = st.scaler;
        self.updates = st.updates;
        self.cache = None;
        Ok(())
    }
}

fn default_config() -> serde_json::Value {
    serde_json::to_value(DisagreementConfig::default()).unwrap_or_default()
}

fn build(ctx: &RewardContext, cfg: &serde_json::Value) -> Result<Box<dyn IntrinsicReward>> {
    Ok(Box::new(Disagreement::new(ctx, parse_config("disagreement", cfg)?)?))
}

hire_core::inventory::submit! {
    hire_core::RewardEntry {
        name: "disagreement",
        code: None,
        display: "Disagreement",
        summary: "variance of 5 bootstrapped forward models' predictions of a random embedding of s_{t+1}",
        crate_name: env!("CARGO_PKG_NAME"),
        paper_order: None,
        default_config,
        build,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: `(1 / 2K^2) sum_{j,k} ||p_j - p_k||^2`, the same variance without a mean.
    fn pairwise(preds: &[Vec<f32>], dim: usize, row: usize) -> f32 {
        let k = preds.len() as f32;
        let mut s = 0.0;
        for p in preds {
            for q in preds {
                s += (0..dim).map(|l| (p[row * dim + l] - q[row * dim + l]).powi(2)).sum::<f32>();
            }
        }
        s / (2.0 * k * k)
    }

    #[test]
    fn ensemble_variance_equals_the_pairwise_form() {
        let mut g = rng(9);
        let (k, rows, dim) = (5, 7, 6);
        let preds: Vec<Vec<f32>> =
            (0..k).map(|_| (0..rows * dim).map(|_| g.random_range(-3.0..3.0)).collect()).collect();
        let got = ensemble_variance(&preds, dim);
        assert_eq!(got.len(), rows);
        for (r, v) in got.iter().enumerate() {
            let w = pairwise(&preds, dim, r);
            assert!((v - w).abs() <= 1e-4 * w.max(1.0), "row {r}: {v} vs {w}");
        }
        // Hand-made: two models at (0, 0) and (2, 4): mean (1, 2), variance (1 + 4 + 1 + 4) / 2.
        assert_eq!(ensemble_variance(&[vec![0.0, 0.0], vec![2.0, 4.0]], 2), vec![5.0]);
        // Agreeing models: no disagreement.
        assert_eq!(ensemble_variance(&vec![vec![1.5, -2.0]; 5], 2), vec![0.0]);
    }

    #[test]
    fn module_reward_is_the_variance_of_its_models() {
        use hire_core::{ActionSpace, ObsData};
        let space = ObsSpace::vector(3);
        let ctx = RewardContext {
            obs_space: space.clone(),
            action_space: ActionSpace { n: 2 },
            num_envs: 2,
            num_steps: 4,
            seed: 1,
            device: hire_core::Device::Cpu,
        };
        let mut m = Disagreement::new(&ctx, DisagreementConfig { latent: Some(4), ..Default::default() }).unwrap();
        let mut r = Rollout::new(4, 2, space, ActionSpace { n: 2 });
        let v: Vec<f32> = (0..24).map(|i| (i as f32 * 0.37).sin()).collect();
        r.obs = ObsData::F32(v.clone());
        r.next_obs = ObsData::F32(v.iter().map(|x| x + 0.5).collect());
        r.actions = vec![0, 1, 1, 0, 1, 0, 0, 1];
        let got = m.raw(&r).unwrap();
        // Direct, through candle's graph: the models on [phi(s_t), onehot(a_t)].
        let x = Tensor::from_slice(&v, (8, 3), &Device::Cpu).unwrap();
        let inp =
            Tensor::cat(&[&m.embed.forward(&x).unwrap(), &one_hot(&r.actions, 2, &Device::Cpu).unwrap()], 1).unwrap();
        let preds: Vec<Vec<f32>> = m.models.iter().map(|f| to_vec(&f.forward(&inp).unwrap()).unwrap()).collect();
        for (row, g) in got.iter().enumerate() {
            let w = pairwise(&preds, 4, row);
            assert!((g - w).abs() <= 1e-4 * w.max(1e-3), "row {row}: {g} vs {w}");
        }
        assert!(got.iter().all(|&g| g > 0.0), "{got:?}");
    }
}
