//! RIDE, rewarding impact-driven exploration (Raileanu and Rocktäschel, *RIDE: Rewarding
//! Impact-Driven Exploration for Procedurally-Generated Environments*, 2020).
//!
//! ```text
//! I_t = ||phi(s_{t+1}) - phi(s_t)||_2 / sqrt(N_ep(s_{t+1}))
//! ```
//!
//! `phi` is ICM's embedding, trained after scoring by ICM's loss, inverse and forward dynamics
//! weighted 1:1 with the forward target detached (`CE(IDM(phi(s_t), phi(s_{t+1})), a_t) +
//! MSE(FDM(phi(s_t), a_t), sg[phi(s_{t+1})])`); this module reuses ICM's networks and loss
//! ([`Curiosity`]) and its configuration's shared fields ([`RideConfig`]). The paper trains
//! `phi` by `L_inv + L_fw`; its official code weights them 0.1 : 10 and lets the forward loss
//! move `phi(s_{t+1})` too. hire keeps ICM's loss (README, faithfulness table): one embedding
//! rule for both rewards, and a target the forward loss cannot pull, since a forward loss that
//! may move both ends shrinks the very distances RIDE rewards (not measured against the official
//! weighting). `N_ep(s_{t+1})` counts exact observations within the current episode of the env,
//! reset at episode starts ([`crate::visits`]).
//!
//! Choices (README, faithfulness table): the paper's form, the L2 norm of the impact divided by
//! the square root of exact episodic counts. RLeXplore's RIDE squares the impact (a mean of
//! squares) and replaces the count with NGU's k-NN pseudo-count. Defaults: ICM's (obs none,
//! reward RMS).

use hire_core::{Result, Rollout};
use rand::rngs::StdRng;

use crate::adapter::{Batch, Formula, Io, Loss, Module, Setup, TrainedConfig};
use crate::common::{PairRows, to_vec};
use crate::icm::{Curiosity, IcmNorms};
use crate::knn::sq_dist;
use crate::visits::EpisodicCounts;

/// RIDE configuration: ICM's shared fields and defaults, for the same embedding (`rwd_norm`
/// normalises RIDE's reward).
pub type RideConfig = TrainedConfig<IcmNorms>;

/// The RIDE reward from embeddings `e` (`dim` per row; row `k` is `phi(s_t)` of transition `k`,
/// row `next_idx[k]` its `phi(s_{t+1})`) and the episodic counts `N_ep(s_{t+1})`.
pub fn impact_over_counts(e: &[f32], dim: usize, next_idx: &[u32], visits: &[u32]) -> Vec<f32> {
    let row = |j: usize| &e[j * dim..(j + 1) * dim];
    next_idx
        .iter()
        .zip(visits)
        .enumerate()
        .map(|(k, (&j, &n))| sq_dist(row(j as usize), row(k)).sqrt() / (n.max(1) as f32).sqrt())
        .collect()
}

/// ICM's networks for the embedding and the per-env episodic counts.
pub struct Impact {
    pub embedding: Curiosity,
    counts: EpisodicCounts,
}

/// The RIDE module.
pub type Ride = Module<Impact>;

impl Formula for Impact {
    type Config = RideConfig;
    type Prepared = PairRows;
    const NAME: &'static str = "ride";

    fn build(s: &mut Setup<'_>, _cfg: &RideConfig) -> Result<Self> {
        Ok(Self { embedding: Curiosity::build(s)?, counts: EpisodicCounts::new(s.ctx.num_envs) })
    }

    /// Counts the rollout's visits.
    fn raw(&mut self, io: &Io<'_>, r: &Rollout) -> Result<(Vec<f32>, Option<Self::Prepared>)> {
        let (e, pairs) = self.embedding.embed_pairs(io, r)?;
        let dim = e.dims()[1];
        let visits = self.counts.visit_next(r);
        Ok((impact_over_counts(&to_vec(&e)?, dim, &pairs.next_idx, &visits), Some(pairs)))
    }

    fn prepare(&self, io: &Io<'_>, r: &Rollout) -> Result<PairRows> {
        Ok(io.pairs(r))
    }

    fn loss(&self, io: &Io<'_>, p: &PairRows, r: &Rollout, b: &Batch<'_>, _: &mut StdRng) -> Result<Loss> {
        self.embedding.loss(io, p, r, b)
    }

    memory_field!(counts);
}

register_reward! {
    Ride {
        display: "RIDE",
        summary: "impact ||phi(s') - phi(s)|| / sqrt(N_ep(s')) in an ICM embedding, exact episodic counts",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hire_core::RewardContext;
    use hire_core::{ActionSpace, Device, ObsData, ObsSpace};

    #[test]
    fn impact_is_the_norm_of_the_embedding_step_over_sqrt_count() {
        // Rows: phi(s_0) = (0, 0), phi(s_1) = (3, 4), phi(s_2) = (3, 0); transitions 0 -> 1, 1 -> 2,
        // 2 -> 0 with counts 1, 4, 2.
        let e = [0.0, 0.0, 3.0, 4.0, 3.0, 0.0];
        let got = impact_over_counts(&e, 2, &[1, 2, 0], &[1, 4, 2]);
        let want = [5.0, 4.0 / 2.0, 3.0 / 2f32.sqrt()];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{got:?} vs {want:?}");
        }
    }

    /// One env of 1-vectors `obs`, `next`, with episode starts.
    fn rollout(obs: &[f32], next: &[f32], starts: &[bool]) -> Rollout {
        let mut r = Rollout::new(obs.len(), 1, ObsSpace::vector(1), ActionSpace { n: 3 });
        r.obs = ObsData::F32(obs.to_vec());
        r.next_obs = ObsData::F32(next.to_vec());
        r.episode_start = starts.to_vec();
        r
    }

    #[test]
    fn module_divides_the_embedding_step_by_episodic_counts() {
        let ctx = RewardContext {
            obs_space: ObsSpace::vector(1),
            action_space: ActionSpace { n: 3 },
            num_envs: 1,
            num_steps: 5,
            seed: 3,
            device: Device::Cpu,
        };
        let cfg = RideConfig { net: crate::Network::with_latent(8), ..Default::default() };
        let mut m = Ride::new(&ctx, cfg).unwrap();
        // 1 -> 2 -> 1 -> 2, then a new episode 1 -> 2 -> 1. Every step has the same impact d; the
        // counts of s_{t+1} are 1, 2, 2, then (after the reset) 1, 2.
        let r = rollout(&[1.0, 2.0, 1.0, 1.0, 2.0], &[2.0, 1.0, 2.0, 2.0, 1.0], &[true, false, false, true, false]);
        let got = m.raw(&r).unwrap();
        let d = got[0];
        assert!(d > 0.0);
        let h = d / 2f32.sqrt();
        let want = [d, h, h, d, h];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() <= 1e-5 * w.max(1.0), "{got:?} vs {want:?}");
        }
    }
}
