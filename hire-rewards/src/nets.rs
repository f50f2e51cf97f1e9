//! The networks of the modules (as in the authors' RLeXplore library) and the pieces of their
//! training steps.
//!
//! Encoders come from hire-nn; the inverse and forward dynamics heads are the library's
//! `Linear(in, 256) -> ReLU -> Linear(256, out)`. Losses are per-sample and reduced with the
//! update-proportion mask, `sum(mask * loss) / max(sum(mask), 1)` (RLeXplore's
//! `update_proportion`).

use std::path::Path;

use candle_core::{DType, Device, Module, Tensor};
use candle_nn::VarMap;
use hire_core::{Error, ObsSpace, Result};
use hire_nn::encoder::EncoderOptions;
use hire_nn::{Adam, AdamConfig, Builder, Encoder, EncoderKind, HireResultExt, Init, Linear, Tape};

/// Rows encoded per forward pass (bounds the im2col buffers; big enough for efficient GEMMs).
const ENCODE_CHUNK: usize = 4096;

/// `Linear(inp, hidden) -> ReLU -> Linear(hidden, out)`.
#[derive(Debug, Clone)]
pub struct Mlp {
    l1: Linear,
    l2: Linear,
}

impl Mlp {
    pub fn new(b: &mut Builder<'_>, name: &str, inp: usize, out: usize, init: Init) -> Result<Self> {
        let mut s = b.pp(name);
        Ok(Self { l1: s.linear("fc1", inp, 256, init)?, l2: s.linear("fc2", 256, out, init)? })
    }

    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.l2.forward(&self.l1.forward_relu(x)?)
    }
}

/// Build an encoder named `name` for `space`.
pub fn encoder(
    b: &mut Builder<'_>,
    name: &str,
    space: &ObsSpace,
    kind: EncoderKind,
    latent: usize,
    init: Init,
) -> Result<Encoder> {
    Encoder::new(&mut b.pp(name), &space.shape, EncoderOptions::new(kind).latent(latent).init(init))
}

/// Input tensor `(rows, *shape)` from `rows` normalised observations.
pub fn input(x: Vec<f32>, rows: usize, space: &ObsSpace, dev: &Device) -> Result<Tensor> {
    let mut dims = vec![rows];
    dims.extend_from_slice(&space.shape);
    Tensor::from_vec(x, dims, dev).hire()
}

/// Input tensor of the rows `idx` of `x` (each `space.len()` values).
pub fn gather_input(x: &[f32], idx: &[u32], space: &ObsSpace, dev: &Device) -> Result<Tensor> {
    let len = space.len();
    let mut v = Vec::with_capacity(idx.len() * len);
    for &r in idx {
        v.extend_from_slice(&x[r as usize * len..(r as usize + 1) * len]);
    }
    input(v, idx.len(), space, dev)
}

/// Embeddings of all `x.len() / space.len()` rows, in chunks, without gradients.
pub fn encode_all(enc: &Encoder, x: &[f32], space: &ObsSpace, dev: &Device) -> Result<Tensor> {
    let len = space.len().max(1);
    let rows = x.len() / len;
    let mut parts = Vec::new();
    for start in (0..rows).step_by(ENCODE_CHUNK) {
        let n = ENCODE_CHUNK.min(rows - start);
        let t = input(x[start * len..(start + n) * len].to_vec(), n, space, dev)?;
        parts.push(enc.infer(&t).hire()?);
    }
    match parts.len() {
        0 => Tensor::zeros((0, enc.latent()), DType::F32, dev).hire(),
        1 => Ok(parts.remove(0)),
        _ => Tensor::cat(&parts, 0).hire(),
    }
}

/// `(B, n)` one-hot actions.
pub fn one_hot(actions: &[u32], n: usize, dev: &Device) -> Result<Tensor> {
    let mut v = vec![0.0f32; actions.len() * n];
    for (r, &a) in actions.iter().enumerate() {
        if (a as usize) < n {
            v[r * n + a as usize] = 1.0;
        }
    }
    Tensor::from_vec(v, (actions.len(), n), dev).hire()
}

/// Per-sample cross-entropy of `logits (B, A)` against action indices.
pub fn cross_entropy(logits: &Tensor, actions: &[u32], dev: &Device) -> Result<Tensor> {
    let a = Tensor::from_vec(actions.to_vec(), (actions.len(), 1), dev).hire()?;
    candle_nn::ops::log_softmax(logits, 1)
        .and_then(|lp| lp.gather(&a, 1))
        .and_then(|g| g.squeeze(1))
        .and_then(|g| g.neg())
        .hire()
}

/// Per-sample mean over dims of `(a - b)^2`, `(B,)`.
pub fn mse(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    (a - b).and_then(|d| d.sqr()).and_then(|d| d.mean(1)).hire()
}

/// `sum(mask * loss) / max(sum(mask), 1)`.
pub fn masked_mean(loss: &Tensor, mask: &[f32], dev: &Device) -> Result<Tensor> {
    let denom = mask.iter().sum::<f32>().max(1.0) as f64;
    let m = Tensor::from_slice(mask, mask.len(), dev).hire()?;
    (loss * m).and_then(|x| x.sum_all()).and_then(|x| x / denom).hire()
}

/// Accuracy of `logits` against actions (for the stats).
pub fn accuracy(logits: &Tensor, actions: &[u32]) -> Result<f32> {
    let pred = logits.argmax(1).and_then(|p| p.to_vec1::<u32>()).hire()?;
    let hits = pred.iter().zip(actions).filter(|(p, a)| p == a).count();
    Ok(hits as f32 / actions.len().max(1) as f32)
}

/// Trained networks: their variables and one Adam over all of them (one optimiser per network,
/// as the library has, is the same update since Adam is per parameter and they share the lr).
pub struct Trained {
    pub varmap: VarMap,
    pub adam: Adam,
}

impl Trained {
    pub fn new(varmap: VarMap, lr: f64) -> Result<Self> {
        let adam = Adam::new(&varmap, AdamConfig { lr, ..AdamConfig::default() })?;
        Ok(Self { varmap, adam })
    }

    /// Backpropagate (through candle's graph, then the encoders' [`Tape`]s) and
    /// step (no gradient clipping, as the library).
    pub fn step(&mut self, loss: &Tensor, tapes: impl IntoIterator<Item = Tape>) -> Result<()> {
        let grads = hire_nn::tape::backward(loss, tapes).hire()?;
        self.adam.step(&grads)
    }

    pub fn save(&self, dir: &Path, name: &str) -> Result<()> {
        save_varmap(&self.varmap, &dir.join(format!("{name}.safetensors")))?;
        self.adam.save(&dir.join(format!("{name}.adam.safetensors")))
    }

    pub fn load(&mut self, dir: &Path, name: &str) -> Result<()> {
        load_varmap(&mut self.varmap, &dir.join(format!("{name}.safetensors")))?;
        self.adam.load(&dir.join(format!("{name}.adam.safetensors")))
    }
}

/// Save a var map as safetensors.
pub fn save_varmap(vm: &VarMap, path: &Path) -> Result<()> {
    vm.save(path).map_err(|e| Error::Backend(format!("{}: {}", path.display(), hire_nn::candle_error(e))))
}

/// Load a var map saved by [`save_varmap`] into existing variables.
pub fn load_varmap(vm: &mut VarMap, path: &Path) -> Result<()> {
    vm.load(path).map_err(|e| Error::Backend(format!("{}: {}", path.display(), hire_nn::candle_error(e))))
}
