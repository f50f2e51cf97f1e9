//! The tape's raw kernels, and with them every `unsafe` of the tape: GEMM through the `gemm`
//! crate's raw strided pointers (operand bounds checked first), writing into a vector's spare
//! capacity, and the AVX-512 and AVX2 entry points of the activation loops of [`super::activations`]
//! (taken only after runtime detection). The one exception: the callers of [`set_len_written`]
//! (here, and `chain.rs`'s `dense_forward`) vouch for its precondition, each in a local `unsafe`
//! block.

use std::sync::atomic::{AtomicU64, Ordering};

use super::activations::{Act, act_backward_plain, bias_act_plain};

/// Floating-point operations (`2 m n k` a product) of every tape matrix product so far, in all
/// threads: a profiling counter, one relaxed add per product (a product is microseconds or more).
static FLOPS: AtomicU64 = AtomicU64::new(0);

/// See [`FLOPS`].
pub(super) fn flops() -> u64 {
    FLOPS.load(Ordering::Relaxed)
}

fn parallelism() -> gemm::Parallelism {
    match candle_core::utils::get_num_threads() {
        0 | 1 => gemm::Parallelism::None,
        n => gemm::Parallelism::Rayon(n),
    }
}

/// A strided read-only matrix operand: element `(i, j)` is `data[i * rs + j * cs]`.
#[derive(Clone, Copy)]
pub(super) struct Mat<'a> {
    data: &'a [f32],
    rs: usize,
    cs: usize,
}

impl<'a> Mat<'a> {
    pub(super) fn rows(data: &'a [f32], cols: usize) -> Self {
        Self { data, rs: cols, cs: 1 }
    }

    /// The transpose of a row-major matrix with `cols` columns.
    pub(super) fn t(data: &'a [f32], cols: usize) -> Self {
        Self { data, rs: 1, cs: cols }
    }

    /// The same matrix from element offset `at` on (a block that starts at a later row or column).
    fn skip(self, at: usize) -> Self {
        Self { data: &self.data[at.min(self.data.len())..], ..self }
    }

    fn fits(&self, r: usize, c: usize) -> bool {
        r == 0 || c == 0 || (r - 1) * self.rs + (c - 1) * self.cs < self.data.len()
    }
}

/// `dst (m x n, row-major) = a (m x k) @ b (k x n)`.
pub(super) fn matmul(dst: &mut [f32], m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) {
    assert!(dst.len() >= m * n, "tape: matmul output too small");
    gemm_into(dst.as_mut_ptr(), m, n, k, a, b);
}

/// `a (m x k) @ b (k x n)` into a new row-major vector (written once, never zeroed first).
pub(super) fn matmul_new(m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) -> Vec<f32> {
    let mut v = Vec::with_capacity(m * n);
    gemm_into(v.as_mut_ptr(), m, n, k, a, b);
    // SAFETY: gemm_into just wrote all m * n values into v's buffer (capacity m * n).
    #[allow(unsafe_code)]
    unsafe {
        set_len_written(&mut v, m * n)
    };
    v
}

/// `dst (m x n, row-major) = a (m x k) @ b (k x n)` as one GEMM call, never cut in halves: a
/// block of a blocked convolution ([`super::conv`]), which cuts its own work.
pub(super) fn matmul_block(dst: &mut [f32], m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) {
    assert!(dst.len() >= m * n, "tape: matmul output too small");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        dst[..m * n].fill(0.0);
        return;
    }
    Out(dst.as_mut_ptr()).gemm(n, m, n, k, a, b);
}

/// `dst (m x n, row-major) += a (m x k) @ b (k x n)` as one GEMM call, never cut: a block's
/// share of a sum over blocks (a convolution's weight gradient, [`super::conv`]).
pub(super) fn matmul_block_add(dst: &mut [f32], m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) {
    assert!(dst.len() >= m * n, "tape: matmul output too small");
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    Out(dst.as_mut_ptr()).gemm_add(n, m, n, k, a, b, true);
}

/// GEMMs of at least this many multiply-adds are cut in two halves (`par::join`): about 0.1 ms
/// of work, well above what handing half to another worker costs.
const SPLIT_MACS: usize = 1 << 22;

/// `*dst (m x n, row-major, room for m * n values) = a @ b`; every value is written.
///
/// A large product is computed as two halves, cut along the longer of `m` and `n` at a multiple
/// of 16 rows or columns (whole kernel tiles), which an idle worker may take ([`crate::par`]).
/// The cut depends on the shape only, never on the thread count.
pub(super) fn gemm_into(dst: *mut f32, m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) {
    assert!(a.fits(m, k) && b.fits(k, n), "tape: matmul operand out of bounds");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        // SAFETY: the caller provides room for m * n values.
        #[allow(unsafe_code)]
        unsafe {
            std::ptr::write_bytes(dst, 0, m * n)
        };
        return;
    }
    let out = Out(dst);
    match split_at(m, n, k) {
        None => out.gemm(n, m, n, k, a, b),
        Some(Cut::Rows(h)) => crate::par::join(
            || out.gemm(n, h, n, k, a, b),
            || out.offset(h * n).gemm(n, m - h, n, k, a.skip(h * a.rs), b),
        ),
        Some(Cut::Cols(h)) => {
            crate::par::join(|| out.gemm(n, m, h, k, a, b), || out.offset(h).gemm(n, m, n - h, k, a, b.skip(h * b.cs)))
        }
    }
}

enum Cut {
    Rows(usize),
    Cols(usize),
}

/// Where a GEMM of this shape is cut in two, if it is large enough.
fn split_at(m: usize, n: usize, k: usize) -> Option<Cut> {
    if m.saturating_mul(n).saturating_mul(k) < SPLIT_MACS || m.max(n) < 64 {
        return None;
    }
    let half = |d: usize| d.div_ceil(32) * 16;
    Some(if m >= n { Cut::Rows(half(m)) } else { Cut::Cols(half(n)) })
}

/// The output of a GEMM: a raw row-major pointer that the two halves of a cut product share
/// (each writes its own rows or columns).
#[derive(Clone, Copy)]
struct Out(*mut f32);

// SAFETY: the halves of a cut GEMM write disjoint elements of one output, and the caller of
// `gemm_into` keeps that output alive and unaliased until both halves have returned (`join`
// returns only then).
#[allow(unsafe_code)]
unsafe impl Send for Out {}
#[allow(unsafe_code)]
unsafe impl Sync for Out {}

impl Out {
    fn offset(self, elems: usize) -> Out {
        Out(self.0.wrapping_add(elems))
    }

    /// `m x n` block of the output (row stride `rs`) `= a (m x k) @ b (k x n)`.
    fn gemm(self, rs: usize, m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) {
        self.gemm_add(rs, m, n, k, a, b, false)
    }

    /// As [`gemm`](Self::gemm), adding the product to what the block holds when `add`.
    // The unsafe call: gemm takes raw strided pointers (operand bounds are checked first).
    #[allow(unsafe_code)]
    fn gemm_add(self, rs: usize, m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>, add: bool) {
        FLOPS.fetch_add(2 * (m * n * k) as u64, Ordering::Relaxed);
        assert!(a.fits(m, k) && b.fits(k, n), "tape: matmul operand out of bounds");
        // SAFETY: every index gemm reads is inside the operand slices (checked above); it writes
        // the m x n block at self.0 with row stride rs, inside the caller's output (`gemm_into`
        // cuts its m x n output, for which the caller provides room, into such blocks) and reads
        // it only with read_dst (`add`: the caller's initialised block).
        unsafe {
            gemm::gemm(
                m,
                n,
                k,
                self.0,
                1,
                rs as isize,
                add,
                a.data.as_ptr(),
                a.cs as isize,
                a.rs as isize,
                b.data.as_ptr(),
                b.cs as isize,
                b.rs as isize,
                if add { 1.0 } else { 0.0 },
                1.0,
                false,
                false,
                false,
                parallelism(),
            )
        }
    }
}

/// `v.set_len(n)` after [`gemm_into`] wrote all `n` values into its spare capacity.
///
/// # Panics
/// If `v`'s capacity is less than `n`.
///
/// # Safety
/// The first `n` values of `v`'s buffer must be initialised: already in `v`, or written since
/// (by [`gemm_into`] into `v.as_mut_ptr()` with room for, and an output of, at least `n` values).
#[allow(unsafe_code)]
pub(super) unsafe fn set_len_written(v: &mut Vec<f32>, n: usize) {
    assert!(v.capacity() >= n);
    // SAFETY: the caller vouches that the first n values are initialised; the capacity is checked.
    unsafe { v.set_len(n) };
}

/// `y <- act(y + bias)` row by row.
pub(super) fn bias_act(y: &mut [f32], bias: &[f32], act: Act) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F (checked just above).
        #[allow(unsafe_code)]
        return unsafe { bias_act_avx512(y, bias, act) };
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        #[allow(unsafe_code)]
        return unsafe { bias_act_avx2(y, bias, act) };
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

/// [`bias_act_plain`] 8 lanes wide, for machines with AVX2 but not AVX-512. The same IEEE
/// operations per element at any width (Rust never fuses a multiply and an add), so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn bias_act_avx2(y: &mut [f32], bias: &[f32], act: Act) {
    bias_act_plain(y, bias, act)
}

/// `g *= act'(y)` (the derivative taken from the output `y`), returning the column sums of the
/// result (the bias gradient) from the same pass.
pub(super) fn act_backward(g: &mut [f32], y: &[f32], act: Act, cols: usize) -> Vec<f32> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F (checked just above).
        #[allow(unsafe_code)]
        return unsafe { act_backward_avx512(g, y, act, cols) };
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        #[allow(unsafe_code)]
        return unsafe { act_backward_avx2(g, y, act, cols) };
    }
    act_backward_plain(g, y, act, cols)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn act_backward_avx512(g: &mut [f32], y: &[f32], act: Act, cols: usize) -> Vec<f32> {
    act_backward_plain(g, y, act, cols)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn act_backward_avx2(g: &mut [f32], y: &[f32], act: Act, cols: usize) -> Vec<f32> {
    act_backward_plain(g, y, act, cols)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// `len` test values in [-1, 1] from a xorshift stream (shared with `conv`'s tests).
    pub(in crate::tape) fn values(len: usize, seed: u32) -> Vec<f32> {
        let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                (s % 2001) as f32 / 1000.0 - 1.0
            })
            .collect()
    }

    /// `a @ b` by the definition, in f64.
    fn naive(m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) -> Vec<f64> {
        let mut out = vec![0f64; m * n];
        for i in 0..m {
            for j in 0..n {
                out[i * n + j] =
                    (0..k).map(|p| a.data[i * a.rs + p * a.cs] as f64 * b.data[p * b.rs + j * b.cs] as f64).sum();
            }
        }
        out
    }

    /// The shapes of the MiniGrid encoder's Linear layer (forward, dW, dX at minibatch 128) and of
    /// a rollout's forward at 32 envs: each cut product against one uncut GEMM call and the
    /// f64 definition, run on a pool of two workers and on the caller.
    #[test]
    fn cut_gemms_match_one_gemm_call_and_the_definition() {
        let pool = crate::par::Workers::new(2).unwrap();
        let shapes = [
            (128, 512, 1024, false),
            (512, 1024, 128, true),
            (128, 1024, 512, false),
            (32, 512, 1024, false),
            (100, 72, 700, true),
        ];
        for (si, &(m, n, k, a_t)) in shapes.iter().enumerate() {
            assert!(split_at(m, n, k).is_some(), "{m}x{n}x{k} is cut");
            let (av, bv) = (values(m * k, si as u32), values(k * n, 99 + si as u32));
            let a = if a_t { Mat::t(&av, m) } else { Mat::rows(&av, k) };
            let b = Mat::t(&bv, k);
            let mut whole = vec![0f32; m * n];
            Out(whole.as_mut_ptr()).gemm(n, m, n, k, a, b);
            let mut here = vec![0f32; m * n];
            matmul(&mut here, m, n, k, a, b);
            let mut pooled = vec![0f32; m * n];
            pool.run(|| matmul(&mut pooled, m, n, k, a, b));
            assert_eq!(here, pooled, "{m}x{n}x{k}: the same bits on one thread and on two");
            let exact = naive(m, n, k, a, b);
            for (i, (&c, &w)) in here.iter().zip(&whole).enumerate() {
                assert!((c as f64 - exact[i]).abs() < 1e-3, "{m}x{n}x{k} [{i}]: {c} vs {}", exact[i]);
                assert!((c - w).abs() <= 1e-4 * (1.0 + w.abs()), "{m}x{n}x{k} [{i}]: cut {c} vs whole {w}");
            }
        }
    }
}
