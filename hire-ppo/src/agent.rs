//! The actor-critic: a shared encoder with a categorical policy head and one or two value heads,
//! initialised as CleanRL does (orthogonal: gain sqrt 2 in the encoder, 0.01 policy, 1.0 value)
//! or, with `init = "rllte"`, as the authors' library does (convs sqrt 2, every linear layer 1).

use candle_core::{D, Device, Module, Result as CResult, Tensor};
use candle_nn::VarMap;

use crate::config::PolicyInit;
use crate::rng::Pcg32;
use hire_core::{ObsRef, ObsSpace, Result};
use hire_nn::encoder::EncoderOptions;
use hire_nn::{Builder, Encoder, EncoderKind, HireResultExt, Init, Linear, Tape};

/// Encoder + heads, with its variables in `varmap` (names `encoder.*`, `policy.*`, `value.*`).
pub struct Agent {
    pub varmap: VarMap,
    pub device: Device,
    encoder: Encoder,
    policy: Linear,
    value: Linear,
    obs_space: ObsSpace,
    obs_scale: f32,
    heads: usize,
}

impl std::fmt::Debug for Agent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Agent").field("encoder", &self.encoder.kind()).field("heads", &self.heads).finish()
    }
}

impl Agent {
    /// Build with weights drawn from `rng` as `init` says. `heads` is 1, or 2 for the two-head
    /// critic.
    pub fn new(
        obs_space: &ObsSpace,
        actions: usize,
        kind: EncoderKind,
        latent: usize,
        heads: usize,
        obs_scale: f32,
        init: PolicyInit,
        device: &Device,
        rng: &mut Pcg32,
    ) -> Result<Self> {
        let varmap = VarMap::new();
        let mut b = Builder::new(&varmap, device, rng);
        let latent = if latent == 0 { kind.default_latent() } else { latent };
        let unit = Init::Orthogonal { gain: 1.0 };
        let (opts, policy_init) = match init {
            PolicyInit::Cleanrl => (EncoderOptions::new(kind), Init::Orthogonal { gain: 0.01 }),
            PolicyInit::Rllte => (EncoderOptions::new(kind).linear_init(unit), unit),
        };
        let encoder = Encoder::new(&mut b.pp("encoder"), &obs_space.shape, opts.latent(latent))?;
        let policy = b.linear("policy", latent, actions, policy_init)?;
        let value = b.linear("value", latent, heads, unit)?;
        Ok(Self {
            varmap,
            device: device.clone(),
            encoder,
            policy,
            value,
            obs_space: obs_space.clone(),
            obs_scale,
            heads,
        })
    }

    /// Number of value heads.
    pub fn heads(&self) -> usize {
        self.heads
    }

    /// The encoder network.
    pub fn encoder_kind(&self) -> EncoderKind {
        self.encoder.kind()
    }

    /// A batch of observations as the network input.
    pub fn input(&self, obs: ObsRef<'_>, batch: usize) -> Result<Tensor> {
        hire_nn::obs_to_tensor(obs, batch, &self.obs_space, self.obs_scale, &self.device)
    }

    /// Input from raw f32 data already scaled (minibatches gathered from the rollout).
    pub fn input_from_vec(&self, data: Vec<f32>, batch: usize) -> Result<Tensor> {
        let mut dims = vec![batch];
        dims.extend_from_slice(&self.obs_space.shape);
        Tensor::from_vec(data, dims, &self.device).hire()
    }

    /// Observation multiplier.
    pub fn obs_scale(&self) -> f32 {
        self.obs_scale
    }

    /// `(logits (B, A), values (B, heads))`, without gradients (acting).
    pub fn forward(&self, x: &Tensor) -> CResult<(Tensor, Tensor)> {
        self.heads_of(self.encoder.infer(x)?)
    }

    /// `(logits, values)` for training, with the encoder's [`Tape`] when it ran on the fast CPU
    /// path: pass it to [`hire_nn::Adam::backward_step_with`].
    pub fn forward_train(&self, x: &Tensor) -> CResult<(Tensor, Tensor, Option<Tape>)> {
        let (h, tape) = self.encoder.forward_tape(x)?;
        let (logits, values) = self.heads_of(h)?;
        Ok((logits, values, tape))
    }

    /// The candle graph of the same network, end to end (the oracle for the fast path).
    pub fn forward_graph(&self, x: &Tensor) -> CResult<(Tensor, Tensor)> {
        self.heads_of(self.encoder.forward(x)?)
    }

    fn heads_of(&self, h: Tensor) -> CResult<(Tensor, Tensor)> {
        // The MLP encoder ends in a Linear; the heads want a non-linear trunk.
        let h = if self.encoder.kind() == EncoderKind::Mlp { h.relu()? } else { h };
        Ok((self.policy.forward(&h)?, self.value.forward(&h)?))
    }

    /// `(log-probabilities (B, A), values (B, heads))` as host vectors, for acting.
    pub fn act_host(&self, x: &Tensor) -> Result<(Vec<f32>, Vec<f32>)> {
        let (logits, values) = self.forward(x).hire()?;
        let logp = candle_nn::ops::log_softmax(&logits, D::Minus1).hire()?;
        Ok((logp.flatten_all().hire()?.to_vec1().hire()?, values.flatten_all().hire()?.to_vec1().hire()?))
    }

    /// Values only, `(B * heads)` host vector.
    pub fn values_host(&self, x: &Tensor) -> Result<Vec<f32>> {
        let (_, v) = self.forward(x).hire()?;
        v.flatten_all().hire()?.to_vec1().hire()
    }
}

/// Sample an action from one row of log-probabilities with `u ~ U[0, 1)` from our RNG
/// (inverse CDF; candle's RNG cannot be seeded).
pub fn sample_categorical(logp: &[f32], u: f32) -> usize {
    let mut acc = 0f32;
    for (a, &lp) in logp.iter().enumerate() {
        acc += lp.exp();
        if u < acc {
            return a;
        }
    }
    // Rounding left the CDF just below 1: take the last action with non-zero mass.
    logp.iter().rposition(|lp| lp.is_finite()).unwrap_or(0)
}

/// Index of the largest entry (first on ties).
pub fn argmax(v: &[f32]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn categorical_sampling_follows_the_cdf() {
        let logp = [0.2f32.ln(), 0.5f32.ln(), 0.3f32.ln()];
        assert_eq!(sample_categorical(&logp, 0.0), 0);
        assert_eq!(sample_categorical(&logp, 0.19), 0);
        assert_eq!(sample_categorical(&logp, 0.21), 1);
        assert_eq!(sample_categorical(&logp, 0.69), 1);
        assert_eq!(sample_categorical(&logp, 0.71), 2);
        assert_eq!(sample_categorical(&logp, 0.9999999), 2);
        assert_eq!(argmax(&[0.1, 0.7, 0.7, 0.2]), 1);
    }

    #[test]
    fn heads_are_initialised_small_policy_unit_value() {
        let mut rng = Pcg32::new(0, 1);
        let a = Agent::new(&space(), 7, EncoderKind::Minigrid, 0, 2, 1.0, PolicyInit::Cleanrl, &Device::Cpu, &mut rng)
            .unwrap();
        let norm = |t: &Tensor| t.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap().sqrt();
        // Orthogonal rows: Frobenius norm = gain * sqrt(rows).
        assert!((norm(a.policy.weight()) - 0.01 * 7f32.sqrt()).abs() < 1e-4);
        assert!((norm(a.value.weight()) - 2f32.sqrt()).abs() < 1e-4);
        let x = a.input(ObsRef::U8(&[1u8; 2 * 147]), 2).unwrap();
        let (lp, v) = a.act_host(&x).unwrap();
        assert_eq!((lp.len(), v.len()), (14, 4));
        // A near-uniform initial policy.
        assert!(lp.iter().all(|l| (l - (1.0f32 / 7.0).ln()).abs() < 0.05), "{lp:?}");
    }

    #[test]
    fn rllte_init_scales_only_the_linear_layers() {
        let build = |init| {
            let mut rng = Pcg32::new(0, 1);
            Agent::new(&space(), 7, EncoderKind::Minigrid, 0, 2, 1.0, init, &Device::Cpu, &mut rng).unwrap()
        };
        let (c, r) = (build(PolicyInit::Cleanrl), build(PolicyInit::Rllte));
        let var = |a: &Agent, name: &str| -> Vec<f32> {
            let data = a.varmap.data().lock().unwrap();
            data[name].as_tensor().flatten_all().unwrap().to_vec1().unwrap()
        };
        // The same draws, scaled by the gains: convs alike (sqrt 2), the encoder's linear layer
        // 1 / sqrt 2 of CleanRL's, the policy head 100x, the value head alike.
        assert_eq!(var(&c, "encoder.conv1.weight"), var(&r, "encoder.conv1.weight"));
        for (name, ratio) in [("encoder.fc.weight", 0.5f32.sqrt()), ("policy.weight", 100.0), ("value.weight", 1.0)] {
            let (wc, wr) = (var(&c, name), var(&r, name));
            assert_eq!(wc.len(), wr.len());
            assert!(wc.iter().zip(&wr).all(|(a, b)| (a * ratio - b).abs() <= 1e-5 * b.abs().max(1e-3)), "{name}");
        }
        // So the first policy is not uniform: some state prefers some action.
        let obs: Vec<u8> = (0..2 * 147).map(|i| (i * 7 % 11) as u8).collect();
        let (lp, _) = r.act_host(&r.input(ObsRef::U8(&obs), 2).unwrap()).unwrap();
        assert!(lp.iter().any(|l| (l - (1.0f32 / 7.0).ln()).abs() > 0.05), "{lp:?}");
    }

    fn space() -> ObsSpace {
        ObsSpace::image(7, 7, 3, 10.0)
    }
}
