//! Convolutions as im2col + GEMM, done in blocks of output rows that stay in the L2 cache.
//!
//! ```text
//! forward:      for each block B of output rows:   P_B = im2col_B(x);  y_B = act(P_B W^T + b)
//! input grad:   for each block B:                  dP_B = G_B W;       dx += col2im_B(dP_B)
//! ```
//!
//! Why: a frame's patch matrix is `k * k` times its input. Written whole and then multiplied, the
//! patches of a 64-frame IMPALA micro-batch (37 MB at 32 x 32 x 16) make the GEMM wait on memory:
//! 30 GFLOP/s against 85 for a block of a few hundred rows on the AVX2 machines of the speed
//! notes. Block by block, the GEMM reads what the gather has just written, and the bias and
//! activation run on outputs still in cache. Training still writes the whole patch matrix (the
//! weight gradient `G^T P` reads it); inference writes none, only a block of scratch.
//!
//! Blocking changes no bit. Each output value is one dot product in the same order however many
//! rows the GEMM call has, as long as every block takes gemm's general kernels, as the whole
//! product does: gemm switches to other kernels (another order of additions) for products of at
//! most 16 x 16 values, and for depths above 512 at most 64 x 64, which no block of at least
//! [`MIN_BLOCK`] rows is. The col2im sums add the same terms in the same order (rows in order,
//! block after block). The tests compare both passes with the one-shot versions bit for bit.

use std::ops::Range;

use super::activations::Act;
use super::gemm::{Mat, bias_act, matmul_block};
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
/// With `patches` (room for every patch row) the patches are kept there for the backward pass.
///
/// A large batch goes in two halves of images ([`crate::par::join`]), each block by block.
#[allow(clippy::too_many_arguments)]
pub(super) fn conv_forward(
    g: &Geometry,
    batch: usize,
    x: &[f32],
    wr: &[f32],
    bias: &[f32],
    act: Act,
    patches: Option<&mut [f32]>,
    y: &mut [f32],
) {
    let (k, o, per) = (g.k * g.k * g.c, bias.len(), g.ho * g.wo);
    if let Some(b1) = halves(g, batch, k) {
        let (x1, x2) = x.split_at(b1 * g.h * g.w * g.c);
        let (y1, y2) = y.split_at_mut(b1 * per * o);
        let (p1, p2) = match patches {
            Some(p) => {
                let (a, b) = p.split_at_mut(b1 * per * k);
                (Some(a), Some(b))
            }
            None => (None, None),
        };
        let x2_images = batch - b1;
        crate::par::join(
            || conv_forward(g, b1, x1, wr, bias, act, p1, y1),
            || conv_forward(g, x2_images, x2, wr, bias, act, p2, y2),
        );
        return;
    }
    let rows = batch * per;
    let b = block_rows(k, o);
    let mut scratch = match patches {
        Some(_) => Vec::new(),
        None => vec![0f32; longest_block(rows, b) * k],
    };
    let mut patches = patches;
    for blk in blocks(rows, b) {
        let n = blk.len();
        let p: &mut [f32] = match patches.as_deref_mut() {
            Some(all) => &mut all[blk.start * k..blk.end * k],
            None => &mut scratch[..n * k],
        };
        g.gather_rows(blk.clone(), k, x, p);
        let out = &mut y[blk.start * o..blk.end * o];
        matmul_block(out, n, o, k, Mat::rows(p, k), Mat::t(wr, k));
        bias_act(out, bias, act);
    }
}

/// The input gradient of a convolution: `dx = col2im(G W)` for the output gradient `gy`
/// (`batch * Ho * Wo` rows of `O`) and the weight `wr` `(O, k * k * C)` in patch-row order; `dx`
/// (`batch` NHWC images) is overwritten. Halves of images and blocks as [`conv_forward`].
pub(super) fn conv_input_grad(g: &Geometry, batch: usize, gy: &[f32], wr: &[f32], o: usize, dx: &mut [f32]) {
    let (k, per) = (g.k * g.k * g.c, g.ho * g.wo);
    if let Some(b1) = halves(g, batch, k) {
        let (g1, g2) = gy.split_at(b1 * per * o);
        let (d1, d2) = dx.split_at_mut(b1 * g.h * g.w * g.c);
        let rest = batch - b1;
        crate::par::join(|| conv_input_grad(g, b1, g1, wr, o, d1), || conv_input_grad(g, rest, g2, wr, o, d2));
        return;
    }
    dx.fill(0.0);
    let rows = batch * per;
    let b = block_rows(k, o);
    let mut dp = vec![0f32; longest_block(rows, b) * k];
    for blk in blocks(rows, b) {
        let n = blk.len();
        matmul_block(&mut dp[..n * k], n, k, o, Mat::rows(&gy[blk.start * o..blk.end * o], o), Mat::rows(wr, k));
        g.scatter_rows(blk, k, &dp[..n * k], dx);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tape::gemm::matmul;

    fn values(len: usize, seed: u64) -> Vec<f32> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s % 20_001) as f32 / 10_000.0 - 1.0
            })
            .collect()
    }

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
    /// activation pass; one GEMM for `G W`, one scatter over every row.
    #[test]
    fn blocked_convolutions_equal_the_one_shot_passes_bit_for_bit() {
        let two = crate::par::Workers::new(2).unwrap();
        for (ci, &(g, o, batch)) in cases().iter().enumerate() {
            let (k, rows) = (g.k * g.k * g.c, batch * g.ho * g.wo);
            let x = values(batch * g.h * g.w * g.c, ci as u64 + 1);
            let wr = values(o * k, ci as u64 + 100);
            let bias = values(o, ci as u64 + 200);
            let gy = values(rows * o, ci as u64 + 300);
            let mut p_ref = vec![0f32; rows * k];
            g.gather(batch, k, &x, &mut p_ref);
            let mut y_ref = vec![0f32; rows * o];
            matmul(&mut y_ref, rows, o, k, Mat::rows(&p_ref, k), Mat::t(&wr, k));
            bias_act(&mut y_ref, &bias, Act::Relu);
            let mut dp = vec![0f32; rows * k];
            matmul(&mut dp, rows, k, o, Mat::rows(&gy, o), Mat::rows(&wr, k));
            let mut dx_ref = vec![0f32; x.len()];
            g.scatter_add(batch, k, &dp, &mut dx_ref);
            if ci == 1 {
                assert!(rows > 3 * block_rows(k, o) && rows % block_rows(k, o) != 0, "a case with a short tail");
            }
            for on_two in [false, true] {
                let (mut y, mut y_nokeep, mut p) =
                    (vec![f32::NAN; rows * o], vec![f32::NAN; rows * o], vec![f32::NAN; rows * k]);
                let mut dx = vec![f32::NAN; x.len()];
                let mut work = || {
                    conv_forward(&g, batch, &x, &wr, &bias, Act::Relu, Some(&mut p), &mut y);
                    conv_forward(&g, batch, &x, &wr, &bias, Act::Relu, None, &mut y_nokeep);
                    conv_input_grad(&g, batch, &gy, &wr, o, &mut dx);
                };
                if on_two {
                    two.run(work)
                } else {
                    work()
                }
                let what = format!("case {ci} ({g:?}, O {o}, batch {batch}), two workers: {on_two}");
                assert_eq!(bits(&p), bits(&p_ref), "patches, {what}");
                assert_eq!(bits(&y), bits(&y_ref), "outputs, {what}");
                assert_eq!(bits(&y_nokeep), bits(&y_ref), "outputs without patches kept, {what}");
                assert_eq!(bits(&dx), bits(&dx_ref), "input gradient, {what}");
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
