//! Convolutions as im2col + GEMM, done in blocks of output rows that stay in the L2 cache.
//!
//! ```text
//! forward:    for each block B of output rows:  P_B = im2col_B(x);  y_B = act(P_B W^T + b)
//! backward:   for each block B:                 P_B = im2col_B(x);  dW += G_B^T P_B;
//!                                               dP_B = G_B W;       dx += col2im_B(dP_B)
//! ```
//!
//! Why: a frame's patch matrix is `k * k` times its input. Written whole and then multiplied, the
//! patches of a 64-frame IMPALA micro-batch (37 MB at 32 x 32 x 16) make the GEMM wait on memory:
//! 30 GFLOP/s against 85 for a block of a few hundred rows on the AVX2 machines of the speed
//! notes. Block by block, the GEMM reads what the gather has just written, and the bias and
//! activation run on outputs still in cache. No pass writes the whole patch matrix: the backward
//! gathers each block again from the layer's input (`k * k` times smaller), which also keeps
//! training memory near that of the activations.
//!
//! The outputs and the input gradient are the bits of the one-shot passes. Each output value is one dot product in the same order however many
//! rows the GEMM call has, as long as every block takes gemm's general kernels, as the whole
//! product does: gemm switches to other kernels (another order of additions) for products of at
//! most 16 x 16 values, and for depths above 512 at most 64 x 64, which no block of at least
//! [`MIN_BLOCK`] rows is. The col2im sums add the same terms in the same order (rows in order,
//! block after block). The weight gradient is a sum over blocks, then over the two halves of a
//! large batch, in an order fixed by the shapes: it differs from one GEMM over all rows (which
//! blocks the sum its own way, by cache size) by rounding only, and is the same on any number of
//! workers. The tests compare all three with the one-shot versions.

use std::ops::Range;

use super::activations::Act;
use super::gemm::{Mat, bias_act, matmul_block, matmul_block_add};
use crate::im2col::Geometry;

/// About 256 KiB of f32 per block (its patches and its outputs): half the L2 of one core of the
/// machines in the speed notes (512 KiB), leaving room for the weights and gemm's packing.
const BLOCK_FLOATS: usize = 64 << 10;

/// No block is shorter than this (see the module docs: gemm's general kernels, whatever the
/// width and depth).
const MIN_BLOCK: usize = 128;

/// Output rows per block for patch rows of `k` values and `o` outputs (a multiple of 16).
fn block_rows(k: usize, o: usize) -> usize {
    (BLOCK_FLOATS / (k + o).max(1)).next_multiple_of(16).max(MIN_BLOCK)
}

/// `rows` cut into blocks of `b` rows, the last taking the rest (`b` to `2b - 1` rows), so no
/// block is shorter than `b` unless all of `rows` is.
fn blocks(rows: usize, b: usize) -> impl Iterator<Item = Range<usize>> {
    let n = (rows / b).max(1);
    (0..n).map(move |i| i * b..if i + 1 == n { rows } else { (i + 1) * b })
}

/// Images in the first half when `batch` images are worth cutting in two (as im2col's gather
/// cuts), and both halves have at least [`MIN_BLOCK`] rows: otherwise, a half of a few small images
/// would be a short block.
fn halves(g: &Geometry, batch: usize, k: usize) -> Option<usize> {
    g.halves(batch, k).filter(|&b1| b1 * g.ho * g.wo >= MIN_BLOCK)
}

/// The rows of the longest block of `rows`.
fn longest_block(rows: usize, b: usize) -> usize {
    blocks(rows, b).map(|r| r.len()).max().unwrap_or(0)
}

/// `y = act(P W^T + b)` for `batch` NHWC images `x`, with `P` the bias-free im2col rows of `x`
/// and `wr` the weight `(O, k * k * C)` in patch-row order; `y` has `batch * Ho * Wo * O` values.
///
/// A large batch goes in two halves of images ([`crate::par::join`]), each block by block.
pub(super) fn conv_forward(g: &Geometry, batch: usize, x: &[f32], wr: &[f32], bias: &[f32], act: Act, y: &mut [f32]) {
    let (k, o, per) = (g.k * g.k * g.c, bias.len(), g.ho * g.wo);
    if let Some(b1) = halves(g, batch, k) {
        let (x1, x2) = x.split_at(b1 * g.h * g.w * g.c);
        let (y1, y2) = y.split_at_mut(b1 * per * o);
        let rest = batch - b1;
        crate::par::join(
            || conv_forward(g, b1, x1, wr, bias, act, y1),
            || conv_forward(g, rest, x2, wr, bias, act, y2),
        );
        return;
    }
    let rows = batch * per;
    let b = block_rows(k, o);
    let mut p = vec![0f32; longest_block(rows, b) * k];
    for blk in blocks(rows, b) {
        let n = blk.len();
        g.gather_rows(blk.clone(), k, x, &mut p[..n * k]);
        let out = &mut y[blk.start * o..blk.end * o];
        matmul_block(out, n, o, k, Mat::rows(&p[..n * k], k), Mat::t(wr, k));
        bias_act(out, bias, act);
    }
}

/// The backward pass of a convolution from its input `x` (`batch` NHWC images), the gradient
/// `gy` of its output (`batch * Ho * Wo` rows of `O`, already through the activation) and its
/// weight `wr` `(O, k * k * C)` in patch-row order: returns the weight gradient `G^T P` in
/// patch-row order and, when `dx` is given, overwrites it with the input gradient `col2im(G W)`.
/// Halves of images and blocks as [`conv_forward`]; the halves' weight gradients are added.
pub(super) fn conv_backward(
    g: &Geometry,
    batch: usize,
    x: &[f32],
    gy: &[f32],
    wr: &[f32],
    o: usize,
    dx: Option<&mut [f32]>,
) -> Vec<f32> {
    let (k, per) = (g.k * g.k * g.c, g.ho * g.wo);
    if let Some(b1) = halves(g, batch, k) {
        let xs = b1 * g.h * g.w * g.c;
        let (x1, x2) = x.split_at(xs);
        let (g1, g2) = gy.split_at(b1 * per * o);
        let (d1, d2) = match dx {
            Some(d) => {
                let (a, b) = d.split_at_mut(xs);
                (Some(a), Some(b))
            }
            None => (None, None),
        };
        let rest = batch - b1;
        let (mut dw, mut dw2) = (Vec::new(), Vec::new());
        crate::par::join(
            || dw = conv_backward(g, b1, x1, g1, wr, o, d1),
            || dw2 = conv_backward(g, rest, x2, g2, wr, o, d2),
        );
        dw.iter_mut().zip(&dw2).for_each(|(a, b)| *a += b);
        return dw;
    }
    let mut dx = dx;
    if let Some(d) = dx.as_deref_mut() {
        d.fill(0.0);
    }
    let rows = batch * per;
    let b = block_rows(k, o);
    let longest = longest_block(rows, b);
    let mut dw = vec![0f32; o * k];
    let mut p = vec![0f32; longest * k];
    let mut dp = if dx.is_some() { vec![0f32; longest * k] } else { Vec::new() };
    for blk in blocks(rows, b) {
        let n = blk.len();
        let gb = &gy[blk.start * o..blk.end * o];
        g.gather_rows(blk.clone(), k, x, &mut p[..n * k]);
        // dW (O x K) += G_B^T (O x n) P_B (n x K).
        matmul_block_add(&mut dw, o, k, n, Mat::t(gb, o), Mat::rows(&p[..n * k], k));
        if let Some(d) = dx.as_deref_mut() {
            matmul_block(&mut dp[..n * k], n, k, o, Mat::rows(gb, o), Mat::rows(wr, k));
            g.scatter_rows(blk, k, &dp[..n * k], d);
        }
    }
    dw
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tape::gemm::matmul;
    use crate::tape::gemm::tests::values;

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|f| f.to_bits()).collect()
    }

    fn geo(h: usize, c: usize, k: usize, stride: usize, pad: usize) -> Geometry {
        let ho = (h + 2 * pad - k) / stride + 1;
        Geometry { h, w: h, c, k, stride, pad, ho, wo: ho }
    }

    /// The layers of the paper's networks (IMPALA on 64 x 64 x 3, Nature CNN on 84 x 84 x 4,
    /// the MiniGrid encoder on 7 x 7 x 3) with their output channels, at batch sizes that leave
    /// a short last block, fill many blocks, or are cut in image halves.
    fn cases() -> Vec<(Geometry, usize, usize)> {
        vec![
            (geo(64, 3, 3, 1, 1), 16, 5),
            (geo(32, 16, 3, 1, 1), 16, 3),
            (geo(32, 16, 3, 1, 1), 32, 2),
            (geo(16, 32, 3, 1, 1), 32, 7),
            (geo(8, 32, 3, 1, 1), 32, 9),
            (geo(84, 4, 8, 4, 0), 32, 3),
            (geo(20, 32, 4, 2, 0), 64, 6),
            // Depth 576 > 512: gemm cuts the depth in two, blocks must not change how.
            (geo(9, 64, 3, 1, 0), 64, 11),
            (geo(7, 3, 2, 1, 0), 16, 300),
            (geo(6, 16, 2, 1, 0), 32, 1),
        ]
    }

    /// The clear versions: the whole patch matrix, one GEMM call (cut as usual), one bias and
    /// activation pass; one GEMM for `G W`, one scatter over every row; one GEMM for `G^T P`.
    #[test]
    fn blocked_convolutions_equal_the_one_shot_passes() {
        let two = crate::par::Workers::new(2).unwrap();
        for (ci, &(g, o, batch)) in cases().iter().enumerate() {
            let (k, rows) = (g.k * g.k * g.c, batch * g.ho * g.wo);
            let x = values(batch * g.h * g.w * g.c, ci as u32 + 1);
            let wr = values(o * k, ci as u32 + 100);
            let bias = values(o, ci as u32 + 200);
            let gy = values(rows * o, ci as u32 + 300);
            let mut p = vec![0f32; rows * k];
            g.gather(batch, k, &x, &mut p);
            let mut y_ref = vec![0f32; rows * o];
            matmul(&mut y_ref, rows, o, k, Mat::rows(&p, k), Mat::t(&wr, k));
            bias_act(&mut y_ref, &bias, Act::Relu);
            let mut dp = vec![0f32; rows * k];
            matmul(&mut dp, rows, k, o, Mat::rows(&gy, o), Mat::rows(&wr, k));
            let mut dx_ref = vec![0f32; x.len()];
            g.scatter_add(batch, k, &dp, &mut dx_ref);
            let mut dw_ref = vec![0f32; o * k];
            matmul(&mut dw_ref, o, k, rows, Mat::t(&gy, o), Mat::rows(&p, k));
            // The weight gradient by the definition in f64, and the sum of its terms' sizes.
            let (mut exact, mut size) = (vec![0f64; o * k], vec![0f64; o * k]);
            for r in 0..rows {
                for (oi, &gv) in gy[r * o..(r + 1) * o].iter().enumerate() {
                    for (j, &pv) in p[r * k..(r + 1) * k].iter().enumerate() {
                        exact[oi * k + j] += gv as f64 * pv as f64;
                        size[oi * k + j] += (gv as f64 * pv as f64).abs();
                    }
                }
            }
            if ci == 1 {
                assert!(rows > 3 * block_rows(k, o) && rows % block_rows(k, o) != 0, "a case with a short tail");
            }
            let mut dw_one: Option<Vec<f32>> = None;
            for on_two in [false, true] {
                let (mut y, mut dx) = (vec![f32::NAN; rows * o], vec![f32::NAN; x.len()]);
                let mut dw = Vec::new();
                let mut dw_only = Vec::new();
                let mut work = || {
                    conv_forward(&g, batch, &x, &wr, &bias, Act::Relu, &mut y);
                    dw = conv_backward(&g, batch, &x, &gy, &wr, o, Some(&mut dx));
                    dw_only = conv_backward(&g, batch, &x, &gy, &wr, o, None);
                };
                if on_two {
                    two.run(work)
                } else {
                    work()
                }
                let what = format!("case {ci} ({g:?}, O {o}, batch {batch}), two workers: {on_two}");
                assert_eq!(bits(&y), bits(&y_ref), "outputs, {what}");
                assert_eq!(bits(&dx), bits(&dx_ref), "input gradient, {what}");
                assert_eq!(bits(&dw_only), bits(&dw), "weight gradient without the input's, {what}");
                for (i, (&b, &one)) in dw.iter().zip(&dw_ref).enumerate() {
                    let tol = 1e-5 * size[i] + 1e-6;
                    assert!((b as f64 - exact[i]).abs() <= tol, "dW[{i}] {b} vs exact {}, {what}", exact[i]);
                    assert!((one as f64 - exact[i]).abs() <= tol, "one-shot dW[{i}] {one} vs exact {}", exact[i]);
                }
                match &dw_one {
                    None => dw_one = Some(dw),
                    Some(d) => assert_eq!(bits(&dw), bits(d), "weight gradient on one worker and on two, {what}"),
                }
            }
        }
    }

    #[test]
    fn blocks_cover_the_rows_once_and_none_is_short() {
        for (rows, b) in [(0, 128), (5, 128), (128, 128), (255, 128), (256, 128), (1000, 128), (65_536, 400)] {
            let v: Vec<_> = blocks(rows, b).collect();
            assert_eq!(v.first().map_or(0, |r| r.start), 0);
            assert_eq!(v.last().map_or(0, |r| r.end), rows, "{rows} / {b}");
            assert!(v.windows(2).all(|w| w[0].end == w[1].start));
            assert!(v.iter().all(|r| r.len() >= b.min(rows) && r.len() < 2 * b), "{rows} / {b}: {v:?}");
        }
        assert!(block_rows(27, 16) >= MIN_BLOCK && block_rows(27, 16).is_multiple_of(16));
        assert_eq!(block_rows(4096, 64), MIN_BLOCK);
    }
}
