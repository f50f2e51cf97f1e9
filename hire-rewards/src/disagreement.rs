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

use candle_core::Tensor;
use hire_core::norm::{ObsNorm, RewardNorm};
use hire_core::{ObsSpace, Result, Rollout};
use hire_nn::{Encoder, EncoderKind, HireResultExt};
use rand::Rng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use crate::adapter::{Batch, Formula, Io, Loss, Module, ModuleConfig, Network, Norms, Setup, Shared, Training};
use crate::common::{PairRows, check, to_vec};
use crate::nets::{self, mse};

/// Disagreement configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DisagreementConfig {
    #[serde(flatten)]
    pub norms: Norms,
    #[serde(flatten)]
    pub net: Network,
    /// Number of forward models `K`.
    pub ensemble_size: usize,
    #[serde(flatten)]
    pub train: Training,
}

impl Default for DisagreementConfig {
    fn default() -> Self {
        let norms = Norms::new(ObsNorm::None, RewardNorm::Rms);
        Self { norms, net: Network::default(), ensemble_size: 5, train: Training::default() }
    }
}

impl ModuleConfig for DisagreementConfig {
    fn shared(&self) -> Shared<'_> {
        Shared::trained(self.norms, &self.net, &self.train)
    }
    fn validate(&self) -> Result<()> {
        check(self.ensemble_size >= 2, "ensemble_size", "must be at least 2 (a variance needs two models)")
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

/// The frozen random embedding `phi` and the ensemble of forward models.
pub struct Ensemble {
    pub embed: Encoder,
    pub models: Vec<Encoder>,
}

/// The Disagreement module.
pub type Disagreement = Module<Ensemble>;

/// The models' inputs `[phi(s_t), onehot(a_t)]` and targets `phi(s_{t+1})` of a rollout.
pub struct Pairs {
    inputs: Tensor,
    targets: Tensor,
}

impl Ensemble {
    /// Each model's predictions of `phi(s_{t+1})` for the rollout, the latent size, and the pairs.
    pub fn predictions(&self, io: &Io<'_>, r: &Rollout) -> Result<(Vec<Vec<f32>>, usize, Pairs)> {
        let c = self.prepare(io, r)?;
        let preds = self.models.iter().map(|m| to_vec(&m.infer(&c.inputs).hire()?)).collect::<Result<_>>()?;
        Ok((preds, c.targets.dims()[1], c))
    }
}

impl Formula for Ensemble {
    type Config = DisagreementConfig;
    type Prepared = Pairs;
    const NAME: &'static str = "disagreement";

    fn build(s: &mut Setup<'_>, cfg: &DisagreementConfig) -> Result<Self> {
        let embed = s.encoder("embedding", false)?;
        // The MLP encoder is ICM's forward model, on the tape path.
        let (input, latent, init) = (ObsSpace::vector(s.latent + s.actions()), s.latent, s.init);
        let mut b = s.trained();
        let models = (0..cfg.ensemble_size)
            .map(|k| nets::encoder(&mut b, &format!("model{k}"), &input, EncoderKind::Mlp, latent, init))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { embed, models })
    }

    fn raw(&mut self, io: &Io<'_>, r: &Rollout) -> Result<(Vec<f32>, Option<Pairs>)> {
        let (preds, dim, c) = self.predictions(io, r)?;
        Ok((ensemble_variance(&preds, dim), Some(c)))
    }

    fn prepare(&self, io: &Io<'_>, r: &Rollout) -> Result<Pairs> {
        let PairRows { x, next_idx } = io.pairs(r);
        let phi = io.encode(&self.embed, &x)?;
        let inputs = Tensor::cat(&[&phi.narrow(0, 0, r.len()).hire()?, &io.one_hot(&r.actions)?], 1).hire()?;
        Ok(Pairs { inputs, targets: io.select(&phi, &next_idx)? })
    }

    /// The sum of the models' losses, each on its own bootstrap of the mini-batch (`b` draws with
    /// replacement); the models share no weights, so one backward trains each on its own loss.
    fn loss(&self, io: &Io<'_>, c: &Pairs, _: &Rollout, b: &Batch<'_>, g: &mut StdRng) -> Result<Loss> {
        let n = b.idx.len();
        let (mut total, mut tapes, mut sum): (Option<Tensor>, _, f32) = (None, Vec::new(), 0.0);
        for m in &self.models {
            let draw: Vec<usize> = (0..n).map(|_| g.random_range(0..n)).collect();
            let rows: Vec<u32> = draw.iter().map(|&j| b.idx[j]).collect();
            let mask: Vec<f32> = draw.iter().map(|&j| b.mask[j]).collect();
            let (pred, tape) = m.forward_tape(&io.select(&c.inputs, &rows)?).hire()?;
            let loss = io.masked_mean(&mse(&pred, &io.select(&c.targets, &rows)?)?, &mask)?;
            sum += loss.to_scalar::<f32>().hire()?;
            total = Some(match total {
                None => loss,
                Some(t) => (&t + &loss).hire()?,
            });
            tapes.extend(tape);
        }
        let loss = total.ok_or_else(|| hire_core::Error::reward(Self::NAME, "no forward models"))?;
        Ok(Loss { loss, tapes, stats: vec![("forward_loss", sum / self.models.len() as f32)] })
    }
}

register_reward! {
    Disagreement {
        display: "Disagreement",
        summary: "variance of 5 bootstrapped forward models' predictions of a random embedding of s_{t+1}",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::common::rng;
    use candle_core::Device;
    use hire_core::RewardContext;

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
        let cfg = DisagreementConfig { net: Network::with_latent(4), ..Default::default() };
        let mut m = Disagreement::new(&ctx, cfg).unwrap();
        let mut r = Rollout::new(4, 2, space, ActionSpace { n: 2 });
        let v: Vec<f32> = (0..24).map(|i| (i as f32 * 0.37).sin()).collect();
        r.obs = ObsData::F32(v.clone());
        r.next_obs = ObsData::F32(v.iter().map(|x| x + 0.5).collect());
        r.actions = vec![0, 1, 1, 0, 1, 0, 0, 1];
        let got = m.raw(&r).unwrap();
        // Direct, through candle's graph: the models on [phi(s_t), onehot(a_t)].
        let x = Tensor::from_slice(&v, (8, 3), &Device::Cpu).unwrap();
        let inp = Tensor::cat(
            &[&m.formula().embed.forward(&x).unwrap(), &nets::one_hot(&r.actions, 2, &Device::Cpu).unwrap()],
            1,
        )
        .unwrap();
        let preds: Vec<Vec<f32>> =
            m.formula().models.iter().map(|f| to_vec(&f.forward(&inp).unwrap()).unwrap()).collect();
        for (row, g) in got.iter().enumerate() {
            let w = pairwise(&preds, 4, row);
            assert!((g - w).abs() <= 1e-4 * w.max(1e-3), "row {row}: {g} vs {w}");
        }
        assert!(got.iter().all(|&g| g > 0.0), "{got:?}");
    }
}
