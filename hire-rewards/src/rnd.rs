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

use candle_core::Tensor;
use hire_core::norm::{ObsNorm, RewardNorm};
use hire_core::{Result, Rollout};
use hire_nn::{Encoder, HireResultExt};
use rand::rngs::StdRng;

use crate::adapter::{Batch, DefaultNorms, Formula, Io, Loss, Module, Norms, Setup, TrainedConfig};
use crate::common::to_vec;
use crate::nets::mse;

/// RND configuration: the shared fields only.
pub type RndConfig = TrainedConfig<RndNorms>;

/// RND's default normalisers: observations standardised by running statistics (obs norm `rms`),
/// reward RMS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RndNorms;

impl DefaultNorms for RndNorms {
    const NORMS: Norms = Norms::new(ObsNorm::Rms, RewardNorm::Rms);
}

/// The trained predictor and the frozen random target.
pub struct Distillation {
    pub predictor: Encoder,
    pub target: Encoder,
}

/// The RND module.
pub type Rnd = Module<Distillation>;

impl Formula for Distillation {
    type Config = RndConfig;
    /// The normalised `s_{t+1}` rows and the target's embeddings of them.
    type Prepared = (Vec<f32>, Tensor);
    const NAME: &'static str = "rnd";
    // The statistics follow what RND sees: next observations.
    const NORM_ON_NEXT: bool = true;

    fn build(s: &mut Setup<'_>, _cfg: &RndConfig) -> Result<Self> {
        let predictor = s.encoder("predictor", true)?;
        Ok(Self { predictor, target: s.encoder("target", false)? })
    }

    /// Prediction errors on `s_{t+1}`.
    fn raw(&mut self, io: &Io<'_>, r: &Rollout) -> Result<(Vec<f32>, Option<Self::Prepared>)> {
        let (x, target) = self.prepare(io, r)?;
        let err = to_vec(&mse(&io.encode(&self.predictor, &x)?, &target)?)?;
        Ok((err, Some((x, target))))
    }

    fn prepare(&self, io: &Io<'_>, r: &Rollout) -> Result<Self::Prepared> {
        let x = io.normalise(r.next_obs.as_ref());
        let target = io.encode(&self.target, &x)?;
        Ok((x, target))
    }

    fn loss(
        &self,
        io: &Io<'_>,
        (x, target): &Self::Prepared,
        _: &Rollout,
        b: &Batch<'_>,
        _: &mut StdRng,
    ) -> Result<Loss> {
        let (pred, tape) = self.predictor.forward_tape(&io.rows(x, b.idx)?).hire()?;
        let loss = io.masked_mean(&mse(&pred, &io.select(target, b.idx)?)?, b.mask)?;
        Loss::named("distillation_loss", loss, tape)
    }
}

register_reward! {
    Rnd { display: "RND", summary: "random network distillation error on s_{t+1}" }
}
