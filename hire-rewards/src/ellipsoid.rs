//! E3B's per-env elliptical episodic memory: `b(s) = f(s)^T C^{-1} f(s)`, `C = sum f f^T + lambda I`.
//!
//! The library walks every env and step in Python with a Sherman-Morrison rank-1 update per step.
//! Here one rollout of an env is handled as a block, which is the same arithmetic regrouped
//! (Woodbury): for the `T` embeddings `H` of an episode segment and the inverse `P` before it,
//! `A = H P`, `G = A H^T` and the Cholesky factor `L` of `M = I + G` give every sequential bonus
//! at once, `b_t = L_tt^2 - 1` (the Schur complement of the first `t` rows), and the inverse after
//! the segment is `P - A^T M^{-1} A`. Both products are batched matrix products over all envs, so
//! the `T * N` sequential `L x L` mat-vecs become two GEMMs. [`sherman_morrison_step`] keeps the
//! plain sequential update as the test oracle.
//!
//! Episode boundaries (a deviation from RLeXplore, README faithfulness table): the ellipsoid is
//! reset to `I / lambda` *before* scoring the first state of a new episode (the library scores it
//! against the previous episode's ellipsoid).

use std::path::Path;

use candle_core::{CpuStorage, Device, InplaceOp2, Layout, Tensor};
use hire_core::Result;
use hire_nn::HireResultExt;

use crate::common::{Memory, load_tensors, save_tensors, take_tensor, to_env_major, to_vec};

/// Per-env inverse covariances `P_i` (`N x L x L`), persistent across rollouts.
#[derive(Debug)]
pub struct Ellipsoids {
    pub lambda: f32,
    pub envs: usize,
    pub dim: usize,
    /// `(N, L, L)` inverse covariances.
    pub p: Tensor,
}

impl Ellipsoids {
    pub fn new(envs: usize, dim: usize, lambda: f32, dev: &Device) -> Result<Self> {
        let p = Self::identity(envs, dim, lambda, dev)?;
        Ok(Self { lambda, envs, dim, p })
    }

    fn identity(envs: usize, dim: usize, lambda: f32, dev: &Device) -> Result<Tensor> {
        let eye = Tensor::eye(dim, candle_core::DType::F32, dev).hire()?;
        (eye / lambda as f64).and_then(|e| e.unsqueeze(0)).and_then(|e| e.repeat((envs, 1, 1))).hire()
    }

    /// Bonuses of one rollout, step-major `T x N`, updating the ellipsoids.
    ///
    /// `h` holds `T * N * L` step-major embeddings; `episode_start[t * N + i]` marks the first
    /// state of an episode.
    pub fn score(&mut self, h: &[f32], episode_start: &[bool], steps: usize) -> Result<Vec<f32>> {
        let (n, l) = (self.envs, self.dim);
        if steps == 0 || n == 0 {
            return Ok(Vec::new());
        }
        let dev = self.p.device().clone();
        let he = Tensor::from_vec(to_env_major(h, steps, n, l), (n, steps, l), &dev).hire()?;
        let ht = he.t().hire()?;
        // A = H P (P symmetric), G = H P H^T against the carried ellipsoid, Gf = H H^T / lambda
        // against a fresh one.
        let a = he.matmul(&self.p).hire()?;
        let g = to_vec(&a.matmul(&ht).hire()?)?;
        let gf = to_vec(&he.matmul(&ht).hire()?)?;
        let inv_l = 1.0 / self.lambda as f64;

        let mut bonus = vec![0.0f32; steps * n];
        let mut w_pad = vec![0.0f32; n * steps * steps];
        let mut mask_carried = vec![0.0f32; n * steps];
        let mut mask_fresh = vec![0.0f32; n * steps];
        let mut reset_envs = Vec::new();
        for i in 0..n {
            let starts: Vec<usize> = (0..steps).filter(|&t| t > 0 && episode_start[t * n + i]).collect();
            let first_fresh = steps > 0 && episode_start[i];
            let mut bounds = vec![0];
            bounds.extend(&starts);
            bounds.push(steps);
            let gi = &g[i * steps * steps..(i + 1) * steps * steps];
            let gfi = &gf[i * steps * steps..(i + 1) * steps * steps];
            for s in 0..bounds.len() - 1 {
                let (lo, hi) = (bounds[s], bounds[s + 1]);
                let carried = s == 0 && !first_fresh;
                let m = hi - lo;
                // M = I + G restricted to the segment, in f64 (small: at most T x T).
                let mut mm = vec![0.0f64; m * m];
                for r in 0..m {
                    for c in 0..m {
                        let k = (lo + r) * steps + lo + c;
                        let v = if carried { gi[k] as f64 } else { gfi[k] as f64 * inv_l };
                        mm[r * m + c] = v + if r == c { 1.0 } else { 0.0 };
                    }
                }
                let chol = cholesky(&mm, m);
                for r in 0..m {
                    let d = chol[r * m + r];
                    bonus[(lo + r) * n + i] = (d * d - 1.0).max(0.0) as f32;
                }
                if hi == steps {
                    // Last segment: its M^{-1} and rows feed the ellipsoid carried to the next rollout.
                    let w = inverse_from_cholesky(&chol, m);
                    let wi = &mut w_pad[i * steps * steps..(i + 1) * steps * steps];
                    for r in 0..m {
                        for c in 0..m {
                            wi[(lo + r) * steps + lo + c] = w[r * m + c] as f32;
                        }
                    }
                    let mask = if carried { &mut mask_carried } else { &mut mask_fresh };
                    for t in lo..hi {
                        mask[i * steps + t] = if carried { 1.0 } else { inv_l as f32 };
                    }
                    if !carried {
                        reset_envs.push(i);
                    }
                }
            }
        }
        // X = rows of A (carried) or H / lambda (fresh) of each env's last segment.
        let mc = Tensor::from_vec(mask_carried, (n, steps, 1), &dev).hire()?;
        let mf = Tensor::from_vec(mask_fresh, (n, steps, 1), &dev).hire()?;
        let x = (a.broadcast_mul(&mc).hire()? + he.broadcast_mul(&mf).hire()?).hire()?;
        let w = Tensor::from_vec(w_pad, (n, steps, steps), &dev).hire()?;
        let delta = x.t().and_then(|xt| xt.matmul(&w.matmul(&x)?)).hire()?;
        // Envs whose last segment began a new episode restart from I / lambda (in place).
        if !reset_envs.is_empty() {
            let fresh = Self::identity(1, l, self.lambda, &dev)?;
            for &i in &reset_envs {
                self.p.slice_set(&fresh, 0, i).hire()?;
            }
        }
        // `P -= Delta` in place on CPU (P is an env-sized 32 MB tensor; a fresh one costs ~30 ms).
        let delta = delta.contiguous().hire()?;
        if self.p.device().is_cpu() && self.p.is_contiguous() && self.p.dims() == delta.dims() {
            self.p.inplace_op2(&delta, &SubAssign).hire()?;
        } else {
            self.p = (&self.p - delta).hire()?;
        }
        Ok(bonus)
    }
}

impl Memory for Ellipsoids {
    /// Write `ellipsoids.safetensors` under `dir`.
    fn save(&self, dir: &Path, _: &Device) -> Result<()> {
        save_tensors(&dir.join("ellipsoids.safetensors"), &[("inverse_covariance", &self.p)])
    }

    /// Restore what [`save`](Self::save) wrote (same shape only), on the ellipsoids' device.
    fn load(&mut self, dir: &Path, _: &Device) -> Result<()> {
        let mut t = load_tensors(&dir.join("ellipsoids.safetensors"), self.p.device())?;
        let p = take_tensor(&mut t, "inverse_covariance", &[self.envs, self.dim, self.dim])?;
        // Own the storage (the updates write in place).
        self.p = p.copy().hire()?;
        Ok(())
    }
}

/// `a -= b` for contiguous f32 CPU tensors of one shape.
struct SubAssign;

impl InplaceOp2 for SubAssign {
    fn name(&self) -> &'static str {
        "hire-sub-assign"
    }

    fn cpu_fwd(&self, s1: &mut CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> candle_core::Result<()> {
        let (Some((a0, a1)), Some((b0, b1))) = (l1.contiguous_offsets(), l2.contiguous_offsets()) else {
            candle_core::bail!("sub-assign: operands must be contiguous")
        };
        match (s1, s2) {
            (CpuStorage::F32(a), CpuStorage::F32(b)) if a1 - a0 == b1 - b0 => {
                a[a0..a1].iter_mut().zip(&b[b0..b1]).for_each(|(x, y)| *x -= y);
                Ok(())
            }
            _ => candle_core::bail!("sub-assign: f32 operands of one size only"),
        }
    }
}

/// Lower Cholesky factor of the SPD `m x m` matrix `a` (row-major). Pivots are floored at a tiny
/// positive value so rounding never yields NaN.
pub fn cholesky(a: &[f64], m: usize) -> Vec<f64> {
    let mut l = vec![0.0f64; m * m];
    for r in 0..m {
        for c in 0..=r {
            let mut s = a[r * m + c];
            for k in 0..c {
                s -= l[r * m + k] * l[c * m + k];
            }
            if r == c {
                l[r * m + r] = s.max(1e-12).sqrt();
            } else {
                l[r * m + c] = s / l[c * m + c];
            }
        }
    }
    l
}

/// `(L L^T)^{-1}` from a lower Cholesky factor.
pub fn inverse_from_cholesky(l: &[f64], m: usize) -> Vec<f64> {
    // Linv by forward substitution, then Linv^T Linv.
    let mut li = vec![0.0f64; m * m];
    for c in 0..m {
        li[c * m + c] = 1.0 / l[c * m + c];
        for r in c + 1..m {
            let mut s = 0.0;
            for k in c..r {
                s -= l[r * m + k] * li[k * m + c];
            }
            li[r * m + c] = s / l[r * m + r];
        }
    }
    let mut out = vec![0.0f64; m * m];
    for r in 0..m {
        for c in 0..=r {
            let s: f64 = (r.max(c)..m).map(|k| li[k * m + r] * li[k * m + c]).sum();
            out[r * m + c] = s;
            out[c * m + r] = s;
        }
    }
    out
}

/// The library's step, plainly: `u = P h`, `b = h^T u`, `P <- P - u u^T / (1 + b)`; returns `b`.
/// The oracle for [`Ellipsoids::score`].
pub fn sherman_morrison_step(p: &mut [f32], h: &[f32]) -> f32 {
    let l = h.len();
    let u: Vec<f32> = (0..l).map(|r| p[r * l..(r + 1) * l].iter().zip(h).map(|(a, b)| a * b).sum()).collect();
    let b: f32 = h.iter().zip(&u).map(|(a, b)| a * b).sum();
    let s = 1.0 / (1.0 + b);
    for r in 0..l {
        for c in 0..l {
            p[r * l + c] -= u[r] * u[c] * s;
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn randn(n: usize, seed: u64) -> Vec<f32> {
        let mut r = rand::rngs::StdRng::seed_from_u64(seed);
        (0..n).map(|_| r.random::<f32>() * 2.0 - 1.0).collect()
    }

    /// Direct inverse (Gauss-Jordan in f64).
    fn inverse(a: &[f64], m: usize) -> Vec<f64> {
        let mut x = a.to_vec();
        let mut inv: Vec<f64> = (0..m * m).map(|k| if k / m == k % m { 1.0 } else { 0.0 }).collect();
        for c in 0..m {
            let p = (c..m).max_by(|&i, &j| x[i * m + c].abs().total_cmp(&x[j * m + c].abs())).unwrap();
            for k in 0..m {
                x.swap(c * m + k, p * m + k);
                inv.swap(c * m + k, p * m + k);
            }
            let d = x[c * m + c];
            for k in 0..m {
                x[c * m + k] /= d;
                inv[c * m + k] /= d;
            }
            for r in 0..m {
                if r != c {
                    let f = x[r * m + c];
                    for k in 0..m {
                        x[r * m + k] -= f * x[c * m + k];
                        inv[r * m + k] -= f * inv[c * m + k];
                    }
                }
            }
        }
        inv
    }

    fn rel_err(a: &[f32], b: &[f64]) -> f64 {
        let num: f64 = a.iter().zip(b).map(|(x, y)| (*x as f64 - y).powi(2)).sum::<f64>().sqrt();
        let den: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
        num / den
    }

    #[test]
    fn block_update_equals_sequential_sherman_morrison_and_direct_inverse() {
        let (n, l, steps, lambda) = (3, 8, 6, 0.1f32);
        let mut ell = Ellipsoids::new(n, l, lambda, &Device::Cpu).unwrap();
        let mut plain: Vec<Vec<f32>> =
            (0..n).map(|_| (0..l * l).map(|k| if k / l == k % l { 1.0 / lambda } else { 0.0 }).collect()).collect();
        // Env 1 starts a new episode at t = 3 in the second rollout; env 2 at t = 0 of the first.
        let mut hist: Vec<Vec<Vec<f32>>> = vec![Vec::new(); n];
        for rollout in 0..2 {
            let h = randn(steps * n * l, 7 + rollout);
            let mut starts = vec![false; steps * n];
            if rollout == 0 {
                starts[2] = true;
            } else {
                starts[3 * n + 1] = true;
            }
            let fast = ell.score(&h, &starts, steps).unwrap();
            for t in 0..steps {
                for i in 0..n {
                    if starts[t * n + i] {
                        plain[i] = (0..l * l).map(|k| if k / l == k % l { 1.0 / lambda } else { 0.0 }).collect();
                        hist[i].clear();
                    }
                    let hv = &h[(t * n + i) * l..(t * n + i + 1) * l];
                    let b = sherman_morrison_step(&mut plain[i], hv);
                    hist[i].push(hv.to_vec());
                    let f = fast[t * n + i];
                    assert!((f - b).abs() <= 1e-4 * b.abs().max(1.0), "t {t} env {i}: {f} vs {b}");
                }
            }
        }
        let p = to_vec(&ell.p).unwrap();
        for i in 0..n {
            // C = sum f f^T + lambda I over the env's current episode.
            let mut c: Vec<f64> = (0..l * l).map(|k| if k / l == k % l { lambda as f64 } else { 0.0 }).collect();
            for f in &hist[i] {
                for r in 0..l {
                    for s in 0..l {
                        c[r * l + s] += f[r] as f64 * f[s] as f64;
                    }
                }
            }
            let direct = inverse(&c, l);
            let pi = &p[i * l * l..(i + 1) * l * l];
            assert!(rel_err(pi, &direct) < 1e-4, "env {i} fast: {}", rel_err(pi, &direct));
            assert!(rel_err(&plain[i], &direct) < 1e-4, "env {i} plain: {}", rel_err(&plain[i], &direct));
        }
    }

    #[test]
    fn bonus_resets_at_each_episode_start() {
        let (l, lambda) = (4, 0.1f32);
        let mut ell = Ellipsoids::new(1, l, lambda, &Device::Cpu).unwrap();
        // The same state over and over: the bonus falls, then returns to |h|^2 / lambda at a start.
        let h: Vec<f32> = [0.5, -0.25, 1.0, 0.0].repeat(5);
        let starts = [false, false, false, true, false];
        let b = ell.score(&h, &starts, 5).unwrap();
        let first = 1.3125 / lambda;
        assert!((b[0] - first).abs() < 1e-3 * first, "{b:?}");
        assert!(b[1] < b[0] && b[2] < b[1]);
        assert!((b[3] - first).abs() < 1e-3 * first, "{b:?}");
        // A new rollout continuing the episode keeps shrinking; a start at t = 0 resets.
        let b2 = ell.score(&h[..l], &[false], 1).unwrap();
        assert!(b2[0] < b[4]);
        let b3 = ell.score(&h[..l], &[true], 1).unwrap();
        assert!((b3[0] - first).abs() < 1e-3 * first);
    }

    #[test]
    fn zero_embeddings_and_single_step_are_finite() {
        let mut ell = Ellipsoids::new(2, 3, 0.1, &Device::Cpu).unwrap();
        let b = ell.score(&[0.0; 6], &[false, true], 1).unwrap();
        assert_eq!(b, vec![0.0, 0.0]);
        assert!(to_vec(&ell.p).unwrap().iter().all(|v| v.is_finite()));
        let b = ell.score(&[], &[], 0).unwrap();
        assert!(b.is_empty());
    }
}
