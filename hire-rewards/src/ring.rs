//! RE3's per-env ring buffer of embeddings and its k-NN entropy estimate (Seo et al., *State
//! Entropy Maximization with Random Encoders for Efficient Exploration*, 2021).
//!
//! Every env keeps the last `capacity` embeddings of its own states (never reset at episode ends,
//! never shared across envs). All envs add `T` rows per rollout, so one write position serves all
//! of them and a rollout is written with one in-place `slice_set` per contiguous slot range.
//!
//! Scoring: for each query, the distances to the env's filled slots come from one batched matrix
//! product over envs, `||q||^2 + ||b||^2 - 2 q b^T`; the `k` nearest (its own slot excluded) are
//! selected and their distances recomputed exactly.
//!
//! Checkpoints: where an observation is smaller than its embedding (MiniGrid's 147 bytes against
//! 2 KiB at latent 512), a [`RowLog`] keeps what wrote the rows instead (each rollout still in the
//! ring, its observations and the normaliser it was embedded under). Loading replays it through the
//! same frozen encoder: the same inputs through the same code rebuild the ring bit for bit, from a
//! state ~14x smaller.

use std::collections::VecDeque;
use std::path::Path;

use candle_core::{DType, Device, Tensor};
use hire_core::{Error, ObsData, ObsRef, Result};
use hire_nn::HireResultExt;
use serde::{Deserialize, Serialize};

use crate::common::{
    Memory, ObsNormalizer, load_json, load_tensors, save_json, save_tensors, take_tensor, to_env_major, to_vec,
    with_slice,
};
use crate::knn::{k_smallest, sq_dist};

/// How the k-NN distances become a reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Estimator {
    /// `(1/k) sum_{j=1..k} log(d_j + 1)`, the RE3 paper's formula (the default;
    /// README, faithfulness table).
    #[default]
    Mean,
    /// `log(d_k + 1)`, the library's single k-th neighbour.
    Kth,
}

/// Scalar bookkeeping of the ring (the rows live in a tensor).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RingMeta {
    pub envs: usize,
    pub capacity: usize,
    pub dim: usize,
    /// Next slot to write.
    pub pos: usize,
    /// Number of filled slots (same for every env).
    pub filled: usize,
    /// Squared norm of every slot, `envs * capacity`.
    pub norms: Vec<f32>,
}

/// The per-env ring buffers.
#[derive(Debug)]
pub struct Ring {
    pub meta: RingMeta,
    /// `(envs, capacity, dim)` rows.
    pub data: Tensor,
}

impl Ring {
    pub fn new(envs: usize, capacity: usize, dim: usize, dev: &Device) -> Result<Self> {
        let data = Tensor::zeros((envs, capacity, dim), DType::F32, dev).hire()?;
        Ok(Self { meta: RingMeta { envs, capacity, dim, pos: 0, filled: 0, norms: vec![0.0; envs * capacity] }, data })
    }

    /// Write one rollout's step-major embeddings (`T * N * dim`); returns each step's slot
    /// (`None` where a later step of the same rollout overwrote it, when `T > capacity`).
    pub fn insert(&mut self, emb: &[f32], steps: usize) -> Result<Vec<Option<usize>>> {
        let RingMeta { envs: n, capacity: cap, dim: l, .. } = self.meta;
        let skip = steps.saturating_sub(cap);
        let mut slots = vec![None; steps];
        if steps == 0 || n == 0 {
            return Ok(slots);
        }
        let kept = steps - skip;
        let env_major = to_env_major(&emb[skip * n * l..], kept, n, l);
        let src = Tensor::from_vec(env_major, (n, kept, l), self.data.device()).hire()?;
        let mut done = 0;
        while done < kept {
            let pos = self.meta.pos;
            let len = (cap - pos).min(kept - done);
            let part = src.narrow(1, done, len).and_then(|p| p.contiguous()).hire()?;
            self.data.slice_set(&part, 1, pos).hire()?;
            for t in 0..len {
                let step = skip + done + t;
                slots[step] = Some(pos + t);
                for i in 0..n {
                    let row = &emb[(step * n + i) * l..(step * n + i + 1) * l];
                    self.meta.norms[i * cap + pos + t] = row.iter().map(|v| v * v).sum();
                }
            }
            self.meta.pos = (pos + len) % cap;
            self.meta.filled = (self.meta.filled + len).min(cap);
            done += len;
        }
        Ok(slots)
    }

    /// Rewards (step-major `T x N`) of the queries `emb` (the rollout just inserted, with the slots
    /// [`insert`](Self::insert) returned, so each query's own slot is excluded).
    pub fn score(&self, emb: &[f32], slots: &[Option<usize>], k: usize, est: Estimator) -> Result<Vec<f32>> {
        let RingMeta { envs: n, capacity: cap, dim: l, filled, .. } = self.meta;
        let steps = slots.len();
        if steps == 0 || n == 0 || filled == 0 || k == 0 {
            return Ok(vec![0.0; steps * n]);
        }
        let q = Tensor::from_vec(to_env_major(emb, steps, n, l), (n, steps, l), self.data.device()).hire()?;
        let dots = to_vec(&q.matmul(&self.data.t().hire()?).hire()?)?; // (n, steps, cap)
        let mut out = vec![0.0f32; steps * n];
        with_slice(&self.data, |buf| {
            let mut row = vec![0.0f32; filled];
            let mut scratch = Vec::new();
            let mut d = Vec::with_capacity(k);
            for i in 0..n {
                for t in 0..steps {
                    let qr = &emb[(t * n + i) * l..(t * n + i + 1) * l];
                    let qn: f32 = qr.iter().map(|v| v * v).sum();
                    let dr = &dots[(i * steps + t) * cap..(i * steps + t) * cap + filled];
                    let nr = &self.meta.norms[i * cap..i * cap + filled];
                    for j in 0..filled {
                        row[j] = qn + nr[j] - 2.0 * dr[j];
                    }
                    if let Some(s) = slots[t] {
                        row[s] = f32::INFINITY;
                    }
                    let got = k_smallest(&row, k, &mut scratch);
                    d.clear();
                    for &(_, j) in &scratch[..got] {
                        let b = &buf[(i * cap + j as usize) * l..(i * cap + j as usize + 1) * l];
                        d.push(sq_dist(qr, b).sqrt());
                    }
                    out[t * n + i] = estimate(&d, est);
                }
            }
        })?;
        Ok(out)
    }

    /// Copy of the filled rows of env `i` (tests and the oracle).
    pub fn rows(&self, i: usize) -> Result<Vec<f32>> {
        let RingMeta { capacity: cap, dim: l, filled, .. } = self.meta;
        if i >= self.meta.envs {
            return Err(Error::Invalid(format!("env {i} out of range")));
        }
        with_slice(&self.data, |b| b[i * cap * l..(i * cap + filled) * l].to_vec())
    }
}

impl Memory for Ring {
    /// Write `ring.json` (the bookkeeping) and `ring.safetensors` (the rows) under `dir`.
    fn save(&self, dir: &Path, _: &Device) -> Result<()> {
        save_json(&dir.join("ring.json"), &self.meta)?;
        save_tensors(&dir.join("ring.safetensors"), &[("ring", &self.data)])
    }

    /// Restore what [`save`](Self::save) wrote (same shape only), on the ring's device.
    fn load(&mut self, dir: &Path, _: &Device) -> Result<()> {
        let meta: RingMeta = load_json(&dir.join("ring.json"))?;
        let m = &self.meta;
        if meta.envs != m.envs || meta.capacity != m.capacity || meta.dim != m.dim {
            return Err(Error::Invalid("re3 state was saved with another shape".into()));
        }
        let mut t = load_tensors(&dir.join("ring.safetensors"), self.data.device())?;
        let data = take_tensor(&mut t, "ring", &[m.envs, m.capacity, m.dim])?;
        // Own the storage (slice_set writes in place).
        *self = Ring { meta, data: data.copy().hire()? };
        Ok(())
    }
}

/// One rollout whose rows are (some of them) still in the ring.
#[derive(Debug, Clone)]
struct Logged {
    steps: usize,
    obs: ObsData,
    norm: ObsNormalizer,
}

/// The rollouts that wrote a [`Ring`]'s rows, oldest first: enough to rebuild it (module docs).
#[derive(Debug, Clone, Default)]
pub struct RowLog {
    rollouts: VecDeque<Logged>,
}

/// `ring-log.json`: the ring's shape and write position, and each logged rollout's length and
/// normaliser; the observations are in `ring-log.safetensors`, one tensor `obs.K` per rollout.
#[derive(Serialize, Deserialize)]
struct LogFile {
    envs: usize,
    capacity: usize,
    dim: usize,
    pos: usize,
    filled: usize,
    rollouts: Vec<(usize, ObsNormalizer)>,
}

impl RowLog {
    /// Log a rollout just inserted into a ring of `capacity` slots per env, and forget the oldest
    /// ones whose rows are all overwritten.
    pub fn push(&mut self, steps: usize, obs: &ObsData, norm: &ObsNormalizer, capacity: usize) {
        self.rollouts.push_back(Logged { steps, obs: obs.clone(), norm: norm.clone() });
        let mut total: usize = self.rollouts.iter().map(|r| r.steps).sum();
        while self.rollouts.len() > 1 && total - self.rollouts[0].steps >= capacity {
            total -= self.rollouts[0].steps;
            self.rollouts.pop_front();
        }
    }

    /// Write `ring-log.json` and `ring-log.safetensors` for `ring` under `dir`.
    pub fn save(&self, ring: &Ring, dir: &Path, dev: &Device) -> Result<()> {
        let m = &ring.meta;
        let file = LogFile {
            envs: m.envs,
            capacity: m.capacity,
            dim: m.dim,
            pos: m.pos,
            filled: m.filled,
            rollouts: self.rollouts.iter().map(|r| (r.steps, r.norm.clone())).collect(),
        };
        save_json(&dir.join("ring-log.json"), &file)?;
        let obs = self
            .rollouts
            .iter()
            .map(|r| match &r.obs {
                ObsData::U8(v) => Tensor::from_slice(v, v.len(), dev),
                ObsData::F32(v) => Tensor::from_slice(v, v.len(), dev),
            })
            .collect::<candle_core::Result<Vec<_>>>()
            .hire()?;
        let names: Vec<String> = (0..obs.len()).map(|k| format!("obs.{k}")).collect();
        let named: Vec<(&str, &Tensor)> = names.iter().map(String::as_str).zip(&obs).collect();
        save_tensors(&dir.join("ring-log.safetensors"), &named)
    }

    /// Does `dir` hold a log (rather than the ring's rows)?
    pub fn saved_in(dir: &Path) -> bool {
        dir.join("ring-log.json").exists()
    }

    /// Rebuild `ring` from the log under `dir`: each rollout's observations, `row_len` scalars a
    /// row, go through `embed` with the normaliser they were embedded under, into the slots they
    /// were written to. Returns the log, to go on from.
    pub fn replay(
        dir: &Path,
        ring: &mut Ring,
        row_len: usize,
        mut embed: impl FnMut(ObsRef<'_>, &ObsNormalizer) -> Result<Vec<f32>>,
    ) -> Result<Self> {
        let file: LogFile = load_json(&dir.join("ring-log.json"))?;
        let m = &ring.meta;
        if (file.envs, file.capacity, file.dim) != (m.envs, m.capacity, m.dim) {
            return Err(Error::Invalid("re3 state was saved with another shape".into()));
        }
        let (n, cap) = (m.envs, m.capacity);
        let bad = |what: &str| Error::Invalid(format!("re3 state: {what} in ring-log.json"));
        if file.pos >= cap.max(1) || file.filled > cap {
            return Err(bad("a write position or fill beyond the ring"));
        }
        let mut tensors = load_tensors(&dir.join("ring-log.safetensors"), ring.data.device())?;
        let mut log = Self::default();
        for (k, (steps, norm)) in file.rollouts.into_iter().enumerate() {
            let len = steps.checked_mul(n * row_len).ok_or_else(|| bad("a rollout's length overflows"))?;
            let t = take_tensor(&mut tensors, &format!("obs.{k}"), &[len])?;
            if norm.is_rms() && (norm.rms.dim() != row_len || norm.rms.var.len() != row_len) {
                return Err(bad("a normaliser of another observation size"));
            }
            let obs = match t.dtype() {
                DType::U8 => ObsData::U8(t.to_vec1().hire()?),
                _ => ObsData::F32(t.to_dtype(DType::F32).and_then(|t| t.to_vec1()).hire()?),
            };
            log.rollouts.push_back(Logged { steps, obs, norm });
        }
        // Write from where the oldest logged row went: `total` rows before the saved position.
        // In place: the replay rewrites every slot it counts as filled, and no slot past that is read.
        let total: usize = log.rollouts.iter().map(|r| r.steps).sum(); // each checked against its tensor
        ring.meta.pos = (file.pos + cap - total % cap) % cap;
        ring.meta.filled = 0;
        for r in &log.rollouts {
            let emb = embed(r.obs.as_ref(), &r.norm)?;
            ring.insert(&emb, r.steps)?;
        }
        if (ring.meta.pos, ring.meta.filled) != (file.pos, file.filled) {
            return Err(Error::Invalid(format!(
                "re3 state: its log rebuilds {} rows at slot {}, the ring had {} at slot {}",
                ring.meta.filled, ring.meta.pos, file.filled, file.pos
            )));
        }
        Ok(log)
    }
}

/// The reward from the (unordered) neighbour distances.
pub fn estimate(d: &[f32], est: Estimator) -> f32 {
    if d.is_empty() {
        return 0.0;
    }
    match est {
        Estimator::Mean => d.iter().map(|x| x.ln_1p()).sum::<f32>() / d.len() as f32,
        Estimator::Kth => d.iter().copied().fold(0.0, f32::max).ln_1p(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::knn::brute_force_k_sq;
    use rand::{Rng, SeedableRng};

    #[test]
    fn knn_reward_equals_brute_force_over_the_buffer_self_excluded() {
        let (n, l, cap, steps, k) = (3, 6, 10, 4, 3);
        let mut ring = Ring::new(n, cap, l, &Device::Cpu).unwrap();
        let mut r = rand::rngs::StdRng::seed_from_u64(1);
        // 4 rollouts of 4 steps wrap the 10-slot ring; coarse values give exact duplicates.
        for rollout in 0..4 {
            let emb: Vec<f32> = (0..steps * n * l).map(|_| r.random_range(0..3) as f32 * 0.5).collect();
            let slots = ring.insert(&emb, steps).unwrap();
            for est in [Estimator::Mean, Estimator::Kth] {
                let got = ring.score(&emb, &slots, k, est).unwrap();
                for i in 0..n {
                    let rows = ring.rows(i).unwrap();
                    for t in 0..steps {
                        let q = &emb[(t * n + i) * l..(t * n + i + 1) * l];
                        let d: Vec<f32> = brute_force_k_sq(q, &rows, l, slots[t], k).iter().map(|x| x.sqrt()).collect();
                        let want = match est {
                            Estimator::Mean => d.iter().map(|x| (x + 1.0).ln()).sum::<f32>() / d.len() as f32,
                            Estimator::Kth => (d[d.len() - 1] + 1.0).ln(),
                        };
                        let g = got[t * n + i];
                        assert!((g - want).abs() < 1e-5, "rollout {rollout} {est:?} t {t} env {i}: {g} vs {want}");
                    }
                }
            }
        }
        assert_eq!(ring.meta.filled, cap);
    }

    #[test]
    fn first_rollout_single_env_single_step_and_zeros_are_finite() {
        let mut ring = Ring::new(1, 5, 4, &Device::Cpu).unwrap();
        let slots = ring.insert(&[0.0; 4], 1).unwrap();
        assert_eq!(ring.score(&[0.0; 4], &slots, 5, Estimator::Mean).unwrap(), vec![0.0]);
        // A rollout longer than the ring keeps only its last `capacity` rows.
        let emb: Vec<f32> = (0..7 * 4).map(|x| x as f32).collect();
        let slots = ring.insert(&emb, 7).unwrap();
        assert_eq!(slots.iter().filter(|s| s.is_some()).count(), 5);
        let s = ring.score(&emb, &slots, 2, Estimator::Kth).unwrap();
        assert!(s.iter().all(|v| v.is_finite() && *v >= 0.0));
    }
}
