//! Hand-written forward and backward passes for the encoders on CPU in f32, outside candle's
//! autograd: plain chains of layers (im2col conv stacks, MLPs) here, IMPALA in `graph`.
//!
//! Why: for these small networks candle's graph costs as much as the arithmetic. Every gradient
//! is accumulated into a freshly zeroed tensor, every op allocates its output (page faults on
//! each minibatch), and activations, bias adds and reductions are separate passes. Here a layer is
//! one GEMM (the `gemm` crate, as candle uses) plus one fused bias+activation pass, buffers come
//! from a pool that the encoder keeps between calls, and the backward pass is written out:
//!
//! ```text
//! y = act(P W^T + b)         P: im2col patches of the input (a conv) or the input itself
//! G = dL/dy * act'(y)        act' from the output: ReLU 1[y>0], ELU 1 or y + 1
//! dW = G^T P,  db = sum_rows G,  dP = G W,  dx = col2im(dP)
//! ```
//!
//! The encoder's output is handed to candle as a fresh [`Var`], so the heads and losses stay
//! ordinary candle code; after `loss.backward()`, [`Tape::backward`] reads that Var's gradient and
//! adds the encoder's weight gradients to the same [`GradStore`]. The candle graph of the same
//! encoder ([`crate::Encoder::forward`]) is the oracle in the tests.
//!
//! The files (private modules): `chain` (plain stacks: forward, saved values, backward), `graph`
//! (IMPALA), `conv` (convolutions block by block, in cache), `activations` (the fused bias +
//! activation loops), `gemm` (the GEMM calls and the SIMD entry points of the activation loops:
//! every `unsafe` of the tape but one block in `chain`), `pool` (reusable buffers).

use std::sync::Arc;

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};

mod activations;
mod chain;
mod conv;
mod gemm;
pub(crate) mod graph;
mod pool;

pub(crate) use activations::Act;
pub(crate) use chain::Layer;
use chain::{ChainTape, INFER_FLOATS, batch_of, floats_per_row, forward};
pub(crate) use pool::Pool;

/// Inference: the stack's output `(B, O)` without keeping anything for a backward pass.
pub(crate) fn infer(layers: &[Layer], pool: &Arc<Pool>, x: &Tensor) -> Result<Tensor> {
    let batch = batch_of(layers, x)?;
    let chunk = (INFER_FLOATS / floats_per_row(layers)).max(1);
    let o = layers[layers.len() - 1].out();
    if batch <= chunk {
        let (y, _) = forward(layers, pool, x, batch, false)?;
        return Tensor::from_vec(y, (batch, o), x.device());
    }
    let mut out = Vec::with_capacity(batch * o);
    for start in (0..batch).step_by(chunk) {
        let n = chunk.min(batch - start);
        let (y, _) = forward(layers, pool, &x.narrow(0, start, n)?.contiguous()?, n, false)?;
        out.extend_from_slice(&y);
    }
    Tensor::from_vec(out, (batch, o), x.device())
}

/// Training forward: the output as a fresh [`Var`] (the root of candle's graph for what follows)
/// and the [`Tape`] that backpropagates into the layers' weights.
pub(crate) fn forward_tape(layers: &[Layer], pool: &Arc<Pool>, x: &Tensor) -> Result<(Tensor, Tape)> {
    let batch = batch_of(layers, x)?;
    let (y, saved) = forward(layers, pool, x, batch, true)?;
    let o = layers[layers.len() - 1].out();
    let out = Var::from_vec(y, (batch, o), x.device())?.into_inner();
    let tape = ChainTape { layers: layers.to_vec(), saved, out: out.clone(), batch, pool: pool.clone() };
    Ok((out, Tape(Inner::Chain(tape))))
}

/// The saved forward pass of an encoder; [`Tape::backward`] turns the output's gradient into the
/// weight and bias gradients.
pub struct Tape(Inner);

enum Inner {
    Chain(ChainTape),
    Graph(graph::GraphTape),
}

impl Tape {
    pub(crate) fn graph(t: graph::GraphTape) -> Self {
        Self(Inner::Graph(t))
    }

    /// Backpropagate the gradient that `grads` holds for the encoder's output into the encoder's
    /// weights (added to `grads`). No gradient for the output (the loss did not use it) is a no-op.
    pub fn backward(self, grads: &mut GradStore) -> Result<()> {
        match self.0 {
            Inner::Chain(t) => t.backward(grads),
            Inner::Graph(t) => t.backward(grads),
        }
    }
}

impl std::fmt::Debug for Tape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            Inner::Chain(t) => {
                f.debug_struct("Tape").field("layers", &t.layers.len()).field("batch", &t.batch).finish()
            }
            Inner::Graph(_) => f.write_str("Tape(graph)"),
        }
    }
}

/// Backward through candle's graph from `loss`, then through each tape.
pub fn backward(loss: &Tensor, tapes: impl IntoIterator<Item = Tape>) -> Result<GradStore> {
    let mut grads = loss.backward()?;
    for t in tapes {
        t.backward(&mut grads)?;
    }
    Ok(grads)
}

/// Floating-point operations the tape's matrix products have done so far in this process (all
/// threads, `2 m n k` a product): divide a difference by a time for the GFLOP/s of a phase, as
/// `hire-rewards`' `profile_reward` example does.
pub fn gemm_flops() -> u64 {
    gemm::flops()
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Tensor};
    use candle_nn::VarMap;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    use crate::encoder::{ConvImpl, EncoderOptions};
    use crate::{Builder, Encoder, EncoderKind, init, sorted_vars};

    fn max_rel_diff(a: &Tensor, b: &Tensor) -> f32 {
        let (a, b) =
            (a.flatten_all().unwrap().to_vec1::<f32>().unwrap(), b.flatten_all().unwrap().to_vec1::<f32>().unwrap());
        assert_eq!(a.len(), b.len());
        let scale = b.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-3);
        a.iter().zip(&b).fold(0f32, |m, (x, y)| m.max((x - y).abs())) / scale
    }

    /// The written-out forward and backward equal candle's graph of the same encoder: outputs,
    /// and the gradient of every weight under a loss that mixes the output with more candle ops.
    #[test]
    fn tape_matches_candle_graph_values_and_weight_grads() {
        let dev = Device::Cpu;
        // The oracle is candle's conv2d graph where it can take the shape; its backward fails
        // when the two sides leave different stride remainders (conv_transpose pads both alike),
        // so rectangular cases use the im2col graph ops (tested against conv2d in `layers`).
        let cases: [(EncoderKind, &[usize], usize, ConvImpl); 7] = [
            // IMPALA: residual blocks and (odd-sized) max pooling through the graph tape.
            (EncoderKind::Impala, &[12, 12, 3], 16, ConvImpl::Candle),
            (EncoderKind::Impala, &[11, 13, 3], 16, ConvImpl::Candle),
            (EncoderKind::Minigrid, &[7, 7, 3], 64, ConvImpl::Candle),
            (EncoderKind::Espeholt, &[9, 9, 3], 16, ConvImpl::Candle),
            (EncoderKind::Espeholt, &[9, 11, 3], 16, ConvImpl::Im2col),
            (EncoderKind::Mnih, &[36, 44, 3], 16, ConvImpl::Candle),
            (EncoderKind::Mlp, &[10], 8, ConvImpl::Candle),
        ];
        for (kind, shape, latent, oracle_impl) in cases {
            let vm = VarMap::new();
            let mut rng = StdRng::seed_from_u64(5);
            let enc = Encoder::new(
                &mut Builder::new(&vm, &dev, &mut rng).pp("e"),
                shape,
                EncoderOptions::new(kind).latent(latent),
            )
            .unwrap();
            let batch = 13;
            let per: usize = shape.iter().product();
            let mut dims = vec![batch];
            dims.extend_from_slice(shape);
            let x = Tensor::from_vec(init::uniform(batch, per, 2.0, &mut rng), dims, &dev).unwrap();
            let coef = Tensor::from_vec(init::uniform(batch, latent, 1.0, &mut rng), (batch, latent), &dev).unwrap();
            let loss = |y: &Tensor| (y * &coef).unwrap().tanh().unwrap().sum_all().unwrap();

            let oracle = enc.forward_with(&x, oracle_impl).unwrap();
            let g_oracle = loss(&oracle).backward().unwrap();
            // Twice: the second pass runs on recycled (stale) pool buffers.
            for round in 0..2 {
                let inferred = enc.infer(&x).unwrap();
                assert!(max_rel_diff(&inferred, &oracle) < 1e-5, "{kind} round {round}: infer differs");
                let (y, tape) = enc.forward_tape(&x).unwrap();
                assert!(tape.is_some(), "{kind} must take the tape path");
                assert!(max_rel_diff(&y, &oracle) < 1e-5, "{kind} round {round}: forward differs");
                let grads = super::backward(&loss(&y), tape).unwrap();
                for (name, v) in sorted_vars(&vm) {
                    let (a, b) = (grads.get(v.as_tensor()).unwrap(), g_oracle.get(v.as_tensor()).unwrap());
                    assert_eq!(a.dims(), b.dims(), "{kind} {name}");
                    let d = max_rel_diff(a, b);
                    assert!(d < 1e-4, "{kind} round {round}: grad of {name} differs by {d}");
                }
            }
        }
    }

    /// The vectorisable exp that ELU uses is within 2e-7 relative of f64 exp over its range.
    #[test]
    fn exp_nonpos_matches_exp() {
        let mut worst = 0f64;
        for i in 0..=200_000 {
            let x = -87.0f32 * i as f32 / 200_000.0;
            let want = (x as f64).exp();
            worst = worst.max(((super::activations::exp_nonpos(x) as f64) - want).abs() / want);
        }
        assert!(worst < 2e-7, "worst relative error {worst:e}");
        assert_eq!(super::activations::exp_nonpos(0.0), 1.0);
        assert!(
            super::activations::exp_nonpos(-1000.0) > 0.0 && super::activations::exp_nonpos(f32::NEG_INFINITY) > 0.0
        );
    }

    /// Frames too big for one inference pass are encoded in chunks, with the same result.
    #[test]
    fn chunked_inference_equals_one_pass() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let mut rng = StdRng::seed_from_u64(2);
        let enc = Encoder::new(
            &mut Builder::new(&vm, &dev, &mut rng),
            &[64, 64, 3],
            EncoderOptions::new(EncoderKind::Mnih).latent(32),
        )
        .unwrap();
        let (layers, _) = enc.plain_layers().unwrap();
        let per = super::chain::floats_per_row(layers);
        let batch = super::chain::INFER_FLOATS / per + 3;
        assert!(batch > super::chain::INFER_FLOATS / per, "the batch must need two chunks");
        let x = Tensor::from_vec(init::uniform(batch, 64 * 64 * 3, 1.0, &mut rng), (batch, 64, 64, 3), &dev).unwrap();
        let chunked = enc.infer(&x).unwrap();
        let (whole, _) = enc.forward_tape(&x).unwrap();
        assert_eq!(chunked.dims(), &[batch, 32]);
        assert!(max_rel_diff(&chunked, &whole) < 1e-6);
    }

    /// A loss that ignores the output leaves the weights without gradients (and does not fail).
    #[test]
    fn unused_output_gives_no_weight_gradients() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let mut rng = StdRng::seed_from_u64(1);
        let enc = Encoder::new(
            &mut Builder::new(&vm, &dev, &mut rng),
            &[7, 7, 3],
            EncoderOptions::new(EncoderKind::Minigrid),
        )
        .unwrap();
        let x = Tensor::ones((2, 7, 7, 3), candle_core::DType::F32, &dev).unwrap();
        let (_, tape) = enc.forward_tape(&x).unwrap();
        let other = candle_core::Var::from_vec(vec![1f32, 2.0], 2, &dev).unwrap();
        let grads = super::backward(&other.as_tensor().sqr().unwrap().sum_all().unwrap(), tape).unwrap();
        assert!(sorted_vars(&vm).iter().all(|(_, v)| grads.get(v.as_tensor()).is_none()));
        assert!(grads.get(other.as_tensor()).is_some());
    }
}
