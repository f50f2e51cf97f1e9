//! Adam with torch semantics, global gradient-norm clipping, and a deterministic variable order.
//!
//! This is candle-nn's `AdamW` update with weight decay 0 (which is exactly torch's Adam: bias
//! correction on, eps added after the square root), re-implemented so its moments can be saved
//! and restored for checkpoints (candle-nn keeps them private). The unit test checks it against
//! candle-nn's `AdamW` step for step.

use std::collections::HashMap;
use std::path::Path;

use candle_core::backprop::GradStore;
use candle_core::{CpuStorage, DType, InplaceOp1, InplaceOp2, InplaceOp3, Layout, Tensor, Var};
use candle_nn::VarMap;

use crate::backend::HireResultExt;
// Slices of at least `PAR_MIN` values are split in halves for `join` by the passes here
// (elementwise, or at chunk boundaries, so the halves give the same bits as one pass).
use crate::par::PAR_MIN;
use hire_core::{Error, Result};

/// Every variable of `varmap`, sorted by name. `VarMap` is a `HashMap`, so its own order changes
/// from run to run; a fixed order makes gradient-norm sums (and so whole runs) reproducible.
pub fn sorted_vars(varmap: &VarMap) -> Vec<(String, Var)> {
    let map = varmap.data().lock().unwrap_or_else(|p| p.into_inner());
    let mut v: Vec<(String, Var)> = map.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// Global L2 norm of the gradients of `vars` (missing gradients count as zero).
pub fn grad_norm(grads: &GradStore, vars: &[Var]) -> Result<f32> {
    let mut total = 0f64;
    for g in vars.iter().filter_map(|v| grads.get(v.as_tensor())) {
        total += match cpu_f32_sum_sq(g) {
            Some(s) => s,
            // Elsewhere: one reduction on the device per gradient.
            None => g
                .sqr()
                .and_then(|x| x.sum_all())
                .and_then(|x| x.to_dtype(DType::F64))
                .hire()?
                .to_scalar::<f64>()
                .hire()?,
        };
    }
    Ok(total.sqrt() as f32)
}

/// `sum g^2` read straight from a contiguous CPU f32 tensor (no temporary), else `None`.
fn cpu_f32_sum_sq(g: &Tensor) -> Option<f64> {
    let (s, l) = g.storage_and_layout();
    match (&*s, l.contiguous_offsets()) {
        (candle_core::Storage::Cpu(CpuStorage::F32(v)), Some((a, b))) => Some(sum_sq(&v[a..b])),
        _ => None,
    }
}

/// Values per partial sum of [`sum_sq`].
const SUM_CHUNK: usize = 1024;

/// Chunks summed at a time by [`chunk_sums`], each by its own accumulator.
const LANES: usize = 8;

/// `sum x^2`: an f32 sum per chunk of [`SUM_CHUNK`] values, in order, and the chunks' sums added
/// in f64, in order (fast and accurate enough for a norm).
fn sum_sq(v: &[f32]) -> f64 {
    let mut sums = vec![0f32; v.len().div_ceil(SUM_CHUNK)];
    chunk_sums(v, &mut sums);
    sums.iter().fold(-0.0f64, |t, &s| t + s as f64)
}

/// `out[c]` = the sum of squares of chunk `c` of `v`, each the same sequence of additions as
/// [`sum_sq_plain`]'s (the oracle). [`LANES`] chunks are summed at a time, so the additions
/// overlap instead of waiting on one another, and a long slice is split in two at a group
/// boundary for another worker.
fn chunk_sums(v: &[f32], out: &mut [f32]) {
    let groups = out.len() / LANES;
    if groups >= 2 && v.len() >= PAR_MIN {
        let h = groups / 2 * LANES;
        let (o1, o2) = out.split_at_mut(h);
        let (v1, v2) = v.split_at(h * SUM_CHUNK);
        crate::par::join(|| chunk_sums(v1, o1), || chunk_sums(v2, o2));
        return;
    }
    let mut groups_v = v.chunks_exact(SUM_CHUNK * LANES);
    let mut o = 0;
    for group in groups_v.by_ref() {
        let mut acc = [-0.0f32; LANES];
        let chunks: [&[f32]; LANES] = std::array::from_fn(|c| &group[c * SUM_CHUNK..(c + 1) * SUM_CHUNK]);
        for i in 0..SUM_CHUNK {
            for c in 0..LANES {
                let x = chunks[c][i];
                acc[c] += x * x;
            }
        }
        out[o..o + LANES].copy_from_slice(&acc);
        o += LANES;
    }
    for c in groups_v.remainder().chunks(SUM_CHUNK) {
        out[o] = c.iter().map(|x| x * x).sum::<f32>();
        o += 1;
    }
}

/// [`sum_sq`] one chunk after the other.
#[cfg(test)]
fn sum_sq_plain(v: &[f32]) -> f64 {
    v.chunks(SUM_CHUNK).map(|c| c.iter().map(|x| x * x).sum::<f32>() as f64).sum()
}

/// `g <- g * coef` in place (candle's scalar multiply, without a new tensor).
struct Scale(f32);

impl InplaceOp1 for Scale {
    fn name(&self) -> &'static str {
        "hire-scale"
    }

    fn cpu_fwd(&self, s: &mut CpuStorage, l: &Layout) -> candle_core::Result<()> {
        f32_mut(s, l)?.iter_mut().for_each(|v| *v *= self.0);
        Ok(())
    }
}

/// torch's `clip_grad_norm_`: if the global norm exceeds `max_norm`, scale every gradient by
/// `max_norm / (norm + 1e-6)`. Returns the norm before clipping.
pub fn clip_grad_norm(grads: &mut GradStore, vars: &[Var], max_norm: f64) -> Result<f32> {
    let norm = grad_norm(grads, vars)?;
    let coef = clip_factor(norm, max_norm)?;
    if coef < 1.0 {
        for v in vars {
            let Some(g) = grads.remove(v.as_tensor()) else { continue };
            // In place is safe: every gradient in the store is a fresh sum (candle's backprop
            // and the tape both build a new tensor per accumulation), shared with nothing.
            let g = if g.device().is_cpu() && g.dtype() == DType::F32 && g.is_contiguous() {
                g.inplace_op1(&Scale(coef as f32)).hire()?;
                g
            } else {
                (g * coef).hire()?
            };
            grads.insert(v.as_tensor(), g);
        }
    }
    Ok(norm)
}

/// torch's clipping factor `max_norm / (norm + 1e-6)` (applied only where below 1); a non-finite
/// norm is an error.
fn clip_factor(norm: f32, max_norm: f64) -> Result<f64> {
    if !norm.is_finite() {
        return Err(Error::NonFinite("gradient norm".into()));
    }
    Ok(max_norm / (norm as f64 + 1e-6))
}

/// Add the gradients of `vars` in `from` to those in `into` (gradient accumulation over
/// micro-batches: the sum of the parts' gradients is the gradient of the summed loss).
pub fn accumulate_grads(into: &mut GradStore, from: &GradStore, vars: &[Var]) -> Result<()> {
    for v in vars {
        let t = v.as_tensor();
        let Some(g) = from.get(t) else { continue };
        let sum = match into.get(t) {
            Some(a) => (a + g).hire()?,
            None => g.clone(),
        };
        into.insert(t, sum);
    }
    Ok(())
}

fn f32_mut<'a>(s: &'a mut CpuStorage, l: &Layout) -> candle_core::Result<&'a mut [f32]> {
    match (s, l.contiguous_offsets()) {
        (CpuStorage::F32(v), Some((a, b))) => Ok(&mut v[a..b]),
        _ => candle_core::bail!("adam: contiguous f32 only"),
    }
}

fn f32_ref<'a>(s: &'a CpuStorage, l: &Layout, n: usize) -> candle_core::Result<&'a [f32]> {
    match (s, l.contiguous_offsets()) {
        (CpuStorage::F32(v), Some((a, b))) if b - a == n => Ok(&v[a..b]),
        _ => candle_core::bail!("adam: contiguous f32 operands of one size only"),
    }
}

/// `m <- m * beta + g * (1 - beta)` (or with `g^2`), in place, where `g` is the gradient times
/// `clip` (global-norm clipping folded into the pass: the same f32 product a separate scaling
/// pass would store).
struct Ema {
    beta: f32,
    /// `1 - beta`, rounded from f64 as candle's scalar ops do.
    rest: f32,
    square: bool,
    clip: Option<f32>,
}

impl InplaceOp2 for Ema {
    fn name(&self) -> &'static str {
        "hire-adam-ema"
    }

    fn cpu_fwd(&self, s1: &mut CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> candle_core::Result<()> {
        let m = f32_mut(s1, l1)?;
        let g = f32_ref(s2, l2, m.len())?;
        ema_halves(self, m, g);
        Ok(())
    }
}

/// [`ema`], in two halves for [`crate::par::join`] when long (elementwise: the same bits).
fn ema_halves(e: &Ema, m: &mut [f32], g: &[f32]) {
    if m.len() >= PAR_MIN {
        let h = m.len() / 2;
        let ((m1, m2), (g1, g2)) = (m.split_at_mut(h), g.split_at(h));
        crate::par::join(|| ema_halves(e, m1, g1), || ema_halves(e, m2, g2));
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        #[allow(unsafe_code)]
        unsafe {
            ema_avx2(e, m, g)
        };
        return;
    }
    ema(e, m, g)
}

fn ema(e: &Ema, m: &mut [f32], g: &[f32]) {
    let (b, c) = (e.beta, e.rest);
    match (e.square, e.clip) {
        (false, None) => m.iter_mut().zip(g).for_each(|(m, g)| *m = *m * b + g * c),
        (true, None) => m.iter_mut().zip(g).for_each(|(m, g)| *m = *m * b + (g * g) * c),
        (false, Some(k)) => m.iter_mut().zip(g).for_each(|(m, g)| *m = *m * b + (g * k) * c),
        (true, Some(k)) => m.iter_mut().zip(g).for_each(|(m, g)| {
            let g = g * k;
            *m = *m * b + (g * g) * c
        }),
    }
}

/// [`ema`] compiled 8 lanes wide (the build targets baseline x86-64, SSE2's 4). The same IEEE
/// operations per element (no fused multiply-add), so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn ema_avx2(e: &Ema, m: &mut [f32], g: &[f32]) {
    ema(e, m, g)
}

/// `theta <- theta - lr * (m * scale_m) / (sqrt(v * scale_v) + eps)`, in place.
struct AdamApply {
    lr: f32,
    scale_m: f32,
    scale_v: f32,
    eps: f32,
}

impl InplaceOp3 for AdamApply {
    fn name(&self) -> &'static str {
        "hire-adam-apply"
    }

    fn cpu_fwd(
        &self,
        s1: &mut CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<()> {
        let th = f32_mut(s1, l1)?;
        let (m, v) = (f32_ref(s2, l2, th.len())?, f32_ref(s3, l3, th.len())?);
        adam_apply_halves(self, th, m, v);
        Ok(())
    }
}

/// [`adam_apply`], in two halves for [`crate::par::join`] when long (elementwise: the same bits).
fn adam_apply_halves(a: &AdamApply, th: &mut [f32], m: &[f32], v: &[f32]) {
    if th.len() >= PAR_MIN {
        let h = th.len() / 2;
        let (t1, t2) = th.split_at_mut(h);
        let ((m1, m2), (v1, v2)) = (m.split_at(h), v.split_at(h));
        crate::par::join(|| adam_apply_halves(a, t1, m1, v1), || adam_apply_halves(a, t2, m2, v2));
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        #[allow(unsafe_code)]
        unsafe {
            adam_apply_avx2(a, th, m, v)
        };
        return;
    }
    adam_apply(a, th, m, v)
}

fn adam_apply(a: &AdamApply, th: &mut [f32], m: &[f32], v: &[f32]) {
    for ((t, m), v) in th.iter_mut().zip(m).zip(v) {
        *t -= ((m * a.scale_m) / ((v * a.scale_v).sqrt() + a.eps)) * a.lr;
    }
}

/// [`adam_apply`] 8 lanes wide; square root and division are exact IEEE operations at any width.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn adam_apply_avx2(a: &AdamApply, th: &mut [f32], m: &[f32], v: &[f32]) {
    adam_apply(a, th, m, v)
}

/// Adam hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl Default for AdamConfig {
    /// torch's defaults (lr 1e-3, betas 0.9/0.999, eps 1e-8).
    fn default() -> Self {
        Self { lr: 1e-3, beta1: 0.9, beta2: 0.999, eps: 1e-8 }
    }
}

/// Adam over a fixed, name-sorted list of variables.
#[derive(Debug)]
pub struct Adam {
    names: Vec<String>,
    vars: Vec<Var>,
    m: Vec<Var>,
    v: Vec<Var>,
    steps: u64,
    cfg: AdamConfig,
}

impl Adam {
    /// Adam over every variable currently in `varmap`.
    pub fn new(varmap: &VarMap, cfg: AdamConfig) -> Result<Self> {
        Self::from_vars(sorted_vars(varmap), cfg)
    }

    /// Adam over the given named variables (kept in the given order).
    pub fn from_vars(named: Vec<(String, Var)>, cfg: AdamConfig) -> Result<Self> {
        let (mut names, mut vars, mut m, mut v) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (name, var) in named {
            m.push(Var::zeros(var.shape(), var.dtype(), var.device()).hire()?);
            v.push(Var::zeros(var.shape(), var.dtype(), var.device()).hire()?);
            names.push(name);
            vars.push(var);
        }
        Ok(Self { names, vars, m, v, steps: 0, cfg })
    }

    /// The optimised variables, in order.
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// Current learning rate.
    pub fn lr(&self) -> f64 {
        self.cfg.lr
    }

    /// Set the learning rate (for schedules).
    pub fn set_lr(&mut self, lr: f64) {
        self.cfg.lr = lr;
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Backpropagate `loss`, clip the global gradient norm to `max_grad_norm` (if given) and
    /// step. Returns the gradient norm before clipping.
    pub fn backward_step(&mut self, loss: &Tensor, max_grad_norm: Option<f64>) -> Result<f32> {
        self.backward_step_with(loss, None, max_grad_norm)
    }

    /// As [`backward_step`](Self::backward_step), with the gradients of an encoder that ran on
    /// the [`crate::tape`] path (its tape is replayed after candle's backward).
    pub fn backward_step_with(
        &mut self,
        loss: &Tensor,
        tapes: impl IntoIterator<Item = crate::Tape>,
        max_grad_norm: Option<f64>,
    ) -> Result<f32> {
        let mut grads = crate::tape::backward(loss, tapes).hire()?;
        self.clip_and_step(&mut grads, max_grad_norm)
    }

    /// Clip the global norm of `grads` to `max_grad_norm` (if given) and step. Returns the norm
    /// before clipping. On CPU the clipping factor is applied inside the step's passes (the same
    /// arithmetic as [`clip_grad_norm`] then [`step`](Self::step), one pass fewer).
    pub fn clip_and_step(&mut self, grads: &mut GradStore, max_grad_norm: Option<f64>) -> Result<f32> {
        let norm = grad_norm(grads, &self.vars)?;
        let Some(max) = max_grad_norm else {
            self.step(grads)?;
            return Ok(norm);
        };
        let coef = clip_factor(norm, max)?;
        self.step_clipped(grads, (coef < 1.0).then_some(coef as f32))?;
        Ok(norm)
    }

    /// One Adam step with the given gradients (variables without a gradient are left alone).
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.step_clipped(grads, None)
    }

    /// One Adam step with the gradients times `clip`, if given.
    fn step_clipped(&mut self, grads: &GradStore, clip: Option<f32>) -> Result<()> {
        self.steps += 1;
        let AdamConfig { lr, beta1, beta2, eps } = self.cfg;
        let t = self.steps as i32;
        let scale_m = 1.0 / (1.0 - beta1.powi(t));
        let scale_v = 1.0 / (1.0 - beta2.powi(t));
        for ((theta, m), v) in self.vars.iter().zip(&self.m).zip(&self.v) {
            let Some(g) = grads.get(theta.as_tensor()) else { continue };
            let cpu_f32 = |t: &Tensor| t.device().is_cpu() && t.dtype() == DType::F32 && t.is_contiguous();
            if [theta.as_tensor(), m.as_tensor(), v.as_tensor(), g].into_iter().all(cpu_f32) {
                // Same arithmetic in three in-place passes, without the ~12 temporaries.
                let f = |x: f64| x as f32;
                m.as_tensor()
                    .inplace_op2(g, &Ema { beta: f(beta1), rest: f(1.0 - beta1), square: false, clip })
                    .hire()?;
                v.as_tensor()
                    .inplace_op2(g, &Ema { beta: f(beta2), rest: f(1.0 - beta2), square: true, clip })
                    .hire()?;
                let apply = AdamApply { lr: f(lr), scale_m: f(scale_m), scale_v: f(scale_v), eps: f(eps) };
                theta.as_tensor().inplace_op3(m.as_tensor(), v.as_tensor(), &apply).hire()?;
                continue;
            }
            let clipped;
            let g = match clip {
                Some(k) => {
                    clipped = (g * k as f64).hire()?;
                    &clipped
                }
                None => g,
            };
            // The same expression order as candle-nn's AdamW, so results match it bit for bit.
            let next_m = ((m.as_tensor() * beta1).hire()? + (g * (1.0 - beta1)).hire()?).hire()?;
            let next_v = ((v.as_tensor() * beta2).hire()? + (g.sqr().hire()? * (1.0 - beta2)).hire()?).hire()?;
            let m_hat = (&next_m * scale_m).hire()?;
            let v_hat = (&next_v * scale_v).hire()?;
            let adjusted = (m_hat / (v_hat.sqrt().hire()? + eps).hire()?).hire()?;
            let next_theta = (theta.as_tensor() - (adjusted * lr).hire()?).hire()?;
            m.set(&next_m).hire()?;
            v.set(&next_v).hire()?;
            theta.set(&next_theta).hire()?;
        }
        Ok(())
    }

    /// Save the moments and the step count as safetensors (`m.<name>`, `v.<name>`, `steps`).
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut map: HashMap<String, Tensor> = HashMap::new();
        for (i, name) in self.names.iter().enumerate() {
            map.insert(format!("m.{name}"), self.m[i].as_tensor().clone());
            map.insert(format!("v.{name}"), self.v[i].as_tensor().clone());
        }
        let dev = self.vars.first().map(|v| v.device().clone()).unwrap_or(candle_core::Device::Cpu);
        map.insert("steps".into(), Tensor::new(&[self.steps as f64], &dev).hire()?);
        candle_core::safetensors::save(&map, path)
            .map_err(|e| Error::Backend(format!("{}: {}", path.display(), crate::backend::candle_error(e))))
    }

    /// Restore what [`save`](Self::save) wrote (same variable names and shapes).
    pub fn load(&mut self, path: &Path) -> Result<()> {
        let dev = self.vars.first().map(|v| v.device().clone()).unwrap_or(candle_core::Device::Cpu);
        let map = candle_core::safetensors::load(path, &dev)
            .map_err(|e| Error::Backend(format!("{}: {}", path.display(), crate::backend::candle_error(e))))?;
        let get = |k: &str| {
            map.get(k).ok_or_else(|| Error::Invalid(format!("{}: optimiser state lacks `{k}`", path.display())))
        };
        for (i, name) in self.names.iter().enumerate() {
            self.m[i].set(get(&format!("m.{name}"))?).hire()?;
            self.v[i].set(get(&format!("v.{name}"))?).hire()?;
        }
        self.steps = get("steps")?.to_vec1::<f64>().hire()?.first().copied().unwrap_or(0.0) as u64;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::Init;
    use crate::layers::Builder;
    use candle_core::{Device, Module};
    use candle_nn::Optimizer;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    fn model(seed: u64) -> (VarMap, crate::layers::Linear) {
        let vm = VarMap::new();
        let mut rng = StdRng::seed_from_u64(seed);
        let l = Builder::new(&vm, &Device::Cpu, &mut rng).linear("l", 3, 2, Init::relu()).unwrap();
        (vm, l)
    }

    fn loss(l: &crate::layers::Linear) -> Tensor {
        let x = Tensor::new(&[[1f32, -2., 0.5], [0.3, 0.1, -1.]], &Device::Cpu).unwrap();
        l.forward(&x).unwrap().sqr().unwrap().sum_all().unwrap()
    }

    fn flat(vm: &VarMap) -> Vec<f32> {
        sorted_vars(vm)
            .iter()
            .flat_map(|(_, v)| v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap())
            .collect()
    }

    #[test]
    fn adam_matches_candle_adamw_without_weight_decay() {
        let (vm1, l1) = model(1);
        let (vm2, l2) = model(1);
        let mut ours = Adam::new(&vm1, AdamConfig { lr: 0.01, eps: 1e-5, ..Default::default() }).unwrap();
        let params = candle_nn::ParamsAdamW { lr: 0.01, eps: 1e-5, weight_decay: 0.0, ..Default::default() };
        let mut theirs = candle_nn::AdamW::new(vm2.all_vars(), params).unwrap();
        for _ in 0..5 {
            ours.backward_step(&loss(&l1), None).unwrap();
            theirs.backward_step(&loss(&l2)).unwrap();
        }
        assert_eq!(flat(&vm1), flat(&vm2));
        assert_eq!(ours.steps(), 5);
    }

    #[test]
    fn clipping_scales_to_max_norm_and_reports_the_original_norm() {
        let (vm, l) = model(2);
        let vars: Vec<Var> = sorted_vars(&vm).into_iter().map(|(_, v)| v).collect();
        let mut grads = loss(&l).backward().unwrap();
        let before = grad_norm(&grads, &vars).unwrap();
        // Hand-computed norm over all gradient entries.
        let manual: f32 = vars
            .iter()
            .flat_map(|v| grads.get(v.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap())
            .map(|x| x * x)
            .sum::<f32>()
            .sqrt();
        assert!((before - manual).abs() < 1e-4 * manual);
        assert!(before > 0.5, "test needs a norm above the clip level, got {before}");
        let reported = clip_grad_norm(&mut grads, &vars, 0.5).unwrap();
        assert_eq!(reported, before);
        let after = grad_norm(&grads, &vars).unwrap();
        assert!((after - 0.5).abs() < 1e-4, "clipped norm {after}");
        // Below the threshold nothing changes.
        let again = clip_grad_norm(&mut grads, &vars, 10.0).unwrap();
        assert!((grad_norm(&grads, &vars).unwrap() - again).abs() < 1e-6);
    }

    /// The interleaved sum of squares gives the bits of the chunk-by-chunk one, for lengths below,
    /// at and past whole groups of eight chunks.
    #[test]
    fn sum_of_squares_matches_the_chunk_by_chunk_sum_bit_for_bit() {
        let mut rng = StdRng::seed_from_u64(7);
        let pool = crate::par::Workers::new(2).unwrap();
        for len in [0, 1, 1023, 1024, 5000, 8 * 1024, 8 * 1024 * 3 + 517, 524_288 + 1_000, 1 << 20] {
            let v: Vec<f32> = (0..len).map(|_| rand::Rng::random_range(&mut rng, -3.0f32..3.0)).collect();
            assert_eq!(sum_sq(&v).to_bits(), sum_sq_plain(&v).to_bits(), "length {len}");
            assert_eq!(pool.run(|| sum_sq(&v)).to_bits(), sum_sq_plain(&v).to_bits(), "length {len}, two workers");
        }
    }

    /// `clip_and_step` folds the clipping factor into Adam's passes: the same parameters and
    /// moments, bit for bit, as clipping the gradients first and then stepping, with the factor
    /// below 1 (clipped) and without clipping.
    #[test]
    fn clip_and_step_equals_clipping_then_stepping() {
        for max in [0.05, 100.0] {
            let (vm1, l1) = model(4);
            let (vm2, l2) = model(4);
            let mut fused = Adam::new(&vm1, AdamConfig { lr: 0.01, ..Default::default() }).unwrap();
            let mut apart = Adam::new(&vm2, AdamConfig { lr: 0.01, ..Default::default() }).unwrap();
            for _ in 0..4 {
                let mut g1 = loss(&l1).backward().unwrap();
                let n1 = fused.clip_and_step(&mut g1, Some(max)).unwrap();
                let mut g2 = loss(&l2).backward().unwrap();
                let vars = apart.vars().to_vec();
                let n2 = clip_grad_norm(&mut g2, &vars, max).unwrap();
                apart.step(&g2).unwrap();
                assert_eq!(n1, n2);
            }
            assert_eq!(flat(&vm1), flat(&vm2), "max norm {max}");
            let moments = |a: &Adam| -> Vec<f32> {
                a.m.iter()
                    .chain(&a.v)
                    .flat_map(|t| t.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap())
                    .collect()
            };
            assert_eq!(moments(&fused), moments(&apart), "max norm {max}");
        }
    }

    /// On two workers the passes over a long parameter (over [`PAR_MIN`] values) run in halves:
    /// the same parameters, bit for bit, as on one thread.
    #[test]
    fn adam_on_two_workers_gives_the_same_bits() {
        let pool = crate::par::Workers::new(2).unwrap();
        let train = |on_pool: bool| {
            let vm = VarMap::new();
            let mut rng = StdRng::seed_from_u64(9);
            let l = Builder::new(&vm, &Device::Cpu, &mut rng).linear("l", 320, 300, Init::relu()).unwrap();
            let x =
                Tensor::from_vec((0..2 * 320).map(|i| (i % 13) as f32 / 13.0 - 0.4).collect(), (2, 320), &Device::Cpu)
                    .unwrap();
            let mut opt = Adam::new(&vm, AdamConfig { lr: 0.01, ..Default::default() }).unwrap();
            let mut step = || {
                for _ in 0..3 {
                    let mut g = l.forward(&x).unwrap().sqr().unwrap().sum_all().unwrap().backward().unwrap();
                    opt.clip_and_step(&mut g, Some(0.5)).unwrap();
                }
            };
            if on_pool {
                pool.run(step)
            } else {
                step()
            }
            flat(&vm)
        };
        assert_eq!(train(false), train(true));
    }

    #[test]
    fn optimiser_state_round_trips() {
        let (vm1, l1) = model(3);
        let mut a = Adam::new(&vm1, AdamConfig::default()).unwrap();
        a.backward_step(&loss(&l1), Some(0.5)).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("adam.safetensors");
        a.save(&p).unwrap();
        let (vm2, l2) = model(3);
        let mut b = Adam::new(&vm2, AdamConfig::default()).unwrap();
        b.backward_step(&loss(&l2), Some(0.5)).unwrap();
        // Diverge b's moments, then restore them from a's file.
        b.backward_step(&loss(&l2), Some(0.5)).unwrap();
        b.load(&p).unwrap();
        assert_eq!(b.steps(), 1);
        // Same params + same moments => identical next step.
        vm2.data().lock().unwrap().iter().for_each(|(k, v)| v.set(vm1.data().lock().unwrap()[k].as_tensor()).unwrap());
        a.backward_step(&loss(&l1), Some(0.5)).unwrap();
        b.backward_step(&loss(&l2), Some(0.5)).unwrap();
        assert_eq!(flat(&vm1), flat(&vm2));
    }
}
