//! Hand-written forward and backward passes for the encoders on CPU in f32, outside candle's
//! autograd: plain chains of layers (im2col conv stacks, MLPs) here, IMPALA in [`graph`].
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

use std::sync::{Arc, Mutex};

use candle_core::backprop::GradStore;
use candle_core::{CpuStorage, Result, Storage, Tensor, Var, bail};

use crate::im2col::Geometry;

pub(crate) mod graph;

/// Activation after a layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Act {
    Relu,
    /// ELU with alpha 1.
    Elu,
    Identity,
}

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
    fn out(&self) -> usize {
        self.bias.elem_count()
    }

    /// Columns of the layer's input rows (patch length or input width).
    fn k(&self) -> usize {
        self.weight.elem_count() / self.out().max(1)
    }
}

/// Reusable f32 buffers. Every use overwrites what it reads back (patches write their zero
/// padding, col2im and max-pool gradients clear their buffer first), so stale contents are fine.
#[derive(Default)]
pub(crate) struct Pool(Mutex<Vec<Vec<f32>>>);

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Pool")
    }
}

impl Pool {
    /// A buffer of length `n`: the smallest pooled one that fits, else a new one.
    fn take(&self, n: usize) -> Vec<f32> {
        let mut bufs = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let best = bufs.iter().enumerate().filter(|(_, b)| b.capacity() >= n).min_by_key(|(_, b)| b.capacity());
        let mut v = match best {
            Some((i, _)) => bufs.swap_remove(i),
            None => Vec::new(),
        };
        v.resize(n, 0.0);
        v
    }

    fn put(&self, v: Vec<f32>) {
        if v.capacity() > 0 {
            self.0.lock().unwrap_or_else(|e| e.into_inner()).push(v);
        }
    }
}

/// Run `f` on the contiguous f32 contents of a CPU tensor.
fn with_f32<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Result<R> {
    let (s, l) = t.storage_and_layout();
    let Some((start, end)) = l.contiguous_offsets() else { bail!("tape: tensor must be contiguous") };
    match &*s {
        Storage::Cpu(CpuStorage::F32(v)) => Ok(f(&v[start..end])),
        _ => bail!("tape: only CPU f32 tensors are supported"),
    }
}

fn parallelism() -> gemm::Parallelism {
    match candle_core::utils::get_num_threads() {
        0 | 1 => gemm::Parallelism::None,
        n => gemm::Parallelism::Rayon(n),
    }
}

/// A strided read-only matrix operand: element `(i, j)` is `data[i * rs + j * cs]`.
#[derive(Clone, Copy)]
struct Mat<'a> {
    data: &'a [f32],
    rs: usize,
    cs: usize,
}

impl<'a> Mat<'a> {
    fn rows(data: &'a [f32], cols: usize) -> Self {
        Self { data, rs: cols, cs: 1 }
    }

    /// The transpose of a row-major matrix with `cols` columns.
    fn t(data: &'a [f32], cols: usize) -> Self {
        Self { data, rs: 1, cs: cols }
    }

    fn fits(&self, r: usize, c: usize) -> bool {
        r == 0 || c == 0 || (r - 1) * self.rs + (c - 1) * self.cs < self.data.len()
    }
}

/// `dst (m x n, row-major) = a (m x k) @ b (k x n)`.
fn matmul(dst: &mut [f32], m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) {
    assert!(dst.len() >= m * n, "tape: matmul output too small");
    gemm_into(dst.as_mut_ptr(), m, n, k, a, b);
}

/// `a (m x k) @ b (k x n)` into a new row-major vector (written once, never zeroed first).
fn matmul_new(m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) -> Vec<f32> {
    let mut v = Vec::with_capacity(m * n);
    gemm_into(v.as_mut_ptr(), m, n, k, a, b);
    set_len_written(&mut v, m * n);
    v
}

/// `*dst (m x n, row-major, room for m * n values) = a @ b`; every value is written.
// The unsafe calls: gemm takes raw strided pointers (operand bounds are checked first).
#[allow(unsafe_code)]
fn gemm_into(dst: *mut f32, m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) {
    assert!(a.fits(m, k) && b.fits(k, n), "tape: matmul operand out of bounds");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        // SAFETY: the caller provides room for m * n values.
        unsafe { std::ptr::write_bytes(dst, 0, m * n) };
        return;
    }
    // SAFETY: every index gemm reads is inside the operand slices (checked above), it writes the
    // m * n values of dst (room guaranteed by the callers) and, with read_dst false, reads none.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            n as isize,
            false,
            a.data.as_ptr(),
            a.cs as isize,
            a.rs as isize,
            b.data.as_ptr(),
            b.cs as isize,
            b.rs as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            parallelism(),
        )
    }
}

/// `v.set_len(n)` after [`gemm_into`] wrote all `n` values into its spare capacity.
#[allow(unsafe_code)]
fn set_len_written(v: &mut Vec<f32>, n: usize) {
    assert!(v.capacity() >= n);
    // SAFETY: gemm_into initialised the first n values (capacity checked).
    unsafe { v.set_len(n) };
}

/// Conv weight `(O, C, k, k)` as `(O, k * k * C)` in patch-column order `(dy, dx, c)`.
fn conv_weight_rows(w: &[f32], o: usize, c: usize, k: usize, dst: &mut [f32]) {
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

/// `e^x` for `x <= 0` in plain f32 arithmetic, so loops over it vectorise (libm's `expf` is one
/// scalar call per element, a tenth of an ICM update with ELU encoders). `x = n ln 2 + r` with
/// `|r| <= ln 2 / 2`, Cephes' degree-6 polynomial for `e^r`, and `2^n` built in the exponent bits;
/// within 2e-7 relative of `exp` (tested). Inputs below -87 give `e^-87`, far under f32 ELU's
/// resolution of `e^x - 1`.
#[inline(always)]
fn exp_nonpos(x: f32) -> f32 {
    let x = x.max(-87.0);
    // Round to nearest with the 1.5 * 2^23 trick: `f32::round` is a libm call without SSE4.1.
    const SHIFT: f32 = 12_582_912.0;
    let t = x * std::f32::consts::LOG2_E + SHIFT;
    let n = t - SHIFT;
    let r = x - n * 0.693_359_4 - n * -2.121_944_4e-4;
    let mut p = 1.987_569_1e-4f32;
    p = p * r + 1.398_2e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 0.5;
    let e = p * r * r + r + 1.0;
    // n sits in the low mantissa bits of t (its ulp is 1): 2^n without a float-to-int cast,
    // which would keep the loop scalar.
    let n_bits = t.to_bits().wrapping_sub(SHIFT.to_bits());
    e * f32::from_bits(n_bits.wrapping_add(127) << 23)
}

/// `y <- act(y + bias)` row by row.
fn bias_act(y: &mut [f32], bias: &[f32], act: Act) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F (checked just above).
        #[allow(unsafe_code)]
        return unsafe { bias_act_avx512(y, bias, act) };
    }
    bias_act_plain(y, bias, act)
}

/// [`bias_act_plain`] compiled 16 lanes wide (the build targets baseline x86-64, i.e. SSE2's 4):
/// ELU's exp makes this loop as costly as a small conv's GEMM.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn bias_act_avx512(y: &mut [f32], bias: &[f32], act: Act) {
    bias_act_plain(y, bias, act)
}

#[inline(always)]
fn bias_act_plain(y: &mut [f32], bias: &[f32], act: Act) {
    for row in y.chunks_exact_mut(bias.len()) {
        match act {
            Act::Relu => row.iter_mut().zip(bias).for_each(|(v, b)| *v = (*v + b).max(0.0)),
            // exp(x) - 1 as candle computes it (the exp branch-free, so the loop vectorises).
            Act::Elu => row.iter_mut().zip(bias).for_each(|(v, b)| {
                let x = *v + b;
                let e = exp_nonpos(x.min(0.0)) - 1.0;
                *v = if x < 0.0 { e } else { x };
            }),
            Act::Identity => row.iter_mut().zip(bias).for_each(|(v, b)| *v += b),
        }
    }
}

/// `g *= act'(y)` (the derivative taken from the output `y`), returning the column sums of the
/// result (the bias gradient) from the same pass.
fn act_backward(g: &mut [f32], y: &[f32], act: Act, cols: usize) -> Vec<f32> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F (checked just above).
        #[allow(unsafe_code)]
        return unsafe { act_backward_avx512(g, y, act, cols) };
    }
    act_backward_plain(g, y, act, cols)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn act_backward_avx512(g: &mut [f32], y: &[f32], act: Act, cols: usize) -> Vec<f32> {
    act_backward_plain(g, y, act, cols)
}

#[inline(always)]
fn act_backward_plain(g: &mut [f32], y: &[f32], act: Act, cols: usize) -> Vec<f32> {
    let mut db = vec![0f32; cols];
    for (gr, yr) in g.chunks_exact_mut(cols).zip(y.chunks_exact(cols)) {
        for ((g, &y), d) in gr.iter_mut().zip(yr).zip(db.iter_mut()) {
            *g = match act {
                Act::Relu if y <= 0.0 => 0.0,
                Act::Elu if y < 0.0 => *g * (y + 1.0),
                _ => *g,
            };
            *d += *g;
        }
    }
    db
}

/// Bias-free im2col rows of `x` (NHWC, `batch` images) into `dst` (every value written).
fn gather_patches(g: &Geometry, batch: usize, x: &[f32], dst: &mut [f32]) {
    g.gather(batch, g.k * g.k * g.c, x, dst);
}

/// Scatter-add patch-row gradients back onto the NHWC input gradient `dst` (cleared first).
fn scatter_patches(g: &Geometry, batch: usize, cols: &[f32], dst: &mut [f32]) {
    g.scatter_add(batch, g.k * g.k * g.c, cols, dst);
}

/// What one layer keeps for the backward pass.
struct Saved {
    /// The layer's input rows when they are not the previous output (patches, or the network input).
    rows: Option<Vec<f32>>,
    /// Post-activation output (`None` for the last layer: it lives in the output Var).
    out: Option<Vec<f32>>,
    /// Conv weight in patch-row order.
    wrows: Option<Vec<f32>>,
}

/// Forward pass of `layers` over `batch` inputs `x`; returns the output `(batch, O_last)` values
/// and, when `keep`, everything the backward pass needs.
fn forward(layers: &[Layer], pool: &Pool, x: &Tensor, batch: usize, keep: bool) -> Result<(Vec<f32>, Vec<Saved>)> {
    let mut saved: Vec<Saved> = Vec::with_capacity(layers.len());
    // The current activation: the network input (borrowed) or the previous layer's output.
    let mut cur: Option<Vec<f32>> = None;
    let last = layers.len() - 1;
    for (i, l) in layers.iter().enumerate() {
        let (o, k) = (l.out(), l.k());
        // A conv's input rows are the patches of the current activation; a dense layer's are
        // the activation itself.
        let (r, mut rows_buf, wrows) = match l.geo {
            Some(g) => {
                let r = batch * g.ho * g.wo;
                let mut p = pool.take(r * k);
                match &cur {
                    Some(v) => gather_patches(&g, batch, v, &mut p),
                    None => with_f32(x, |v| gather_patches(&g, batch, v, &mut p))?,
                }
                let mut wr = pool.take(o * k);
                with_f32(&l.weight, |w| conv_weight_rows(w, o, g.c, g.k, &mut wr))?;
                (r, Some(p), Some(wr))
            }
            None => (batch, None, None),
        };
        // The last layer's output becomes the caller's tensor: a plain allocation, not pooled.
        let mut y = if i == last { Vec::with_capacity(r * o) } else { pool.take(r * o) };
        let gemm = |a: &[f32], y: &mut Vec<f32>| -> Result<()> {
            // Into the vector's spare capacity (the pooled ones are already long enough).
            let dst = y.as_mut_ptr();
            match &wrows {
                Some(wr) => gemm_into(dst, r, o, k, Mat::rows(a, k), Mat::t(wr, k)),
                None => with_f32(&l.weight, |w| gemm_into(dst, r, o, k, Mat::rows(a, k), Mat::t(w, k)))?,
            }
            if y.len() < r * o {
                set_len_written(y, r * o);
            }
            Ok(())
        };
        match (&rows_buf, &cur) {
            (Some(p), _) => gemm(p, &mut y)?,
            (None, Some(v)) => gemm(v, &mut y)?,
            (None, None) => with_f32(x, |v| gemm(v, &mut y))??,
        }
        with_f32(&l.bias, |b| bias_act(&mut y, b, l.act))?;
        // The previous activation is this layer's input: keep it (dense) or recycle it.
        let prev = cur.replace(y);
        if keep {
            if let Some(s) = saved.last_mut() {
                s.out = prev;
            } else if l.geo.is_none() {
                // A dense first layer reads the network input: copy it, the caller may drop x.
                let mut v = pool.take(batch * k);
                with_f32(x, |xs| v.copy_from_slice(&xs[..batch * k]))?;
                rows_buf = Some(v);
            }
            saved.push(Saved { rows: rows_buf, out: None, wrows });
        } else {
            prev.into_iter().chain(rows_buf).chain(wrows).for_each(|b| pool.put(b));
        }
    }
    Ok((cur.unwrap_or_default(), saved))
}

/// Check `x` against the first layer and return the batch size.
fn batch_of(layers: &[Layer], x: &Tensor) -> Result<usize> {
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
fn floats_per_row(layers: &[Layer]) -> usize {
    let per = |l: &Layer| match l.geo {
        Some(g) => g.ho * g.wo * l.k().max(l.out()),
        None => l.k().max(l.out()),
    };
    layers.iter().map(per).max().unwrap_or(1).max(1)
}

/// Inference buffers stay under this many f32 values (64 MiB): big frames go in chunks.
const INFER_FLOATS: usize = 16 << 20;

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

/// The tape of a plain chain of layers.
struct ChainTape {
    layers: Vec<Layer>,
    saved: Vec<Saved>,
    out: Tensor,
    batch: usize,
    pool: Arc<Pool>,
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
    fn backward(self, grads: &mut GradStore) -> Result<()> {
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
            // This layer's input rows: its own (patches / network input) or the previous output.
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
/// `need_dx`, returns the gradient of the layer's input. `rows` are the layer's input rows
/// (patches for a conv), `wrows` a conv's weight in patch-row order.
fn layer_backward(
    l: &Layer,
    g: &[f32],
    db: Vec<f32>,
    rows: &[f32],
    wrows: Option<&[f32]>,
    batch: usize,
    need_dx: bool,
    pool: &Pool,
    grads: &mut GradStore,
) -> Result<Option<Vec<f32>>> {
    let (o, k) = (l.out(), l.k());
    let r = g.len() / o.max(1);
    let dw = matmul_new(o, k, r, Mat::t(g, o), Mat::rows(rows, k));
    let dx = if need_dx {
        let mut dp = pool.take(r * k);
        match wrows {
            Some(wr) => matmul(&mut dp, r, k, o, Mat::rows(g, o), Mat::rows(wr, k)),
            None => with_f32(&l.weight, |w| matmul(&mut dp, r, k, o, Mat::rows(g, o), Mat::rows(w, k)))?,
        }
        Some(match l.geo {
            Some(geo) => {
                let mut dx = pool.take(batch * geo.h * geo.w * geo.c);
                scatter_patches(&geo, batch, &dp, &mut dx);
                pool.put(dp);
                dx
            }
            None => dp,
        })
    } else {
        None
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

/// Backward through candle's graph from `loss`, then through each tape.
pub fn backward(loss: &Tensor, tapes: impl IntoIterator<Item = Tape>) -> Result<GradStore> {
    let mut grads = loss.backward()?;
    for t in tapes {
        t.backward(&mut grads)?;
    }
    Ok(grads)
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
            worst = worst.max(((super::exp_nonpos(x) as f64) - want).abs() / want);
        }
        assert!(worst < 2e-7, "worst relative error {worst:e}");
        assert_eq!(super::exp_nonpos(0.0), 1.0);
        assert!(super::exp_nonpos(-1000.0) > 0.0 && super::exp_nonpos(f32::NEG_INFINITY) > 0.0);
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
        let per = super::floats_per_row(layers);
        let batch = super::INFER_FLOATS / per + 3;
        assert!(batch > super::INFER_FLOATS / per, "the batch must need two chunks");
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
