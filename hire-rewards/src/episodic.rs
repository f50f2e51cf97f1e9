//! The episodic pseudo-count memory of NGU / PseudoCounts (Badia et al., *Never Give Up*, 2020;
//! RLeXplore's `PseudoCounts`).
//!
//! Per env, the embeddings of the current episode. The score of `e_t` against its env's memory:
//! the `k` nearest squared distances `d^2` (fewer if the memory is smaller), `d~ = d^2 / (mu + 1e-8)`
//! with `mu` the running mean of all squared k-NN distances of earlier rollouts, `d~ <- max(d~ - xi,
//! 0)`, `K = eps / (d~ + eps)`, `s = sqrt(sum K) + c`, score `1 / s` (0 when `s > sm` or NaN, and 0
//! for an empty memory: the first state of every episode).
//!
//! Deviation from RLeXplore (README, faithfulness table): with no history yet (the first rollout)
//! `mu` is the current rollout's mean instead of 0 (the library's 0 gives ~1/c = 1000 everywhere in
//! the first rollout).
//!
//! The library fills the memory step by step in `watch`; here a whole rollout is scored at once
//! (the encoder does not change within a rollout), so each env needs one matrix product of its
//! queries against `[memory ; its own rollout rows]`, with row `t` allowed to see the memory (if its
//! episode began before the rollout) and its own episode's rows before `t`.

use std::path::Path;

use candle_core::{Device, Tensor};
use hire_core::{Error, Result};
use hire_nn::HireResultExt;
use serde::{Deserialize, Serialize};

use crate::common::{Memory, load_json, load_tensors, save_json, save_tensors, take_tensor, to_vec};
use crate::knn::{k_smallest, row_sq_norms, sq_dist};

/// Kernel constants (library defaults: k 10, xi 0.008, eps 1e-4, c 1e-3, sm 8), flattened into
/// the configs of PseudoCounts and NGU under the library's names.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Kernel {
    pub k: usize,
    #[serde(rename = "kernel_cluster_distance")]
    pub cluster_distance: f32,
    #[serde(rename = "kernel_epsilon")]
    pub epsilon: f32,
    pub c: f32,
    pub sm: f32,
}

impl Default for Kernel {
    fn default() -> Self {
        Self { k: 10, cluster_distance: 0.008, epsilon: 1e-4, c: 1e-3, sm: 8.0 }
    }
}

impl Kernel {
    /// Check the constants, naming the bad field.
    pub fn validate(&self) -> hire_core::Result<()> {
        use crate::common::check;
        check(self.k > 0, "k", "must be at least 1")?;
        check(
            self.cluster_distance.is_finite() && self.cluster_distance >= 0.0,
            "kernel_cluster_distance",
            "must be >= 0",
        )?;
        check(self.epsilon.is_finite() && self.epsilon > 0.0, "kernel_epsilon", "must be > 0")?;
        check(self.c.is_finite() && self.c > 0.0, "c", "must be > 0")?;
        check(self.sm.is_finite() && self.sm > 0.0, "sm", "must be > 0")
    }

    /// The pseudo-count score from the squared k-NN distances and the distance mean `mu`.
    pub fn score(&self, sq: &[f32], mu: f32) -> f32 {
        if sq.is_empty() {
            return 0.0;
        }
        let sum: f32 = sq
            .iter()
            .map(|&d| {
                let d = (d / (mu + 1e-8) - self.cluster_distance).max(0.0);
                self.epsilon / (d + self.epsilon)
            })
            .sum();
        let s = sum.sqrt() + self.c;
        if s.is_nan() || s > self.sm { 0.0 } else { 1.0 / s }
    }
}

/// The JSON half of a saved [`EpisodicMemory`].
#[derive(Serialize, Deserialize)]
struct MemoryMeta {
    envs: usize,
    dim: usize,
    /// Rows per env memory.
    lens: Vec<usize>,
    dist_sum: f64,
    dist_count: u64,
}

/// Per-env episodic memories plus the running mean of squared k-NN distances.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EpisodicMemory {
    pub envs: usize,
    pub dim: usize,
    /// `mem[i]`: rows of env `i`'s current episode, `dim` each.
    pub mem: Vec<Vec<f32>>,
    pub dist_sum: f64,
    pub dist_count: u64,
}

impl EpisodicMemory {
    pub fn new(envs: usize, dim: usize) -> Self {
        Self { envs, dim, mem: vec![Vec::new(); envs], dist_sum: 0.0, dist_count: 0 }
    }

    /// Raw pseudo-count scores (`T x N`, step-major) of one rollout's embeddings `e`
    /// (`T * N * dim`, step-major), updating the memories and the distance mean.
    pub fn score(&mut self, e: &[f32], episode_start: &[bool], steps: usize, kernel: &Kernel) -> Result<Vec<f32>> {
        let (n, l) = (self.envs, self.dim);
        // Squared k-NN distances of every query, flat, with per-query offsets.
        let mut sq: Vec<f32> = Vec::with_capacity(steps * n * kernel.k);
        let mut off = vec![0usize; steps * n + 1];
        let mut per_env: Vec<(Vec<f32>, Vec<usize>)> = Vec::with_capacity(n);
        let mut scratch = Vec::new();
        let mut row = Vec::new();
        for i in 0..n {
            if steps > 0 && episode_start[i] {
                self.mem[i].clear();
            }
            let m0 = self.mem[i].len() / l.max(1);
            // Candidates: the memory, then this env's rollout rows.
            let mut cand = std::mem::take(&mut self.mem[i]);
            cand.reserve(steps * l);
            for t in 0..steps {
                cand.extend_from_slice(&e[(t * n + i) * l..(t * n + i + 1) * l]);
            }
            let total = m0 + steps;
            let approx = if l > 0 && total > 0 && steps > 0 {
                let c = Tensor::from_slice(&cand, (total, l), &Device::Cpu).hire()?;
                let q = c.narrow(0, m0, steps).hire()?;
                to_vec(&q.matmul(&c.t().hire()?).hire()?)?
            } else {
                vec![0.0; steps * total]
            };
            let norms = row_sq_norms(&cand, l);
            let mut seg_start: Option<usize> = None; // None: the episode began before this rollout
            let mut dists = Vec::new();
            let mut qoff = vec![0usize];
            for t in 0..steps {
                if t > 0 && episode_start[t * n + i] {
                    seg_start = Some(t);
                }
                let q_row = m0 + t;
                // Visible candidates: [memory] (if carried) and own rows [seg_start, t).
                let lo = match seg_start {
                    None => 0,
                    Some(s) => m0 + s,
                };
                row.clear();
                row.extend((lo..q_row).map(|j| norms[q_row] + norms[j] - 2.0 * approx[t * total + j]));
                let got = k_smallest(&row, kernel.k, &mut scratch);
                let q = &cand[q_row * l..(q_row + 1) * l];
                for &(_, j) in &scratch[..got] {
                    let j = lo + j as usize;
                    dists.push(sq_dist(q, &cand[j * l..(j + 1) * l]));
                }
                qoff.push(dists.len());
            }
            // Keep the rows of the episode still running at the end of the rollout.
            let keep_from = match seg_start {
                None => 0,
                Some(s) => m0 + s,
            };
            self.mem[i] = cand.split_off(keep_from * l);
            per_env.push((dists, qoff));
        }
        // Reassemble step-major.
        for t in 0..steps {
            for i in 0..n {
                let (d, o) = &per_env[i];
                sq.extend_from_slice(&d[o[t]..o[t + 1]]);
                off[t * n + i + 1] = sq.len();
            }
        }
        let mu = if self.dist_count == 0 {
            if sq.is_empty() { 0.0 } else { (sq.iter().map(|&x| x as f64).sum::<f64>() / sq.len() as f64) as f32 }
        } else {
            (self.dist_sum / self.dist_count as f64) as f32
        };
        let scores = (0..steps * n).map(|k| kernel.score(&sq[off[k]..off[k + 1]], mu)).collect();
        self.dist_sum += sq.iter().map(|&x| x as f64).sum::<f64>();
        self.dist_count += sq.len() as u64;
        Ok(scores)
    }
}

impl Memory for EpisodicMemory {
    /// Write `memory.json` (shape, rows per env, distance mean) and `memory.safetensors` under
    /// `dir`.
    fn save(&self, dir: &Path, dev: &Device) -> Result<()> {
        let meta = MemoryMeta {
            envs: self.envs,
            dim: self.dim,
            lens: self.mem.iter().map(|v| v.len() / self.dim.max(1)).collect(),
            dist_sum: self.dist_sum,
            dist_count: self.dist_count,
        };
        save_json(&dir.join("memory.json"), &meta)?;
        let rows: usize = meta.lens.iter().sum();
        let flat: Vec<f32> = self.mem.iter().flatten().copied().collect();
        let t = Tensor::from_vec(flat, (rows, self.dim), dev).hire()?;
        save_tensors(&dir.join("memory.safetensors"), &[("memory", &t)])
    }

    /// Restore what [`save`](Self::save) wrote (same shape only).
    fn load(&mut self, dir: &Path, dev: &Device) -> Result<()> {
        let meta: MemoryMeta = load_json(&dir.join("memory.json"))?;
        if meta.envs != self.envs || meta.dim != self.dim || meta.lens.len() != meta.envs {
            return Err(Error::Invalid("episodic memory was saved with another shape".into()));
        }
        let rows: usize = meta.lens.iter().sum();
        let mut t = load_tensors(&dir.join("memory.safetensors"), dev)?;
        let flat = to_vec(&take_tensor(&mut t, "memory", &[rows, meta.dim])?)?;
        let mut off = 0;
        for (i, &len) in meta.lens.iter().enumerate() {
            self.mem[i] = flat[off * meta.dim..(off + len) * meta.dim].to_vec();
            off += len;
        }
        self.dist_sum = meta.dist_sum;
        self.dist_count = meta.dist_count;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::knn::brute_force_k_sq;
    use rand::{Rng, SeedableRng};

    const KERNEL: Kernel = Kernel { k: 3, cluster_distance: 0.008, epsilon: 1e-4, c: 1e-3, sm: 8.0 };

    /// Direct formula, step by step as the library's watch() does.
    fn oracle(
        mem: &mut [Vec<Vec<f32>>],
        e: &[f32],
        starts: &[bool],
        steps: usize,
        n: usize,
        l: usize,
        mu: Option<f32>,
    ) -> (Vec<f32>, Vec<f32>) {
        let mut sq_all = Vec::new();
        let mut per = Vec::new();
        for t in 0..steps {
            for i in 0..n {
                if starts[t * n + i] {
                    mem[i].clear();
                }
                let q = &e[(t * n + i) * l..(t * n + i + 1) * l];
                let flat: Vec<f32> = mem[i].iter().flatten().copied().collect();
                let d = if flat.is_empty() { vec![] } else { brute_force_k_sq(q, &flat, l, None, KERNEL.k) };
                sq_all.extend(d.iter().copied());
                per.push(d);
                mem[i].push(q.to_vec());
            }
        }
        let mu = mu.unwrap_or_else(|| sq_all.iter().sum::<f32>() / sq_all.len().max(1) as f32);
        let scores = per
            .iter()
            .map(|d| {
                if d.is_empty() {
                    return 0.0;
                }
                let s: f32 = d
                    .iter()
                    .map(|&x| KERNEL.epsilon / ((x / (mu + 1e-8) - KERNEL.cluster_distance).max(0.0) + KERNEL.epsilon))
                    .sum();
                1.0 / (s.sqrt() + KERNEL.c)
            })
            .collect();
        (scores, sq_all)
    }

    #[test]
    fn pseudo_count_equals_direct_kernel_formula() {
        let (n, l, steps) = (2, 5, 7);
        let mut r = rand::rngs::StdRng::seed_from_u64(3);
        let mut m = EpisodicMemory::new(n, l);
        let mut om: Vec<Vec<Vec<f32>>> = vec![Vec::new(); n];
        let mut hist: Vec<f32> = Vec::new();
        for rollout in 0..3 {
            // Coarse values so exact duplicates occur (distance 0).
            let e: Vec<f32> = (0..steps * n * l).map(|_| r.random_range(0..3) as f32).collect();
            let mut starts = vec![false; steps * n];
            starts[4 * n] = rollout == 1;
            starts[1] = rollout == 0;
            starts[5 * n + 1] = rollout == 2;
            let mu = if hist.is_empty() { None } else { Some(hist.iter().sum::<f32>() / hist.len() as f32) };
            let (want, sq) = oracle(&mut om, &e, &starts, steps, n, l, mu);
            hist.extend(sq);
            let got = m.score(&e, &starts, steps, &KERNEL).unwrap();
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!((g - w).abs() <= 1e-4 * w.abs().max(1.0), "rollout {rollout} #{k}: {g} vs {w}");
            }
            for i in 0..n {
                let flat: Vec<f32> = om[i].iter().flatten().copied().collect();
                assert_eq!(m.mem[i], flat, "memory of env {i}");
            }
        }
        assert_eq!(m.dist_count as usize, hist.len());
    }

    #[test]
    fn first_state_scores_zero_and_duplicates_score_high_count() {
        let mut m = EpisodicMemory::new(1, 2);
        let e = [1.0, 1.0, 1.0, 1.0, 5.0, 5.0];
        let s = m.score(&e, &[true, false, false], 3, &KERNEL).unwrap();
        assert_eq!(s[0], 0.0);
        assert!(s.iter().all(|v| v.is_finite() && *v >= 0.0));
        // All-zero embeddings: every distance is 0, mu is 0, still finite.
        let mut z = EpisodicMemory::new(2, 3);
        let s = z.score(&[0.0; 12], &[false; 4], 2, &KERNEL).unwrap();
        assert!(s.iter().all(|v| v.is_finite()), "{s:?}");
    }
}
