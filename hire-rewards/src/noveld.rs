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
//! `N_ep(s_{t+1})` counts states within the current episode of the env, reset at episode starts
//! ([`crate::visits`]): only the first visit of a state in an episode is paid. A state is the
//! env's full state where it keeps one (`count = "auto"`, the default; on MiniGrid every cell
//! and box of the grid, the agent's cell and direction and the carried object), as the official
//! code counts MiniGrid's fully observed grid, else the exact observation (`count = "obs"`
//! always: two cells that look alike in the agent's 7x7 view are then one state).
//!
//! Choices (no library has NovelD; README, faithfulness table): `nov` is the paper's L2 norm of the
//! prediction error (not RND's mean of squares) and is not normalised before the difference; the
//! reward normaliser (RMS: divide by the running std) acts on `I_t` afterwards. Dividing `nov` by a
//! running scale first would change nothing after it, since `max(a - alpha b, 0)` is
//! 1-homogeneous, and centring `nov` would change what `alpha` means. `nov(s_t)` and
//! `nov(s_{t+1})` come from one pass over the rollout's distinct observations. Defaults: obs RMS
//! and reward RMS (RND's), latent 128 (512 with the MiniGrid encoder).

use candle_core::Tensor;
use hire_core::norm::{ObsNorm, RewardNorm};
use hire_core::{Error, Result, Rollout};
use hire_nn::{Encoder, HireResultExt};
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use crate::adapter::{Batch, Formula, Io, Loss, Module, ModuleConfig, Network, Norms, Setup, Shared, Training};
use crate::common::{PairRows, check, to_vec};
use crate::nets::mse;
use crate::visits::EpisodicCounts;

/// NovelD configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct NovelDConfig {
    #[serde(flatten)]
    pub norms: Norms,
    #[serde(flatten)]
    pub net: Network,
    /// The weight of the current state's novelty (the paper's 0.5).
    pub alpha: f32,
    /// What `N_ep` counts: `auto` (full states where the env keeps them, else observations),
    /// `state` (full states; an env without them is an error) or `obs`.
    pub count: CountKey,
    #[serde(flatten)]
    pub train: Training,
}

impl Default for NovelDConfig {
    fn default() -> Self {
        let norms = Norms::new(ObsNorm::Rms, RewardNorm::Rms);
        Self { norms, net: Network::default(), alpha: 0.5, count: CountKey::Auto, train: Training::default() }
    }
}

/// What NovelD's episodic count keys a state by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CountKey {
    Auto,
    State,
    Obs,
}

impl ModuleConfig for NovelDConfig {
    fn shared(&self) -> Shared<'_> {
        Shared::trained(self.norms, &self.net, &self.train)
    }
    fn validate(&self) -> Result<()> {
        check(self.alpha.is_finite() && self.alpha >= 0.0, "alpha", "must be >= 0")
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

/// RND's trained predictor and frozen target, and the per-env episodic counts.
pub struct NoveltyDifference {
    pub predictor: Encoder,
    pub target: Encoder,
    counts: EpisodicCounts,
    alpha: f32,
    count: CountKey,
}

/// The NovelD module.
pub type NovelD = Module<NoveltyDifference>;

/// The normalised rows of a rollout (`s_t` rows, then the `s_{t+1}` rows that are not among
/// them), each transition's `s_{t+1}` row, and the target's embeddings of the rows.
pub struct Rows {
    x: Vec<f32>,
    next_idx: Vec<u32>,
    target: Tensor,
}

impl NoveltyDifference {
    /// `nov` of every row of `x` (normalised observations) and the target's embeddings of them.
    fn novelty(&self, io: &Io<'_>, x: &[f32]) -> Result<(Vec<f32>, Tensor)> {
        let target = io.encode(&self.target, x)?;
        let pred = io.encode(&self.predictor, x)?;
        let sq = (&pred - &target).and_then(|d| d.sqr()).and_then(|d| d.sum(1)).hire()?;
        Ok((to_vec(&sq)?.into_iter().map(f32::sqrt).collect(), target))
    }
}

impl Formula for NoveltyDifference {
    type Config = NovelDConfig;
    type Prepared = Rows;
    const NAME: &'static str = "noveld";

    fn build(s: &mut Setup<'_>, cfg: &NovelDConfig) -> Result<Self> {
        let predictor = s.encoder("predictor", true)?;
        let target = s.encoder("target", false)?;
        let counts = EpisodicCounts::new(s.ctx.num_envs);
        Ok(Self { predictor, target, counts, alpha: cfg.alpha, count: cfg.count })
    }

    /// Counts the rollout's visits.
    fn raw(&mut self, io: &Io<'_>, r: &Rollout) -> Result<(Vec<f32>, Option<Rows>)> {
        let PairRows { x, next_idx } = io.pairs(r);
        let (nov, target) = self.novelty(io, &x)?;
        let visits = match self.count {
            CountKey::Auto => self.counts.visit_next_auto(r),
            CountKey::Obs => self.counts.visit_next(r),
            CountKey::State => self.counts.visit_next_states(r).ok_or_else(|| {
                Error::Config(
                    "noveld.count = \"state\": this env keeps no full states (MiniGrid does); use \"auto\" or \"obs\""
                        .into(),
                )
            })?,
        };
        let out = novelty_difference(&nov, &next_idx, &visits, self.alpha);
        Ok((out, Some(Rows { x, next_idx, target })))
    }

    fn prepare(&self, io: &Io<'_>, r: &Rollout) -> Result<Rows> {
        let PairRows { x, next_idx } = io.pairs(r);
        let target = io.encode(&self.target, &x)?;
        Ok(Rows { x, next_idx, target })
    }

    /// As RND: the predictor learns the target on `s_{t+1}`.
    fn loss(&self, io: &Io<'_>, c: &Rows, _: &Rollout, b: &Batch<'_>, _: &mut StdRng) -> Result<Loss> {
        let rows: Vec<u32> = b.idx.iter().map(|&k| c.next_idx[k as usize]).collect();
        let (pred, tape) = self.predictor.forward_tape(&io.rows(&c.x, &rows)?).hire()?;
        let loss = io.masked_mean(&mse(&pred, &io.select(&c.target, &rows)?)?, b.mask)?;
        Loss::named("distillation_loss", loss, tape)
    }

    memory_field!(counts);

    fn wants_state_keys(&self) -> bool {
        self.count != CountKey::Obs
    }
}

register_reward! {
    NovelD {
        display: "NovelD",
        summary: "max(nov(s') - 0.5 nov(s), 0) on a state's first visit in the episode, nov = RND error",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;
    use hire_core::{ActionSpace, ObsData};
    use hire_core::{ObsSpace, RewardContext};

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
        let norms = Norms::new(ObsNorm::None, RewardNorm::Rms);
        let cfg = NovelDConfig { norms, net: Network::with_latent(8), ..Default::default() };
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
            let f = m.formula();
            let d = (f.predictor.forward(&x).unwrap() - f.target.forward(&x).unwrap()).unwrap();
            d.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap().sqrt()
        };
        // N_ep(s_{t+1}) = 1 by hand (k = 2t + env): env 0 visits a, b, c, then a again; env 1
        // visits a, b, then a again, and its new episode starts at b and steps onto b again.
        let first = [true, true, true, false, false, false];
        let want: Vec<f32> =
            (0..6).map(|k| if first[k] { (nov(next[k]) - 0.5 * nov(obs[k])).max(0.0) } else { 0.0 }).collect();
        let all_first: Vec<f32> = (0..6).map(|k| (nov(next[k]) - 0.5 * nov(obs[k])).max(0.0)).collect();
        let got = m.raw(&r).unwrap();
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-5 * w.max(1.0), "{got:?} vs {want:?}");
        }
        assert!(want.iter().filter(|&&w| w > 0.0).count() >= 2, "{want:?}");

        // Keyed by full states, where the rollout has them: with a key of its own for every
        // state each visit is a first one, and the observation count's zeros for revisits go.
        let by = |count, keys: Option<(Vec<u64>, Vec<u64>)>| {
            let cfg = NovelDConfig { norms, net: Network::with_latent(8), count, ..Default::default() };
            let mut m = NovelD::new(&ctx, cfg).unwrap();
            let mut r = r.clone();
            if let Some((s, n)) = keys {
                (r.state_keys, r.next_state_keys) = (s, n);
            }
            m.raw(&r)
        };
        let distinct = Some(((0..6).collect(), (10..16).collect()));
        for count in [CountKey::Auto, CountKey::State] {
            let got = by(count, distinct.clone()).unwrap();
            for (g, w) in got.iter().zip(&all_first) {
                assert!((g - w).abs() <= 1e-5 * w.max(1.0), "{count:?}: {got:?} vs {all_first:?}");
            }
        }
        // `obs` ignores the keys; `auto` without keys counts observations; `state` needs keys.
        assert_eq!(by(CountKey::Obs, distinct).unwrap(), got);
        assert_eq!(by(CountKey::Auto, None).unwrap(), got);
        let e = by(CountKey::State, None).unwrap_err().to_string();
        assert!(e.contains("noveld.count"), "{e}");
    }
}
