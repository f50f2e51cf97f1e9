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

use hire_core::norm::{ObsNorm, RewardNorm};
use hire_core::{Result, Rollout};
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use crate::adapter::{Batch, Formula, Io, Loss, Module, ModuleConfig, Network, Norms, Setup, Shared, Training};
use crate::common::PairRows;
use crate::episodic::{EpisodicMemory, Kernel};
use crate::inverse::InverseDynamics;

/// PseudoCounts configuration (RLeXplore's defaults; the faithfulness decision above is the only
/// change).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PseudoCountsConfig {
    #[serde(flatten)]
    pub norms: Norms,
    #[serde(flatten)]
    pub net: Network,
    #[serde(flatten)]
    pub kernel: Kernel,
    #[serde(flatten)]
    pub train: Training,
}

impl Default for PseudoCountsConfig {
    fn default() -> Self {
        let norms = Norms::new(ObsNorm::None, RewardNorm::Rms);
        Self { norms, net: Network::default(), kernel: Kernel::default(), train: Training::default() }
    }
}

impl ModuleConfig for PseudoCountsConfig {
    fn shared(&self) -> Shared<'_> {
        Shared::trained(self.norms, &self.net, &self.train)
    }
    fn validate(&self) -> Result<()> {
        self.kernel.validate()
    }
}

/// The inverse-dynamics embedding, the per-env episodic memories and the kernel.
pub struct EpisodicNovelty {
    pub net: InverseDynamics,
    pub memory: EpisodicMemory,
    kernel: Kernel,
}

/// The PseudoCounts module.
pub type PseudoCounts = Module<EpisodicNovelty>;

impl Formula for EpisodicNovelty {
    type Config = PseudoCountsConfig;
    type Prepared = PairRows;
    const NAME: &'static str = "pseudocounts";
    const LATENT: usize = 32;

    fn build(s: &mut Setup<'_>, cfg: &PseudoCountsConfig) -> Result<Self> {
        let net = InverseDynamics::new(s)?;
        Ok(Self { net, memory: EpisodicMemory::new(s.ctx.num_envs, s.latent), kernel: cfg.kernel })
    }

    /// Pseudo-count rewards of `s_t`; updates the episodic memories.
    fn raw(&mut self, io: &Io<'_>, r: &Rollout) -> Result<(Vec<f32>, Option<Self::Prepared>)> {
        let e = self.net.embed(io, &io.normalise(r.obs.as_ref()))?;
        Ok((self.memory.score(&e, &r.episode_start, r.num_steps, &self.kernel)?, None))
    }

    fn prepare(&self, io: &Io<'_>, r: &Rollout) -> Result<PairRows> {
        Ok(io.pairs(r))
    }

    fn loss(&self, io: &Io<'_>, p: &PairRows, r: &Rollout, b: &Batch<'_>, _: &mut StdRng) -> Result<Loss> {
        self.net.loss(io, p, &r.actions, b)
    }

    memory_field!(memory);
}

register_reward! {
    PseudoCounts {
        display: "PseudoCounts",
        summary: "NGU's episodic k-NN kernel pseudo-count over an inverse-dynamics embedding",
    }
}
