//! The PPO loss, as in CleanRL's ppo.py:
//! `loss = pg_loss - ent_coef * entropy + vf_coef * v_loss` with the clipped surrogate
//! `pg_loss = mean(max(-A * ratio, -A * clip(ratio, 1 - c, 1 + c)))` and the clipped value loss
//! `v_loss = 0.5 * mean(max((V - R)^2, (V_old + clip(V - V_old, -vc, vc) - R)^2))`.
//! With two value heads only the extrinsic head's loss is clipped, as CleanRL's RND PPO: the
//! intrinsic returns are large and drift, and a 0.1 clip would let that head move 0.1 an update.

use candle_core::{D, DType, Result as CResult, Tensor};

/// Loss coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossCoefs {
    pub clip_coef: f64,
    /// Clip the value loss of the first `clipped_heads` heads (the extrinsic one).
    pub clip_vloss: bool,
    pub vf_clip: f64,
    pub clipped_heads: usize,
    pub ent_coef: f64,
    pub vf_coef: f64,
}

/// Diagnostics of one minibatch (no gradients).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LossStats {
    pub policy_loss: f32,
    pub value_loss: f32,
    pub entropy: f32,
    /// `mean((ratio - 1) - log ratio)` (CleanRL's `approx_kl`).
    pub approx_kl: f32,
    /// Fraction of samples with `|ratio - 1| > clip_coef`.
    pub clip_frac: f32,
}

impl LossStats {
    /// Add another minibatch's statistics, field by field.
    pub fn add(&mut self, o: &LossStats) {
        self.policy_loss += o.policy_loss;
        self.value_loss += o.value_loss;
        self.entropy += o.entropy;
        self.approx_kl += o.approx_kl;
        self.clip_frac += o.clip_frac;
    }

    /// Every field divided by `n` (a sum of `n` minibatches into their mean).
    pub fn divided(&self, n: f32) -> LossStats {
        LossStats {
            policy_loss: self.policy_loss / n,
            value_loss: self.value_loss / n,
            entropy: self.entropy / n,
            approx_kl: self.approx_kl / n,
            clip_frac: self.clip_frac / n,
        }
    }
}

/// The rollout's side of one minibatch, as the loss takes it (all on one device); the
/// network's side (logits and values) comes from the forward pass over its observations.
#[derive(Debug)]
pub struct Minibatch {
    /// `(B, 1)` u32 actions taken.
    pub actions: Tensor,
    /// `(B)` log-probabilities of the actions under the rollout policy.
    pub old_logp: Tensor,
    /// `(B)` advantages (already normalised if wanted).
    pub advantages: Tensor,
    /// `(B, H)` returns and rollout values (H = 1, or 2 for the two-head critic).
    pub returns: Tensor,
    pub old_values: Tensor,
}

/// The scalar loss to minimise, and its parts, for the current policy's `(B, A)` logits and
/// `(B, H)` values on the minibatch `b`. Each value head contributes its own mean loss.
pub fn ppo_loss(logits: &Tensor, values: &Tensor, b: &Minibatch, c: &LossCoefs) -> CResult<(Tensor, LossStats)> {
    let logp_all = candle_nn::ops::log_softmax(logits, D::Minus1)?;
    let logp = logp_all.gather(&b.actions, 1)?.squeeze(1)?;
    let logratio = (&logp - &b.old_logp)?;
    let ratio = logratio.exp()?;

    let neg_adv = b.advantages.neg()?;
    let pg1 = (&neg_adv * &ratio)?;
    let pg2 = (&neg_adv * ratio.clamp(1.0 - c.clip_coef, 1.0 + c.clip_coef)?)?;
    let pg_loss = pg1.maximum(&pg2)?.mean_all()?;

    let v_unclipped = (values - &b.returns)?.sqr()?;
    let heads = values.dim(1)?;
    let clipped = if c.clip_vloss { c.clipped_heads.min(heads) } else { 0 };
    let v_per = if clipped > 0 {
        let v_clipped = (&b.old_values + (values - &b.old_values)?.clamp(-c.vf_clip, c.vf_clip)?)?;
        let v_max = v_unclipped.maximum(&(v_clipped - &b.returns)?.sqr()?)?;
        if clipped == heads {
            v_max
        } else {
            Tensor::cat(&[v_max.narrow(1, 0, clipped)?, v_unclipped.narrow(1, clipped, heads - clipped)?], 1)?
        }
    } else {
        v_unclipped
    };
    // Mean over the batch per head, summed over heads.
    let v_loss = (v_per.mean(0)?.sum_all()? * 0.5)?;

    let entropy = (logp_all.exp()? * &logp_all)?.sum(1)?.neg()?.mean_all()?;
    let loss = ((&pg_loss - (&entropy * c.ent_coef)?)? + (&v_loss * c.vf_coef)?)?;

    // Diagnostics in one host read.
    let approx_kl = ((&ratio - 1.0)? - &logratio)?.mean_all()?;
    let clip_frac = (&ratio - 1.0)?.abs()?.gt(c.clip_coef)?.to_dtype(DType::F32)?.mean_all()?;
    let d = Tensor::stack(&[&pg_loss, &v_loss, &entropy, &approx_kl, &clip_frac], 0)?.detach().to_vec1::<f32>()?;
    let stats = LossStats { policy_loss: d[0], value_loss: d[1], entropy: d[2], approx_kl: d[3], clip_frac: d[4] };
    Ok((loss, stats))
}

/// Advantage normalisation per minibatch: `(a - mean) / (std + 1e-8)` with torch's unbiased std.
pub fn normalize_advantages(a: &mut [f32]) {
    let n = a.len();
    if n < 2 {
        return; // the unbiased std of one sample is undefined
    }
    let mean = a.iter().map(|&x| x as f64).sum::<f64>() / n as f64;
    let var = a.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    a.iter_mut().for_each(|x| *x = ((*x as f64 - mean) / (std + 1e-8)) as f32);
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    fn t(v: &[f32], shape: &[usize]) -> Tensor {
        Tensor::from_vec(v.to_vec(), shape, &Device::Cpu).unwrap()
    }

    /// Two samples, two actions, with ratios chosen to fall inside and outside the clip range.
    #[test]
    fn clipped_losses_match_hand_computed_values() {
        let dev = Device::Cpu;
        // Sample 0: logits (0, 0) -> p(a=0) = 0.5; old logp = ln 0.4 -> ratio 1.25 (clipped at 1.2).
        // Sample 1: logits (ln 3, 0) -> p(a=1) = 0.25; old logp = ln 0.25 -> ratio 1.0.
        let logits = t(&[0.0, 0.0, 3f32.ln(), 0.0], &[2, 2]);
        let actions = Tensor::from_vec(vec![0u32, 1], (2, 1), &dev).unwrap();
        let old_logp = t(&[0.4f32.ln(), 0.25f32.ln()], &[2]);
        let adv = t(&[1.0, -2.0], &[2]);
        // Values: sample 0 moves 0.5 from old (clipped to 0.2); sample 1 moves 0.1 (inside).
        let values = t(&[1.5, 0.1], &[2, 1]);
        let old_values = t(&[1.0, 0.0], &[2, 1]);
        let returns = t(&[2.0, 1.0], &[2, 1]);
        let c = LossCoefs {
            clip_coef: 0.2,
            clip_vloss: true,
            vf_clip: 0.2,
            clipped_heads: 1,
            ent_coef: 0.01,
            vf_coef: 0.5,
        };
        let b = Minibatch { actions, old_logp, advantages: adv, returns, old_values };
        let (loss, s) = ppo_loss(&logits, &values, &b, &c).unwrap();
        // pg: s0 max(-1.25, -1.2) = -1.2; s1 max(2*1, 2*1) = 2 -> mean 0.4
        assert!((s.policy_loss - 0.4).abs() < 1e-5, "{s:?}");
        // v: s0 max((1.5-2)^2, (1.2-2)^2) = 0.64; s1 max(0.81, 0.81) = 0.81 -> 0.5 * 0.725
        assert!((s.value_loss - 0.3625).abs() < 1e-5, "{s:?}");
        // entropy: s0 ln 2; s1 -(0.75 ln 0.75 + 0.25 ln 0.25)
        let h1 = -(0.75f32 * 0.75f32.ln() + 0.25 * 0.25f32.ln());
        let ent = (2f32.ln() + h1) / 2.0;
        assert!((s.entropy - ent).abs() < 1e-5, "{s:?}");
        // One of two ratios is outside [0.8, 1.2].
        assert_eq!(s.clip_frac, 0.5);
        let kl = ((0.25 - 1.25f32.ln()) + 0.0) / 2.0;
        assert!((s.approx_kl - kl).abs() < 1e-5, "{s:?}");
        let total = loss.to_scalar::<f32>().unwrap();
        assert!((total - (0.4 - 0.01 * ent + 0.5 * 0.3625)).abs() < 1e-5);
        // Gradient flows only through the unclipped sample of the surrogate: d pg / d logits[0]
        // is zero for sample 0 (clipped, ratio above 1 + c with A > 0).
        let logits_var = candle_core::Var::from_tensor(&logits).unwrap();
        let c0 = LossCoefs { ent_coef: 0.0, vf_coef: 0.0, ..c };
        let (l, _) = ppo_loss(logits_var.as_tensor(), &values, &b, &c0).unwrap();
        let g = l.backward().unwrap();
        let gl = g.get(logits_var.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
        assert_eq!(gl[0], [0.0, 0.0]);
        assert!(gl[1][0].abs() > 1e-3);
    }

    #[test]
    fn unclipped_value_loss_when_disabled() {
        let dev = Device::Cpu;
        let logits = t(&[0.0, 0.0], &[1, 2]);
        let actions = Tensor::from_vec(vec![0u32], (1, 1), &dev).unwrap();
        let c = LossCoefs {
            clip_coef: 0.2,
            clip_vloss: false,
            vf_clip: 0.2,
            clipped_heads: 1,
            ent_coef: 0.0,
            vf_coef: 1.0,
        };
        let (values, old, ret) = (t(&[3.0], &[1, 1]), t(&[0.0], &[1, 1]), t(&[1.0], &[1, 1]));
        let b = Minibatch {
            actions,
            old_logp: t(&[0.5f32.ln()], &[1]),
            advantages: t(&[0.0], &[1]),
            returns: ret,
            old_values: old,
        };
        let (_, s) = ppo_loss(&logits, &values, &b, &c).unwrap();
        assert!((s.value_loss - 2.0).abs() < 1e-6); // 0.5 * (3 - 1)^2
        let (_, s) = ppo_loss(&logits, &values, &b, &LossCoefs { clip_vloss: true, ..c }).unwrap();
        // clipped: max(4, (0.2 - 1)^2 = 0.64) = 4 -> the max keeps the pessimistic one
        assert!((s.value_loss - 2.0).abs() < 1e-6);
    }

    /// Two heads, one sample: the extrinsic head's loss is clipped, the intrinsic head's is not
    /// (its gradient is the plain `V - R`), and the head losses add.
    #[test]
    fn two_heads_clip_only_the_extrinsic_value_loss() {
        let dev = Device::Cpu;
        let logits = t(&[0.0, 0.0], &[1, 2]);
        let actions = Tensor::from_vec(vec![0u32], (1, 1), &dev).unwrap();
        let c =
            LossCoefs { clip_coef: 0.2, clip_vloss: true, vf_clip: 0.2, clipped_heads: 1, ent_coef: 0.0, vf_coef: 1.0 };
        // Both heads moved 0.5 from old towards returns 2: clipped they would stand at 0.2.
        let values = candle_core::Var::from_tensor(&t(&[0.5, 0.5], &[1, 2])).unwrap();
        let (old, ret) = (t(&[0.0, 0.0], &[1, 2]), t(&[2.0, 2.0], &[1, 2]));
        let adv = t(&[0.0], &[1]);
        let old_logp = t(&[0.5f32.ln()], &[1]);
        let b = Minibatch { actions, old_logp, advantages: adv, returns: ret, old_values: old };
        let (loss, s) = ppo_loss(&logits, values.as_tensor(), &b, &c).unwrap();
        // head 0: max(1.5^2, 1.8^2) = 3.24; head 1: 1.5^2 = 2.25 -> 0.5 * (3.24 + 2.25)
        assert!((s.value_loss - 2.745).abs() < 1e-5, "{s:?}");
        let g = loss.backward().unwrap().get(values.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
        assert_eq!(g[0][0], 0.0, "the clipped head gets no gradient");
        assert!((g[0][1] + 1.5).abs() < 1e-5, "{g:?}");
        let (_, s) = ppo_loss(&logits, values.as_tensor(), &b, &LossCoefs { clipped_heads: 2, ..c }).unwrap();
        assert!((s.value_loss - 3.24).abs() < 1e-5, "{s:?}");
    }

    #[test]
    fn advantage_normalisation_uses_unbiased_std() {
        let mut a = [1.0, 2.0, 3.0];
        normalize_advantages(&mut a);
        assert!((a[0] + 1.0).abs() < 1e-6 && a[1].abs() < 1e-6 && (a[2] - 1.0).abs() < 1e-6, "{a:?}");
        let mut one = [5.0];
        normalize_advantages(&mut one);
        assert_eq!(one, [5.0]);
    }
}
