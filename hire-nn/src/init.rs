//! Seeded weight initialisation (candle's CPU RNG cannot be seeded, so weights come from ours).
//!
//! All functions return row-major `Vec<f32>` for a weight viewed as `rows x cols`, where
//! `rows = out_features` and `cols = in_features` (for convs `cols = in_channels * kh * kw`, as
//! torch flattens a conv weight for `orthogonal_`).

use rand::{Rng, RngCore};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// How a layer's weight is initialised. Biases are zero for `Orthogonal`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Init {
    /// Orthogonal with the given gain (torch's `orthogonal_`), bias 0.
    Orthogonal { gain: f64 },
    /// The rewards library's "default": weight and bias `U(-1/sqrt(d), 1/sqrt(d))` with
    /// `d = weight.size(1)`, i.e. in_features, and for convs in_channels (not `in * k * k`: a
    /// faithful quirk that gives convs larger weights than torch's real default).
    Default,
    /// PyTorch's actual default for Linear/Conv (Kaiming-uniform with a = sqrt 5): weight and bias
    /// `U(-1/sqrt(fan_in), 1/sqrt(fan_in))`, `fan_in = in * kh * kw`.
    Torch,
}

/// The name of an [`Init`] in configs (the reward modules' `weight_init`), with its gain a field
/// of its own (`init_gain`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum InitKind {
    #[default]
    Orthogonal,
    Default,
    Torch,
}

impl InitKind {
    /// The [`Init`] of this kind (`gain` is used by `orthogonal` only).
    pub fn with_gain(self, gain: f64) -> Init {
        match self {
            InitKind::Orthogonal => Init::Orthogonal { gain },
            InitKind::Default => Init::Default,
            InitKind::Torch => Init::Torch,
        }
    }
}

impl Init {
    /// Orthogonal with gain sqrt 2 (ReLU layers).
    pub fn relu() -> Self {
        Init::Orthogonal { gain: std::f64::consts::SQRT_2 }
    }
}

/// `rows x cols` values from `U(-bound, bound)`.
pub fn uniform(rows: usize, cols: usize, bound: f64, rng: &mut (impl RngCore + ?Sized)) -> Vec<f32> {
    (0..rows * cols).map(|_| rng.random_range(-bound..=bound) as f32).collect()
}

/// The rewards library's "default" init for a weight whose `size(1)` is `d`.
pub fn default_uniform(rows: usize, cols: usize, d: usize, rng: &mut (impl RngCore + ?Sized)) -> Vec<f32> {
    uniform(rows, cols, 1.0 / (d.max(1) as f64).sqrt(), rng)
}

/// A `rows x cols` (semi-)orthogonal matrix times `gain`, as torch's `nn.init.orthogonal_`:
/// QR of a standard-normal matrix (transposed when it is wide), with the sign of each column
/// fixed by `diag(R)` so the result is uniformly distributed (Haar).
///
/// For `rows <= cols` the rows are orthonormal (`W W^T = gain^2 I`); otherwise the columns are.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut (impl RngCore + ?Sized)) -> Vec<f32> {
    if rows == 0 || cols == 0 {
        return Vec::new();
    }
    // Work on the tall orientation m x n (m >= n), as torch does.
    let (m, n) = if rows < cols { (cols, rows) } else { (rows, cols) };
    let a: Vec<f64> = (0..m * n).map(|_| rng.sample::<f64, _>(StandardNormal)).collect();
    let q = householder_q(m, n, a);
    let mut out = vec![0f32; rows * cols];
    for i in 0..m {
        for j in 0..n {
            let v = (gain * q[i * n + j]) as f32;
            if rows < cols {
                out[j * cols + i] = v; // transpose back
            } else {
                out[i * cols + j] = v;
            }
        }
    }
    out
}

/// Reduced Q (m x n, row-major) of the Householder QR of `a` (m x n row-major, m >= n), with
/// column `j` multiplied by `sign(R_jj)`.
///
/// Works on columns stored contiguously (column-major), so every inner loop is a contiguous dot
/// product or axpy, and reflects eight columns at a time ([`reflect_all`]): a 1024 x 512 matrix
/// (the MiniGrid encoder's Linear) takes about 0.1 s.
fn householder_q(m: usize, n: usize, a: Vec<f64>) -> Vec<f64> {
    let mut cols: Vec<Vec<f64>> = (0..n).map(|j| (0..m).map(|i| a[i * n + j]).collect()).collect();
    let mut vs: Vec<Vec<f64>> = Vec::with_capacity(n);
    let mut diag = vec![0f64; n];
    for k in 0..n {
        let (v, unit) = householder_vector(&cols[k][k..]);
        if unit {
            // A[k.., j] -= 2 v (v . A[k.., j]) for the remaining columns.
            reflect_all(&mut cols[k..], k, &v);
        }
        diag[k] = cols[k][k];
        vs.push(v);
    }
    // Q = H_0 ... H_{n-1} I[:, :n], applied from the last reflector, column by column. When
    // H_k is applied, the columns j < k are still e_j, zero in the rows k.. it touches: their
    // dot product is exactly zero and `reflect` would leave them as they are, so they are skipped.
    let mut q: Vec<Vec<f64>> = (0..n).map(|j| (0..m).map(|i| f64::from(u8::from(i == j))).collect()).collect();
    for k in (0..n).rev() {
        reflect_all(&mut q[k..], k, &vs[k]);
    }
    signed_row_major(&q, &diag, m, n)
}

/// The Householder vector of `x` (rows `k..` of column `k`): `v = x - alpha e_0`, scaled to unit
/// length, and whether it could be (a zero `v` reflects nothing).
fn householder_vector(x: &[f64]) -> (Vec<f64>, bool) {
    let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
    // alpha = -sign(x0) ||x|| avoids cancellation in v0 = x0 - alpha.
    let alpha = if x[0] >= 0.0 { -norm } else { norm };
    let mut v = x.to_vec();
    v[0] -= alpha;
    let vnorm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let unit = vnorm > 0.0;
    if unit {
        v.iter_mut().for_each(|x| *x /= vnorm);
    }
    (v, unit)
}

/// The columns `q` (each of `m` rows) as an `m x n` row-major matrix, column `j` multiplied by
/// `sign(R_jj)` (`diag[j]`).
fn signed_row_major(q: &[Vec<f64>], diag: &[f64], m: usize, n: usize) -> Vec<f64> {
    let mut out = vec![0f64; m * n];
    for (j, col) in q.iter().enumerate() {
        let sign = if diag[j] < 0.0 { -1.0 } else { 1.0 };
        for (i, &x) in col.iter().enumerate() {
            out[i * n + j] = sign * x;
        }
    }
    out
}

/// [`reflect`] of rows `k..` of every column, [`GROUP`] columns at a time. Each column's dot
/// product adds its terms in `reflect`'s order, so the bits are the same; interleaving the
/// group's dot products lets the additions overlap instead of each waiting for the one before
/// (one column at a time, the loop is latency-bound and would be most of a run's start-up).
fn reflect_all(cols: &mut [Vec<f64>], k: usize, v: &[f64]) {
    let len = v.len();
    let mut groups = cols.chunks_exact_mut(GROUP);
    for g in &mut groups {
        let mut it = g.iter_mut();
        let xs: [&mut [f64]; GROUP] = std::array::from_fn(|_| &mut it.next().expect("a full group")[k..k + len]);
        let mut dot = [0f64; GROUP];
        for (i, &vi) in v.iter().enumerate() {
            for (d, x) in dot.iter_mut().zip(&xs) {
                *d += x[i] * vi;
            }
        }
        for (x, dot) in xs.into_iter().zip(dot) {
            if dot != 0.0 {
                x.iter_mut().zip(v).for_each(|(a, b)| *a -= 2.0 * b * dot);
            }
        }
    }
    for col in groups.into_remainder() {
        reflect(&mut col[k..], v);
    }
}

/// Columns per group in [`reflect_all`]: enough independent additions in flight to hide their
/// latency.
const GROUP: usize = 8;

/// `x -= 2 v (v . x)` (a Householder reflection with unit `v`).
fn reflect(x: &mut [f64], v: &[f64]) {
    let dot: f64 = x.iter().zip(v).map(|(a, b)| a * b).sum();
    if dot != 0.0 {
        x.iter_mut().zip(v).for_each(|(a, b)| *a -= 2.0 * b * dot);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    /// max |(W W^T or W^T W) - gain^2 I| over the small dimension.
    fn orthogonality_error(w: &[f32], rows: usize, cols: usize, gain: f64) -> f64 {
        let small = rows.min(cols);
        let mut worst = 0f64;
        for a in 0..small {
            for b in 0..small {
                let dot: f64 = if rows <= cols {
                    (0..cols).map(|k| w[a * cols + k] as f64 * w[b * cols + k] as f64).sum()
                } else {
                    (0..rows).map(|k| w[k * cols + a] as f64 * w[k * cols + b] as f64).sum()
                };
                let want = if a == b { gain * gain } else { 0.0 };
                worst = worst.max((dot - want).abs());
            }
        }
        worst
    }

    /// The plain QR, the oracle of `reflect_all`'s grouping and of the columns it skips: every
    /// reflection through `reflect`, one column at a time, every column of Q.
    fn householder_q_one_column_at_a_time(m: usize, n: usize, a: Vec<f64>) -> Vec<f64> {
        let mut cols: Vec<Vec<f64>> = (0..n).map(|j| (0..m).map(|i| a[i * n + j]).collect()).collect();
        let mut vs = Vec::new();
        let mut diag = vec![0f64; n];
        for k in 0..n {
            let (v, unit) = householder_vector(&cols[k][k..]);
            if unit {
                for col in cols[k..].iter_mut() {
                    reflect(&mut col[k..], &v);
                }
            }
            diag[k] = cols[k][k];
            vs.push(v);
        }
        let mut q: Vec<Vec<f64>> = (0..n).map(|j| (0..m).map(|i| f64::from(u8::from(i == j))).collect()).collect();
        for k in (0..n).rev() {
            for col in q.iter_mut() {
                reflect(&mut col[k..], &vs[k]);
            }
        }
        signed_row_major(&q, &diag, m, n)
    }

    #[test]
    fn grouped_reflections_give_the_bits_of_one_column_at_a_time() {
        let mut rng = StdRng::seed_from_u64(7);
        // Column counts around the groups of eight; a zero column and a repeated one.
        for (m, n) in [(1, 1), (5, 3), (9, 7), (17, 8), (20, 9), (64, 17), (130, 64), (40, 40)] {
            let mut a: Vec<f64> = (0..m * n).map(|_| rng.sample::<f64, _>(StandardNormal)).collect();
            if n >= 3 {
                (0..m).for_each(|i| a[i * n + 1] = 0.0);
                (0..m).for_each(|i| a[i * n + 2] = a[i * n]);
            }
            let (fast, clear) = (householder_q(m, n, a.clone()), householder_q_one_column_at_a_time(m, n, a));
            assert!(fast.iter().zip(&clear).all(|(x, y)| x.to_bits() == y.to_bits()), "{m} x {n}");
        }
    }

    #[test]
    fn orthogonal_is_orthogonal_for_wide_tall_and_square() {
        let mut rng = StdRng::seed_from_u64(7);
        for &(r, c, g) in &[(8, 8, 1.0), (4, 16, std::f64::consts::SQRT_2), (64, 12, 0.01), (1, 5, 1.0), (7, 1, 2.0)] {
            let w = orthogonal(r, c, g, &mut rng);
            assert_eq!(w.len(), r * c);
            let err = orthogonality_error(&w, r, c, g);
            assert!(err < 1e-5 * g.max(1.0), "{r}x{c} gain {g}: error {err}");
        }
    }

    #[test]
    fn orthogonal_is_seeded_and_not_trivial() {
        let a = orthogonal(6, 6, 1.0, &mut StdRng::seed_from_u64(1));
        let b = orthogonal(6, 6, 1.0, &mut StdRng::seed_from_u64(1));
        let c = orthogonal(6, 6, 1.0, &mut StdRng::seed_from_u64(2));
        assert_eq!(a, b);
        assert_ne!(a, c);
        // Not the identity (the sign fix must not collapse Q to I).
        let off: f32 = (0..6).map(|i| (a[i * 6 + i] - 1.0).abs()).sum();
        assert!(off > 0.1);
    }

    #[test]
    fn large_wide_orthogonal_has_orthonormal_rows() {
        let w = orthogonal(512, 3136, 1.0, &mut StdRng::seed_from_u64(9));
        // Spot-check a few row pairs.
        for (a, b) in [(0, 0), (0, 1), (100, 511), (511, 511)] {
            let dot: f64 = (0..3136).map(|k| w[a * 3136 + k] as f64 * w[b * 3136 + k] as f64).sum();
            assert!((dot - f64::from(u8::from(a == b))).abs() < 1e-5, "{a},{b}: {dot}");
        }
    }

    #[test]
    fn uniform_default_respects_its_bound() {
        let w = default_uniform(10, 16, 16, &mut StdRng::seed_from_u64(3));
        assert!(w.iter().all(|x| x.abs() <= 0.25));
        assert!(w.iter().any(|x| x.abs() > 0.2));
    }
}
