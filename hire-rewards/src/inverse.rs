//! The inverse-dynamics embedding that E3B and PseudoCounts train.

use candle_core::Tensor;
use hire_core::Result;
use hire_nn::{Encoder, HireResultExt};

use crate::adapter::{Batch, Io, Loss, Setup};
use crate::common::PairRows;
use crate::nets::{Mlp, accuracy, cross_entropy};

/// An encoder trained by inverse dynamics: `IDM(phi(s_t), phi(s_{t+1})) -> a_t` (E3B,
/// PseudoCounts; Henaff et al., *E3B*, 2022, and Badia et al., *NGU*, 2020).
pub struct InverseDynamics {
    pub enc: Encoder,
    pub idm: Mlp,
}

impl InverseDynamics {
    /// The trained encoder and head.
    pub fn new(s: &mut Setup<'_>) -> Result<Self> {
        let enc = s.encoder("encoder", true)?;
        let idm = s.mlp("idm", 2 * s.latent, s.actions())?;
        Ok(Self { enc, idm })
    }

    /// Embeddings of all rows of `x` (no gradients).
    pub fn embed(&self, io: &Io<'_>, x: &[f32]) -> Result<Vec<f32>> {
        crate::common::to_vec(&io.encode(&self.enc, x)?)
    }

    /// The masked cross-entropy of one mini-batch of transitions whose `s_t` is row `k` of `p.x`
    /// and whose `s_{t+1}` is row `p.next_idx[k]`.
    pub fn loss(&self, io: &Io<'_>, p: &PairRows, actions: &[u32], b: &Batch<'_>) -> Result<Loss> {
        let n = b.idx.len();
        let rows: Vec<u32> = b.idx.iter().copied().chain(b.idx.iter().map(|&k| p.next_idx[k as usize])).collect();
        let (e, tape) = self.enc.forward_tape(&io.rows(&p.x, &rows)?).hire()?;
        let (et, en) = (e.narrow(0, 0, n).hire()?, e.narrow(0, n, n).hire()?);
        let logits = self.idm.forward(&Tensor::cat(&[&et, &en], 1).hire()?).hire()?;
        let acts: Vec<u32> = b.idx.iter().map(|&k| actions[k as usize]).collect();
        let loss = io.masked_mean(&cross_entropy(&logits, &acts, io.dev)?, b.mask)?;
        let mut l = Loss::named("inverse_loss", loss, tape)?;
        l.stats.push(("inverse_accuracy", accuracy(&logits, &acts)?));
        Ok(l)
    }
}
