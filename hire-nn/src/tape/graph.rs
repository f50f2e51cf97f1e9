//! The tape for networks that are not a plain chain (IMPALA: residual blocks and max pooling):
//! a list of nodes evaluated in order, differentiated in reverse, with the same layer kernels as
//! the chain ([`super::chain::Layer`], one GEMM and one fused bias + activation pass each).
//!
//! ```text
//! Relu:    y = max(x, 0)                  dx += dy * 1[y > 0]
//! Add:     y = a + b                      da += dy, db += dy
//! MaxPool: y = max of a 3x3 window, s2    dx[argmax] += dy   (padding 1 never wins: -inf)
//! ```

use std::sync::Arc;

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var, bail};

use super::chain::{INFER_FLOATS, Layer, conv_weight_rows, dense_forward, floats_per_row, layer_backward};
use super::conv::conv_forward;
use super::gemm::act_backward;
use super::pool::{Pool, with_f32};

/// One node; `src`, `a`, `b` index earlier nodes (node 0 is the input).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Node {
    Input,
    /// `layers[layer]` applied to node `src`.
    Layer {
        layer: usize,
        src: usize,
    },
    Relu {
        src: usize,
    },
    Add {
        a: usize,
        b: usize,
    },
    /// 3x3 max pooling, stride 2, padding 1, of an NHWC `h x w x c` node.
    MaxPool {
        src: usize,
        h: usize,
        w: usize,
        c: usize,
    },
}

/// A network as nodes; the last node is the output.
#[derive(Debug, Clone)]
pub(crate) struct Graph {
    pub layers: Vec<Layer>,
    pub nodes: Vec<Node>,
    /// f32 values per sample of each node.
    pub sizes: Vec<usize>,
}

fn pooled(n: usize) -> usize {
    n.div_ceil(2)
}

impl Graph {
    /// A graph over inputs of `input` values per sample.
    pub fn new(input: usize) -> Self {
        Self { layers: Vec::new(), nodes: vec![Node::Input], sizes: vec![input] }
    }

    fn push(&mut self, node: Node, size: usize) -> usize {
        self.nodes.push(node);
        self.sizes.push(size);
        self.nodes.len() - 1
    }

    /// Apply `layer` to node `src`.
    pub fn layer(&mut self, layer: Layer, src: usize) -> usize {
        let size = match layer.geo {
            Some(g) => g.ho * g.wo * layer.out(),
            None => layer.out(),
        };
        self.layers.push(layer);
        self.push(Node::Layer { layer: self.layers.len() - 1, src }, size)
    }

    pub fn relu(&mut self, src: usize) -> usize {
        self.push(Node::Relu { src }, self.sizes[src])
    }

    pub fn add(&mut self, a: usize, b: usize) -> usize {
        self.push(Node::Add { a, b }, self.sizes[a])
    }

    pub fn max_pool(&mut self, src: usize, h: usize, w: usize, c: usize) -> usize {
        self.push(Node::MaxPool { src, h, w, c }, pooled(h) * pooled(w) * c)
    }
}

/// What the forward pass keeps: every node's value, the weight rows of conv layers, and the
/// pooling winners.
struct Saved {
    values: Vec<Option<Vec<f32>>>,
    wrows: Vec<Option<Vec<f32>>>,
    argmax: Vec<Option<Vec<u32>>>,
}

/// 3x3 / stride 2 / padding 1 max pooling of `batch` NHWC images; the winners' input indices go
/// to `arg` when a backward will need them (first of equal values).
///
/// The window's taps are visited in row-major order and each channel keeps the first maximum,
/// as [`max_pool_reference`] does; the channel loop is branch-free so that it runs in SIMD lanes
/// (a scalar loop would be a tenth of a Procgen update). A large batch is done in two halves of
/// images ([`hire_nn::par::join`](crate::par::join)), which write disjoint outputs.
fn max_pool(x: &[f32], batch: usize, h: usize, w: usize, c: usize, y: &mut [f32], arg: Option<&mut [u32]>) {
    max_pool_from(x, 0, batch, h, w, c, y, arg);
}

/// [`max_pool`] of images whose first value is input index `base` (the winners are input indices
/// of the whole batch).
fn max_pool_from(
    x: &[f32],
    base: usize,
    batch: usize,
    h: usize,
    w: usize,
    c: usize,
    y: &mut [f32],
    mut arg: Option<&mut [u32]>,
) {
    let (ho, wo) = (pooled(h), pooled(w));
    if batch >= 2 && y.len() >= crate::par::PAR_MIN {
        let b1 = batch / 2;
        let (x1, x2) = x.split_at(b1 * h * w * c);
        let (y1, y2) = y.split_at_mut(b1 * ho * wo * c);
        let (a1, a2) = match arg {
            Some(a) => {
                let (a1, a2) = a.split_at_mut(b1 * ho * wo * c);
                (Some(a1), Some(a2))
            }
            None => (None, None),
        };
        crate::par::join(
            || max_pool_from(x1, base, b1, h, w, c, y1, a1),
            || max_pool_from(x2, base + x1.len(), batch - b1, h, w, c, y2, a2),
        );
        return;
    }
    for b in 0..batch {
        for oy in 0..ho {
            for ox in 0..wo {
                let o = ((b * ho + oy) * wo + ox) * c;
                let yo = &mut y[o..o + c];
                yo.fill(f32::NEG_INFINITY);
                let mut ao = arg.as_deref_mut().map(|a| &mut a[o..o + c]);
                for iy in (2 * oy).saturating_sub(1)..(2 * oy + 2).min(h) {
                    for ix in (2 * ox).saturating_sub(1)..(2 * ox + 2).min(w) {
                        let i = ((b * h + iy) * w + ix) * c;
                        let xi = &x[i..i + c];
                        match ao.as_deref_mut() {
                            Some(ao) => {
                                for (ch, ((yv, av), &v)) in yo.iter_mut().zip(ao.iter_mut()).zip(xi).enumerate() {
                                    // A NaN wins and propagates, as in candle's maximum. The
                                    // choice is a bit mask, not a branch, so the loop runs in
                                    // SIMD lanes.
                                    let m = 0u32.wrapping_sub(u32::from((v > *yv) | v.is_nan()));
                                    *yv = f32::from_bits((v.to_bits() & m) | (yv.to_bits() & !m));
                                    *av = (((base + i + ch) as u32) & m) | (*av & !m);
                                }
                            }
                            None => {
                                for (yv, &v) in yo.iter_mut().zip(xi) {
                                    let m = 0u32.wrapping_sub(u32::from((v > *yv) | v.is_nan()));
                                    *yv = f32::from_bits((v.to_bits() & m) | (yv.to_bits() & !m));
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The clear version of [`max_pool`] (the test oracle): one branch per value.
#[cfg(test)]
fn max_pool_reference(x: &[f32], batch: usize, h: usize, w: usize, c: usize, y: &mut [f32], arg: &mut [u32]) {
    let (ho, wo) = (pooled(h), pooled(w));
    for b in 0..batch {
        for oy in 0..ho {
            for ox in 0..wo {
                let o = ((b * ho + oy) * wo + ox) * c;
                y[o..o + c].fill(f32::NEG_INFINITY);
                for iy in (2 * oy).saturating_sub(1)..(2 * oy + 2).min(h) {
                    for ix in (2 * ox).saturating_sub(1)..(2 * ox + 2).min(w) {
                        let i = ((b * h + iy) * w + ix) * c;
                        for ch in 0..c {
                            let v = x[i + ch];
                            if v > y[o + ch] || v.is_nan() {
                                y[o + ch] = v;
                                arg[o + ch] = (i + ch) as u32;
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Add `g` into `slot` (taking it when the slot is empty).
fn add_into(pool: &Pool, slot: &mut Option<Vec<f32>>, g: Vec<f32>) {
    match slot {
        Some(s) => {
            s.iter_mut().zip(&g).for_each(|(a, b)| *a += b);
            pool.put(g);
        }
        None => *slot = Some(g),
    }
}

fn forward(graph: &Graph, pool: &Pool, x: &Tensor, batch: usize, keep: bool) -> Result<(Vec<f32>, Saved)> {
    let n = graph.nodes.len();
    let mut saved = Saved { values: vec![None; n], wrows: vec![None; n], argmax: vec![None; n] };
    let mut xv = pool.take(batch * graph.sizes[0]);
    with_f32(x, |v| xv.copy_from_slice(&v[..batch * graph.sizes[0]]))?;
    saved.values[0] = Some(xv);
    // Without a backward pass a value is recycled after its last reader.
    let mut last_use = vec![0usize; n];
    for (i, node) in graph.nodes.iter().enumerate() {
        match *node {
            Node::Layer { src, .. } | Node::Relu { src } | Node::MaxPool { src, .. } => last_use[src] = i,
            Node::Add { a, b } => (last_use[a], last_use[b]) = (i, i),
            Node::Input => {}
        }
    }
    for (i, node) in graph.nodes.iter().enumerate().skip(1) {
        let size = batch * graph.sizes[i];
        let out_is_last = i == n - 1;
        let mut y = if out_is_last { Vec::with_capacity(size) } else { pool.take(size) };
        let val = |j: usize| -> Result<&[f32]> {
            match &saved.values[j] {
                Some(v) => Ok(v),
                None => bail!("tape graph: node {j} used after release"),
            }
        };
        match *node {
            Node::Input => unreachable!("only node 0 is the input"),
            Node::Layer { layer, src } => {
                let l = &graph.layers[layer];
                let (o, k) = (l.out(), l.k());
                let input = val(src)?;
                match l.geo {
                    Some(g) => {
                        // Block by block (`conv`); the backward gathers again from the input.
                        let mut wr = pool.take(o * k);
                        with_f32(&l.weight, |w| conv_weight_rows(w, o, g.c, g.k, &mut wr))?;
                        y.resize(size, 0.0);
                        with_f32(&l.bias, |b| conv_forward(&g, batch, input, &wr, b, l.act, &mut y))?;
                        saved.wrows[i] = Some(wr);
                    }
                    None => dense_forward(l, input, batch, &mut y)?,
                }
            }
            Node::Relu { src } => {
                y.clear();
                y.extend(val(src)?.iter().map(|v| v.max(0.0)));
            }
            Node::Add { a, b } => {
                y.clear();
                y.extend(val(a)?.iter().zip(val(b)?).map(|(a, b)| a + b));
            }
            Node::MaxPool { src, h, w, c } => {
                y.resize(size, 0.0);
                if keep {
                    let mut arg = vec![0u32; size];
                    max_pool(val(src)?, batch, h, w, c, &mut y, Some(&mut arg));
                    saved.argmax[i] = Some(arg);
                } else {
                    max_pool(val(src)?, batch, h, w, c, &mut y, None);
                }
            }
        }
        saved.values[i] = Some(y);
        if !keep {
            // Release what no later node reads.
            for j in 0..i {
                if last_use[j] == i {
                    saved.values[j].take().into_iter().for_each(|v| pool.put(v));
                }
            }
            saved.wrows[i].take().into_iter().for_each(|v| pool.put(v));
        }
    }
    let out = saved.values[n - 1].take().unwrap_or_default();
    Ok((out, saved))
}

fn batch_of(graph: &Graph, x: &Tensor) -> Result<usize> {
    let dims = x.dims();
    let per: usize = dims.iter().skip(1).product();
    if dims.is_empty() || per != graph.sizes[0] {
        bail!("tape graph: input {dims:?} does not have {} values per row", graph.sizes[0]);
    }
    Ok(dims[0])
}

fn out_size(graph: &Graph) -> usize {
    graph.sizes[graph.sizes.len() - 1]
}

/// Inference through the graph (no backward pass kept), in chunks that bound the buffers.
pub(crate) fn infer(graph: &Graph, pool: &Arc<Pool>, x: &Tensor) -> Result<Tensor> {
    let batch = batch_of(graph, x)?;
    // Node values and the layers' patch buffers, whichever is largest.
    let per_row = graph.sizes.iter().copied().max().unwrap_or(1).max(floats_per_row(&graph.layers));
    let chunk = (INFER_FLOATS / per_row).max(1);
    let o = out_size(graph);
    let mut out = Vec::with_capacity(batch * o);
    for start in (0..batch).step_by(chunk) {
        let n = chunk.min(batch - start);
        let (y, s) = forward(graph, pool, &x.narrow(0, start, n)?.contiguous()?, n, false)?;
        out.extend_from_slice(&y);
        recycle(pool, s);
    }
    Tensor::from_vec(out, (batch, o), x.device())
}

fn recycle(pool: &Pool, s: Saved) {
    for v in s.values.into_iter().chain(s.wrows).flatten() {
        pool.put(v);
    }
}

/// Training forward: the output as a fresh [`Var`] and the tape for its backward pass.
pub(crate) fn forward_tape(graph: &Graph, pool: &Arc<Pool>, x: &Tensor) -> Result<(Tensor, GraphTape)> {
    let batch = batch_of(graph, x)?;
    let (y, saved) = forward(graph, pool, x, batch, true)?;
    let out = Var::from_vec(y, (batch, out_size(graph)), x.device())?.into_inner();
    Ok((out.clone(), GraphTape { graph: graph.clone(), saved, out, batch, pool: pool.clone() }))
}

/// The saved forward pass of a [`Graph`].
pub(crate) struct GraphTape {
    graph: Graph,
    saved: Saved,
    out: Tensor,
    batch: usize,
    pool: Arc<Pool>,
}

impl GraphTape {
    pub fn backward(mut self, grads: &mut GradStore) -> Result<()> {
        let Some(gout) = grads.remove(&self.out) else {
            recycle(&self.pool, self.saved);
            return Ok(());
        };
        let (graph, pool, batch) = (&self.graph, &*self.pool, self.batch);
        let n = graph.nodes.len();
        let mut g_of: Vec<Option<Vec<f32>>> = vec![None; n];
        let mut g = pool.take(batch * out_size(graph));
        with_f32(&gout.contiguous()?, |v| g.copy_from_slice(v))?;
        g_of[n - 1] = Some(g);
        // The output's value lives in the Var; put a copy where the loop expects it.
        let mut yv = pool.take(batch * out_size(graph));
        with_f32(&self.out, |v| yv.copy_from_slice(v))?;
        self.saved.values[n - 1] = Some(yv);
        for i in (1..n).rev() {
            let Some(mut g) = g_of[i].take() else { continue };
            let value = |j: usize| -> Result<&[f32]> {
                match &self.saved.values[j] {
                    Some(v) => Ok(v),
                    None => bail!("tape graph: value of node {j} missing"),
                }
            };
            match graph.nodes[i] {
                Node::Input => {}
                Node::Layer { layer, src } => {
                    let l = &graph.layers[layer];
                    let db = act_backward(&mut g, value(i)?, l.act, l.out());
                    let wrows = self.saved.wrows[i].as_deref();
                    if let Some(dx) = layer_backward(l, &g, db, value(src)?, wrows, batch, src > 0, pool, grads)? {
                        add_into(pool, &mut g_of[src], dx);
                    }
                    pool.put(g);
                }
                Node::Relu { src } => {
                    g.iter_mut().zip(value(i)?).for_each(|(g, &y)| {
                        if y <= 0.0 {
                            *g = 0.0
                        }
                    });
                    if src > 0 {
                        add_into(pool, &mut g_of[src], g);
                    }
                }
                Node::Add { a, b } => {
                    if a > 0 {
                        let mut ga = pool.take(g.len());
                        ga.copy_from_slice(&g);
                        add_into(pool, &mut g_of[a], ga);
                    }
                    if b > 0 {
                        add_into(pool, &mut g_of[b], g);
                    }
                }
                Node::MaxPool { src, .. } => {
                    if src > 0 {
                        let mut dx = pool.take(batch * graph.sizes[src]);
                        dx.fill(0.0);
                        let Some(arg) = &self.saved.argmax[i] else { bail!("tape graph: pooling winners missing") };
                        for (&a, &v) in arg.iter().zip(&g) {
                            dx[a as usize] += v;
                        }
                        add_into(pool, &mut g_of[src], dx);
                    }
                    pool.put(g);
                }
            }
        }
        g_of.into_iter().flatten().for_each(|v| pool.put(v));
        recycle(pool, self.saved);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_pool_equals_the_branchy_reference_with_ties_nan_and_infinities() {
        let mut state = 0x9e37_79b9_u32;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state
        };
        // The last case is large enough to be done in halves; it runs on two workers too.
        let two = crate::par::Workers::new(2).unwrap();
        for (batch, h, w, c, on_two) in [
            (1, 1, 1, 1, false),
            (2, 5, 4, 3, false),
            (3, 8, 8, 16, false),
            (2, 7, 9, 32, false),
            (1, 16, 16, 17, false),
            (5, 63, 64, 16, false),
            (5, 63, 64, 16, true),
        ] {
            // Few distinct values, so that windows hold ties; some NaN and -inf.
            let x: Vec<f32> = (0..batch * h * w * c)
                .map(|_| match next() % 16 {
                    0 => f32::NAN,
                    1 => f32::NEG_INFINITY,
                    r => (r % 5) as f32 - 2.0,
                })
                .collect();
            let n = batch * pooled(h) * pooled(w) * c;
            let (mut y_ref, mut arg_ref) = (vec![0f32; n], vec![u32::MAX; n]);
            max_pool_reference(&x, batch, h, w, c, &mut y_ref, &mut arg_ref);
            let run = |f: &mut (dyn FnMut() + Send)| if on_two { two.run(f) } else { f() };
            let (mut y, mut arg) = (vec![0f32; n], vec![u32::MAX; n]);
            run(&mut || max_pool(&x, batch, h, w, c, &mut y, Some(&mut arg)));
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&y), bits(&y_ref), "{batch} x {h} x {w} x {c}");
            assert_eq!(arg, arg_ref, "{batch} x {h} x {w} x {c}");
            let mut y_only = vec![0f32; n];
            run(&mut || max_pool(&x, batch, h, w, c, &mut y_only, None));
            assert_eq!(bits(&y_only), bits(&y_ref), "{batch} x {h} x {w} x {c}, no winners");
            assert!(y_ref.iter().any(|v| v.is_nan()) || n < 8, "the case holds a NaN window");
        }
    }
}
