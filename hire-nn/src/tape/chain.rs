//! A plain chain of layers (im2col conv stacks, MLPs): the forward pass, what it keeps, and its
//! tape's backward, layer by layer.

use std::sync::Arc;

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, bail};

use super::activations::Act;
use super::conv::{conv_backward, conv_forward};
use super::gemm::{Mat, act_backward, bias_act, gemm_into, matmul, matmul_new, set_len_written};
use super::pool::{Pool, with_f32};
use crate::im2col::Geometry;

/// One layer of a plain stack: a convolution (`geo` set, weight `(O, C, k, k)`) or a dense layer
/// (weight `(O, I)`), each with bias `(O)`.
#[derive(Debug, Clone)]
pub(crate) struct Layer {
    pub geo: Option<Geometry>,
    pub weight: Tensor,
    pub bias: Tensor,
    pub act: Act,
}

impl Layer {
    pub(super) fn out(&self) -> usize {
        self.bias.elem_count()
    }

    /// Columns of the layer's input rows (patch length or input width).
    pub(super) fn k(&self) -> usize {
        self.weight.elem_count() / self.out().max(1)
    }
}

/// Conv weight `(O, C, k, k)` as `(O, k * k * C)` in patch-column order `(dy, dx, c)`.
pub(super) fn conv_weight_rows(w: &[f32], o: usize, c: usize, k: usize, dst: &mut [f32]) {
    for oi in 0..o {
        for ci in 0..c {
            for dy in 0..k {
                for dx in 0..k {
                    dst[oi * k * k * c + (dy * k + dx) * c + ci] = w[((oi * c + ci) * k + dy) * k + dx];
                }
            }
        }
    }
}

/// The inverse of [`conv_weight_rows`].
fn conv_weight_unrows(rows: &[f32], o: usize, c: usize, k: usize) -> Vec<f32> {
    let mut w = vec![0f32; rows.len()];
    for oi in 0..o {
        for ci in 0..c {
            for dy in 0..k {
                for dx in 0..k {
                    w[((oi * c + ci) * k + dy) * k + dx] = rows[oi * k * k * c + (dy * k + dx) * c + ci];
                }
            }
        }
    }
    w
}

/// What one layer keeps for the backward pass.
pub(super) struct Saved {
    /// The layer's input when it is not the previous output (the network input, for the first).
    pub(super) rows: Option<Vec<f32>>,
    /// Post-activation output (`None` for the last layer: it lives in the output Var).
    pub(super) out: Option<Vec<f32>>,
    /// Conv weight in patch-row order.
    pub(super) wrows: Option<Vec<f32>>,
}

/// Forward pass of `layers` over `batch` inputs `x`; returns the output `(batch, O_last)` values
/// and, when `keep`, everything the backward pass needs.
pub(super) fn forward(
    layers: &[Layer],
    pool: &Pool,
    x: &Tensor,
    batch: usize,
    keep: bool,
) -> Result<(Vec<f32>, Vec<Saved>)> {
    let mut saved: Vec<Saved> = Vec::with_capacity(layers.len());
    // The current activation: the network input (borrowed) or the previous layer's output.
    let mut cur: Option<Vec<f32>> = None;
    let last = layers.len() - 1;
    for (i, l) in layers.iter().enumerate() {
        let (o, k) = (l.out(), l.k());
        let (mut rows_buf, wrows, y) = match l.geo {
            Some(g) => {
                // Gather, GEMM, bias and activation block by block (`conv`): no patch matrix is
                // kept, the backward gathers again from this layer's input.
                let r = batch * g.ho * g.wo;
                let mut wr = pool.take(o * k);
                with_f32(&l.weight, |w| conv_weight_rows(w, o, g.c, g.k, &mut wr))?;
                let mut y = if i == last { vec![0f32; r * o] } else { pool.take(r * o) };
                let mut run = |v: &[f32]| with_f32(&l.bias, |b| conv_forward(&g, batch, v, &wr, b, l.act, &mut y));
                match &cur {
                    Some(v) => run(v)?,
                    None => with_f32(x, run)??,
                }
                (None, Some(wr), y)
            }
            None => {
                // The last layer's output becomes the caller's tensor: a plain allocation, not pooled.
                let mut y = if i == last { Vec::with_capacity(batch * o) } else { pool.take(batch * o) };
                match &cur {
                    Some(v) => dense_forward(l, v, batch, &mut y)?,
                    None => with_f32(x, |v| dense_forward(l, v, batch, &mut y))??,
                }
                (None, None, y)
            }
        };
        // The previous activation is this layer's input: keep it (dense) or recycle it.
        let prev = cur.replace(y);
        if keep {
            if let Some(s) = saved.last_mut() {
                s.out = prev;
            } else {
                // The first layer reads the network input: copy it, the caller may drop x.
                let len = match l.geo {
                    Some(g) => batch * g.h * g.w * g.c,
                    None => batch * k,
                };
                let mut v = pool.take(len);
                with_f32(x, |xs| v.copy_from_slice(&xs[..len]))?;
                rows_buf = Some(v);
            }
            saved.push(Saved { rows: rows_buf, out: None, wrows });
        } else {
            prev.into_iter().chain(rows_buf).chain(wrows).for_each(|b| pool.put(b));
        }
    }
    Ok((cur.unwrap_or_default(), saved))
}

/// `y = act(x W^T + b)` for `rows` input rows `x` of a dense layer, written into `y`'s buffer
/// (room for `rows * O` values: pooled buffers are that long, a fresh output has the capacity).
pub(super) fn dense_forward(l: &Layer, x: &[f32], rows: usize, y: &mut Vec<f32>) -> Result<()> {
    let (o, k) = (l.out(), l.k());
    let n = rows * o;
    assert!(y.capacity() >= n, "tape: dense output buffer too small");
    with_f32(&l.weight, |w| gemm_into(y.as_mut_ptr(), rows, o, k, Mat::rows(x, k), Mat::t(w, k)))?;
    if y.len() < n {
        // SAFETY: the gemm_into just above wrote all n values of y's buffer, which has room for
        // them (checked above).
        #[allow(unsafe_code)]
        unsafe {
            set_len_written(y, n)
        };
    }
    with_f32(&l.bias, |b| bias_act(y, b, l.act))
}

/// Check `x` against the first layer and return the batch size.
pub(super) fn batch_of(layers: &[Layer], x: &Tensor) -> Result<usize> {
    let Some(first) = layers.first() else { bail!("tape: no layers") };
    let dims = x.dims();
    let per: usize = dims.iter().skip(1).product();
    let want = match first.geo {
        Some(g) => g.h * g.w * g.c,
        None => first.k(),
    };
    if dims.is_empty() || per != want {
        bail!("tape: input {dims:?} does not match the first layer ({want} values per row)");
    }
    Ok(dims[0])
}

/// Largest buffer (patches or output, in f32 values) one input row needs.
pub(super) fn floats_per_row(layers: &[Layer]) -> usize {
    let per = |l: &Layer| match l.geo {
        Some(g) => g.ho * g.wo * l.k().max(l.out()),
        None => l.k().max(l.out()),
    };
    layers.iter().map(per).max().unwrap_or(1).max(1)
}

/// Inference buffers stay under this many f32 values (64 MiB): big frames go in chunks.
pub(super) const INFER_FLOATS: usize = 16 << 20;

/// The tape of a plain chain of layers.
pub(super) struct ChainTape {
    pub(super) layers: Vec<Layer>,
    pub(super) saved: Vec<Saved>,
    pub(super) out: Tensor,
    pub(super) batch: usize,
    pub(super) pool: Arc<Pool>,
}

/// Add `g` to the gradient of `t` in `grads`.
fn accumulate(grads: &mut GradStore, t: &Tensor, g: Tensor) -> Result<()> {
    let g = match grads.get(t) {
        Some(prev) => (prev + g)?,
        None => g,
    };
    grads.insert(t, g);
    Ok(())
}

impl ChainTape {
    pub(super) fn backward(self, grads: &mut GradStore) -> Result<()> {
        let Some(gout) = grads.remove(&self.out) else {
            self.recycle();
            return Ok(());
        };
        let last = self.layers.len() - 1;
        let mut g = self.pool.take(self.batch * self.layers[last].out());
        with_f32(&gout.contiguous()?, |v| g.copy_from_slice(v))?;
        drop(gout);
        for i in (0..self.layers.len()).rev() {
            let (l, s) = (&self.layers[i], &self.saved[i]);
            let o = l.out();
            let db = match &s.out {
                Some(y) => act_backward(&mut g, y, l.act, o),
                None => with_f32(&self.out, |y| act_backward(&mut g, y, l.act, o))?,
            };
            // This layer's input: its own copy (the network input) or the previous output.
            let rows: &[f32] = match (&s.rows, i) {
                (Some(p), _) => p,
                (None, 0) => bail!("tape: first layer input missing"),
                (None, _) => match &self.saved[i - 1].out {
                    Some(y) => y,
                    None => bail!("tape: layer {i} input missing"),
                },
            };
            let wrows = s.wrows.as_deref();
            if let Some(dx) = layer_backward(l, &g, db, rows, wrows, self.batch, i > 0, &self.pool, grads)? {
                self.pool.put(std::mem::replace(&mut g, dx));
            }
        }
        self.pool.put(g);
        self.recycle();
        Ok(())
    }

    fn recycle(self) {
        for s in self.saved {
            s.rows.into_iter().chain(s.out).chain(s.wrows).for_each(|b| self.pool.put(b));
        }
    }
}

/// One layer's backward from `g`, the gradient of its output already through the activation
/// (whose bias gradient `db` is): adds the weight and bias gradients to `grads` and, when
/// `need_dx`, returns the gradient of the layer's input. `input` is the layer's input (NHWC
/// images for a conv, rows for a dense layer), `wrows` a conv's weight in patch-row order.
pub(super) fn layer_backward(
    l: &Layer,
    g: &[f32],
    db: Vec<f32>,
    input: &[f32],
    wrows: Option<&[f32]>,
    batch: usize,
    need_dx: bool,
    pool: &Pool,
    grads: &mut GradStore,
) -> Result<Option<Vec<f32>>> {
    let (o, k) = (l.out(), l.k());
    let (dw, dx) = match (l.geo, wrows) {
        (Some(geo), Some(wr)) => {
            let mut dx = need_dx.then(|| pool.take(batch * geo.h * geo.w * geo.c));
            (conv_backward(&geo, batch, input, g, wr, o, dx.as_deref_mut()), dx)
        }
        (Some(_), None) => bail!("tape: conv layer without its patch-order weight"),
        (None, _) => {
            let r = g.len() / o.max(1);
            let dw = matmul_new(o, k, r, Mat::t(g, o), Mat::rows(input, k));
            let dx = if need_dx {
                let mut dp = pool.take(r * k);
                with_f32(&l.weight, |w| matmul(&mut dp, r, k, o, Mat::rows(g, o), Mat::rows(w, k)))?;
                Some(dp)
            } else {
                None
            };
            (dw, dx)
        }
    };
    let dw = match l.geo {
        Some(geo) => conv_weight_unrows(&dw, o, geo.c, geo.k),
        None => dw,
    };
    let dev = l.weight.device();
    accumulate(grads, &l.weight, Tensor::from_vec(dw, l.weight.shape(), dev)?)?;
    accumulate(grads, &l.bias, Tensor::from_vec(db, o, dev)?)?;
    Ok(dx)
}
