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

use candle_core::Tensor;
use hire_core::norm::{ObsNorm, RewardNorm};
use hire_core::{Result, Rollout};
use hire_nn::{Encoder, HireResultExt};
use rand::rngs::StdRng;

use crate::adapter::{Batch, DefaultNorms, Formula, Io, Loss, Module, Norms, Setup, TrainedConfig};
use crate::common::{PairRows, to_vec};
use crate::nets::{Mlp, accuracy, cross_entropy, mse};

/// Rows per FDM pass while scoring.
const SCORE_CHUNK: usize = 4096;

/// ICM configuration (defaults: RLeXplore's, except as the README's faithfulness table says):
/// the shared fields only.
pub type IcmConfig = TrainedConfig<IcmNorms>;

/// ICM's default normalisers: observations divided by the space's maximum (obs norm `none`),
/// reward RMS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IcmNorms;

impl DefaultNorms for IcmNorms {
    const NORMS: Norms = Norms::new(ObsNorm::None, RewardNorm::Rms);
}

/// ICM's networks: the embedding `phi` and the inverse and forward dynamics heads.
pub struct Curiosity {
    pub enc: Encoder,
    pub idm: Mlp,
    pub fdm: Mlp,
}

/// The ICM module.
pub type Icm = Module<Curiosity>;

impl Curiosity {
    /// `phi` of the rollout's [`PairRows`], with the rows (RIDE's embedding too).
    pub fn embed_pairs(&self, io: &Io<'_>, r: &Rollout) -> Result<(Tensor, PairRows)> {
        let pairs = io.pairs(r);
        Ok((io.encode(&self.enc, &pairs.x)?, pairs))
    }
}

impl Formula for Curiosity {
    type Config = IcmConfig;
    type Prepared = PairRows;
    const NAME: &'static str = "icm";

    fn build(s: &mut Setup<'_>, _cfg: &IcmConfig) -> Result<Self> {
        let (latent, a) = (s.latent, s.actions());
        let enc = s.encoder("encoder", true)?;
        Ok(Self { enc, idm: s.mlp("idm", 2 * latent, a)?, fdm: s.mlp("fdm", latent + a, latent)? })
    }

    /// Forward-model errors, from one encoder pass over `s_t` plus the few `s_{t+1}` that are not
    /// some `s_{t'}`.
    fn raw(&mut self, io: &Io<'_>, r: &Rollout) -> Result<(Vec<f32>, Option<Self::Prepared>)> {
        let (e, pairs) = self.embed_pairs(io, r)?;
        let n = r.len();
        let mut out = Vec::with_capacity(n);
        for start in (0..n).step_by(SCORE_CHUNK) {
            let len = SCORE_CHUNK.min(n - start);
            let et = e.narrow(0, start, len).hire()?;
            let en = io.select(&e, &pairs.next_idx[start..start + len])?;
            let a = io.one_hot(&r.actions[start..start + len])?;
            let pred = self.fdm.forward(&Tensor::cat(&[&et, &a], 1).hire()?).hire()?;
            out.extend(to_vec(&mse(&pred, &en)?)?);
        }
        Ok((out, Some(pairs)))
    }

    fn prepare(&self, io: &Io<'_>, r: &Rollout) -> Result<Self::Prepared> {
        Ok(io.pairs(r))
    }

    fn loss(&self, io: &Io<'_>, p: &PairRows, r: &Rollout, b: &Batch<'_>, _: &mut StdRng) -> Result<Loss> {
        let n = b.idx.len();
        let rows: Vec<u32> = b.idx.iter().copied().chain(b.idx.iter().map(|&k| p.next_idx[k as usize])).collect();
        let (e, tape) = self.enc.forward_tape(&io.rows(&p.x, &rows)?).hire()?;
        let (et, en) = (e.narrow(0, 0, n).hire()?, e.narrow(0, n, n).hire()?);
        let acts: Vec<u32> = b.idx.iter().map(|&k| r.actions[k as usize]).collect();
        let logits = self.idm.forward(&Tensor::cat(&[&et, &en], 1).hire()?).hire()?;
        let inv = io.masked_mean(&cross_entropy(&logits, &acts, io.dev)?, b.mask)?;
        let pred = self.fdm.forward(&Tensor::cat(&[&et, &io.one_hot(&acts)?], 1).hire()?).hire()?;
        let fwd = io.masked_mean(&mse(&pred, &en.detach())?, b.mask)?;
        let stats = vec![
            ("inverse_loss", inv.to_scalar::<f32>().hire()?),
            ("forward_loss", fwd.to_scalar::<f32>().hire()?),
            ("inverse_accuracy", accuracy(&logits, &acts)?),
        ];
        Ok(Loss { loss: (&inv + &fwd).hire()?, tapes: tape.into_iter().collect(), stats })
    }
}

register_reward! {
    Icm {
        code: "I",
        display: "ICM",
        summary: "curiosity: forward-model error in an inverse-dynamics embedding",
        paper_order: 2,
    }
}
