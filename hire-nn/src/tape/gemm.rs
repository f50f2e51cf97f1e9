//! The tape's raw kernels, and with them every `unsafe` of the tape: GEMM through the `gemm`
//! crate's raw strided pointers (operand bounds checked first), writing into a vector's spare
//! capacity, and the AVX-512 entry points of the activation loops of [`super::activations`]
//! (taken only after runtime detection). The one exception: the callers of [`set_len_written`]
//! (here, `chain.rs` and `graph.rs`) vouch for its precondition, each in a local `unsafe` block.

use super::activations::{Act, act_backward_plain, bias_act_plain};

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

/// `*dst (m x n, row-major, room for m * n values) = a @ b`; every value is written.
// The unsafe calls: gemm takes raw strided pointers (operand bounds are checked first).
#[allow(unsafe_code)]
pub(super) fn gemm_into(dst: *mut f32, m: usize, n: usize, k: usize, a: Mat<'_>, b: Mat<'_>) {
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
    bias_act_plain(y, bias, act)
}

/// [`bias_act_plain`] compiled 16 lanes wide (the build targets baseline x86-64, i.e. SSE2's 4):
/// ELU's exp makes this loop as costly as a small conv's GEMM.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn bias_act_avx512(y: &mut [f32], bias: &[f32], act: Act) {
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
    act_backward_plain(g, y, act, cols)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn act_backward_avx512(g: &mut [f32], y: &[f32], act: Act, cols: usize) -> Vec<f32> {
    act_backward_plain(g, y, act, cols)
}
