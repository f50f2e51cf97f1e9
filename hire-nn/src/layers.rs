//! Layers whose weights are drawn from a seeded RNG and registered in a [`VarMap`] under stable,
//! dotted names (`encoder.conv1.weight`), so `VarMap::save`/`load` (safetensors) round-trip.
//!
//! Convolution weights use torch's layout `(out, in, kh, kw)` whichever way they are run, so the
//! im2col path and candle's conv2d (the test oracle) share one set of weights.

use candle_core::{Device, Module, Result as CResult, Tensor, Var};
use candle_nn::VarMap;
use rand::RngCore;

use crate::backend::HireResultExt;
use crate::init::{self, Init};
use hire_core::{Error, Result};

/// Creates seeded, named variables in a [`VarMap`].
pub struct Builder<'a> {
    varmap: &'a VarMap,
    device: Device,
    rng: &'a mut dyn RngCore,
    prefix: String,
}

impl std::fmt::Debug for Builder<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Builder").field("prefix", &self.prefix).finish()
    }
}

impl<'a> Builder<'a> {
    /// A builder adding variables to `varmap` on `device`, drawing weights from `rng`.
    pub fn new(varmap: &'a VarMap, device: &Device, rng: &'a mut dyn RngCore) -> Self {
        Self { varmap, device: device.clone(), rng, prefix: String::new() }
    }

    /// A builder for the sub-module `name` (names join with `.`).
    pub fn pp(&mut self, name: &str) -> Builder<'_> {
        let prefix = self.path(name);
        Builder { varmap: self.varmap, device: self.device.clone(), rng: &mut *self.rng, prefix }
    }

    /// The device variables are created on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The RNG weights are drawn from (for callers with their own init).
    pub fn rng(&mut self) -> &mut dyn RngCore {
        &mut *self.rng
    }

    fn path(&self, name: &str) -> String {
        if self.prefix.is_empty() { name.to_string() } else { format!("{}.{name}", self.prefix) }
    }

    /// Register a variable `name` with the given values; fails if the name is taken.
    pub fn var(&mut self, name: &str, shape: &[usize], data: Vec<f32>) -> Result<Tensor> {
        let full = self.path(name);
        let t = Tensor::from_vec(data, shape, &self.device).hire()?;
        let var = Var::from_tensor(&t).hire()?;
        let mut map = self.varmap.data().lock().map_err(|_| Error::Backend("var map lock poisoned".into()))?;
        if map.contains_key(&full) {
            return Err(Error::Invalid(format!("variable `{full}` is defined twice")));
        }
        let tensor = var.as_tensor().clone();
        map.insert(full, var);
        Ok(tensor)
    }

    /// Weight `(rows, cols)`-viewed values and bias values for `init`.
    /// `d_default` is what the library's "default" init divides by; `fan_in` torch's.
    fn weights(&mut self, rows: usize, cols: usize, d_default: usize, init: Init) -> (Vec<f32>, Vec<f32>) {
        match init {
            Init::Orthogonal { gain } => (init::orthogonal(rows, cols, gain, &mut *self.rng), vec![0.0; rows]),
            Init::Default => {
                let w = init::default_uniform(rows, cols, d_default, &mut *self.rng);
                let b = init::default_uniform(rows, 1, d_default, &mut *self.rng);
                (w, b)
            }
            Init::Torch => {
                let bound = 1.0 / (cols.max(1) as f64).sqrt();
                let w = init::uniform(rows, cols, bound, &mut *self.rng);
                let b = init::uniform(rows, 1, bound, &mut *self.rng);
                (w, b)
            }
        }
    }

    /// A `Linear(inp, out)` named `name` (`name.weight` `(out, inp)`, `name.bias` `(out)`).
    pub fn linear(&mut self, name: &str, inp: usize, out: usize, init: Init) -> Result<Linear> {
        let (w, b) = self.weights(out, inp, inp, init);
        let mut sub = self.pp(name);
        let weight = sub.var("weight", &[out, inp], w)?;
        let bias = sub.var("bias", &[out], b)?;
        Ok(Linear { inner: candle_nn::Linear::new(weight, Some(bias)), inp, out })
    }

    /// A square-kernel `Conv2d(inp, out, k, stride, padding)` named `name`.
    pub fn conv2d(
        &mut self,
        name: &str,
        inp: usize,
        out: usize,
        k: usize,
        stride: usize,
        padding: usize,
        init: Init,
    ) -> Result<Conv2d> {
        if k == 0 || stride == 0 {
            return Err(Error::Invalid(format!("conv `{name}`: kernel and stride must be positive")));
        }
        let (w, b) = self.weights(out, inp * k * k, inp, init);
        let mut sub = self.pp(name);
        let weight = sub.var("weight", &[out, inp, k, k], w)?;
        let bias = sub.var("bias", &[out], b)?;
        Ok(Conv2d { weight, bias, inp, out, k, stride, padding })
    }
}

/// A fully connected layer, `y = x W^T + b`.
#[derive(Debug, Clone)]
pub struct Linear {
    inner: candle_nn::Linear,
    pub inp: usize,
    pub out: usize,
}

impl Linear {
    /// The weight `(out, in)`.
    pub fn weight(&self) -> &Tensor {
        self.inner.weight()
    }
    /// The bias `(out)`.
    pub fn bias(&self) -> Option<&Tensor> {
        self.inner.bias()
    }
}

impl Linear {
    /// `relu(forward(x))` for `(R, in)` input; on CPU in f32 one fused graph node
    /// ([`crate::im2col::AffineRelu`]) whose backward skips candle's per-op gradient chain.
    pub fn forward_relu(&self, x: &Tensor) -> CResult<Tensor> {
        let fused = x.device().is_cpu() && x.dtype() == candle_core::DType::F32 && x.rank() == 2;
        match (fused, self.inner.bias()) {
            (true, Some(b)) => x.apply_op3(&self.inner.weight().t()?, b, crate::im2col::AffineRelu(None)),
            _ => self.forward(x)?.relu(),
        }
    }
}

impl Module for Linear {
    fn forward(&self, x: &Tensor) -> CResult<Tensor> {
        self.inner.forward(x)
    }
}

/// A 2-D convolution with weight `(out, in, k, k)` (torch layout) and bias `(out)`.
#[derive(Debug, Clone)]
pub struct Conv2d {
    pub weight: Tensor,
    pub bias: Tensor,
    pub inp: usize,
    pub out: usize,
    pub k: usize,
    pub stride: usize,
    pub padding: usize,
}

impl Conv2d {
    /// Output spatial size for an input of `h`.
    pub fn out_size(&self, h: usize) -> usize {
        (h + 2 * self.padding).saturating_sub(self.k) / self.stride + 1
    }

    /// candle's conv2d on NCHW input `(B, C, H, W)` -> `(B, O, Ho, Wo)`.
    pub fn forward_nchw(&self, x: &Tensor) -> CResult<Tensor> {
        let y = x.conv2d(&self.weight, self.padding, self.stride, 1, 1)?;
        y.broadcast_add(&self.bias.reshape((1, self.out, 1, 1))?)
    }

    /// im2col + matmul on NHWC input `(B, H, W, C)` -> `(B, Ho, Wo, O)`.
    ///
    /// On CPU the patches come from one fused custom op ([`crate::im2col`]) whose backward is
    /// a scatter-add, with the bias folded into the matmul; elsewhere from `narrow` + `cat`
    /// ([`forward_nhwc_narrow`](Self::forward_nhwc_narrow)). Either way the backward pass is
    /// matmul-based instead of candle's conv_transpose2d and batch-as-channel conv2d.
    pub fn forward_nhwc(&self, x: &Tensor) -> CResult<Tensor> {
        if !x.device().is_cpu() || x.dtype() != candle_core::DType::F32 {
            return self.forward_nhwc_narrow(x);
        }
        let (b, h, w, c) = x.dims4()?;
        let g = self.geometry(h, w, c)?;
        let cols = x.contiguous()?.apply_op1(crate::im2col::Im2col(g))?;
        // (out, in, kh, kw) -> (kh, kw, in, out) -> (kh*kw*in, out), plus the bias row.
        let k = self.k;
        let wmat = self.weight.permute((2, 3, 1, 0))?.reshape((k * k * c, self.out))?;
        let wmat = Tensor::cat(&[&wmat, &self.bias.reshape((1, self.out))?], 0)?;
        cols.matmul(&wmat)?.reshape((b, g.ho, g.wo, self.out))
    }

    /// `relu(forward_nhwc(x))`; on CPU in f32 one fused graph node ([`crate::im2col::AffineRelu`]).
    pub fn forward_nhwc_relu(&self, x: &Tensor) -> CResult<Tensor> {
        if !x.device().is_cpu() || x.dtype() != candle_core::DType::F32 {
            return self.forward_nhwc(x)?.relu();
        }
        let (b, h, w, c) = x.dims4()?;
        let g = self.geometry(h, w, c)?;
        let k = self.k;
        let wmat = self.weight.permute((2, 3, 1, 0))?.reshape((k * k * c, self.out))?;
        let y = x.contiguous()?.apply_op3(&wmat, &self.bias, crate::im2col::AffineRelu(Some(g)))?;
        y.reshape((b, g.ho, g.wo, self.out))
    }

    pub(crate) fn geometry(&self, h: usize, w: usize, c: usize) -> CResult<crate::im2col::Geometry> {
        if c != self.inp {
            candle_core::bail!("conv expects {} input channels, got {c}", self.inp);
        }
        let (k, p) = (self.k, self.padding);
        if h + 2 * p < k || w + 2 * p < k {
            candle_core::bail!("conv kernel {k} larger than padded input {}x{}", h + 2 * p, w + 2 * p);
        }
        Ok(crate::im2col::Geometry {
            h,
            w,
            c,
            k,
            stride: self.stride,
            pad: p,
            ho: self.out_size(h),
            wo: self.out_size(w),
        })
    }

    /// im2col with `narrow` + `cat` patches (device-agnostic; one `narrow` per kernel offset).
    pub fn forward_nhwc_narrow(&self, x: &Tensor) -> CResult<Tensor> {
        let (b, h, w, c) = x.dims4()?;
        let g = self.geometry(h, w, c)?;
        let (k, s, p) = (self.k, self.stride, self.padding);
        let (ho, wo) = (g.ho, g.wo);
        // Zero padding, plus s - 1 extra rows/cols at the end so every strided window below can
        // take a full `s * ho` slice (the extra ones are never selected).
        let extra = s - 1;
        let x = if p > 0 || extra > 0 {
            x.pad_with_zeros(1, p, p + extra)?.pad_with_zeros(2, p, p + extra)?
        } else {
            x.clone()
        };
        let mut patches = Vec::with_capacity(k * k);
        for dy in 0..k {
            let rows = strided(&x, 1, dy, ho, s)?;
            for dx in 0..k {
                // Contiguous copies first: cat of strided views is several times slower.
                patches.push(strided(&rows, 2, dx, wo, s)?.contiguous()?);
            }
        }
        let cols = Tensor::cat(&patches, 3)?.reshape((b * ho * wo, k * k * c))?;
        let wmat = self.weight.permute((2, 3, 1, 0))?.reshape((k * k * c, self.out))?;
        cols.matmul(&wmat)?.broadcast_add(&self.bias)?.reshape((b, ho, wo, self.out))
    }
}

/// Elements `start, start + s, ..., start + s * (n - 1)` of dimension `dim` (1 or 2 of a rank-4
/// tensor), as narrow + reshape so autograd sees only ops with cheap backward passes.
fn strided(x: &Tensor, dim: usize, start: usize, n: usize, s: usize) -> CResult<Tensor> {
    if s == 1 {
        return x.narrow(dim, start, n);
    }
    let y = x.narrow(dim, start, n * s)?;
    let mut dims = y.dims().to_vec();
    dims[dim] = n;
    dims.insert(dim + 1, s);
    y.reshape(dims)?.narrow(dim + 1, 0, 1)?.squeeze(dim + 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    fn max_abs_diff(a: &Tensor, b: &Tensor) -> f32 {
        (a - b).unwrap().abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar::<f32>().unwrap()
    }

    /// im2col NHWC conv == candle conv2d (NCHW), for values and for weight, bias and input grads.
    #[test]
    fn im2col_conv_matches_candle_conv2d_values_and_grads() {
        let dev = Device::Cpu;
        let mut rng = StdRng::seed_from_u64(11);
        for &(h, c, o, k, s, p) in &[(7, 3, 16, 2, 1, 0), (9, 4, 5, 3, 2, 1), (12, 2, 3, 4, 2, 0), (8, 3, 4, 3, 1, 1)] {
            let vm = VarMap::new();
            let conv = Builder::new(&vm, &dev, &mut rng).conv2d("c", c, o, k, s, p, Init::Torch).unwrap();
            let xv: Vec<f32> = init::uniform(2 * h * h, c, 1.0, &mut rng);
            let x = Var::from_tensor(&Tensor::from_vec(xv, (2, h, h, c), &dev).unwrap()).unwrap();
            let coef = Tensor::from_vec(
                init::uniform(2 * conv.out_size(h) * conv.out_size(h), o, 1.0, &mut rng),
                (2, conv.out_size(h), conv.out_size(h), o),
                &dev,
            )
            .unwrap();

            let oracle = conv
                .forward_nchw(&x.as_tensor().permute((0, 3, 1, 2)).unwrap())
                .unwrap()
                .permute((0, 2, 3, 1))
                .unwrap();
            let g_oracle = (&oracle * &coef).unwrap().sum_all().unwrap().backward().unwrap();
            // The fused CPU op and the device-agnostic narrow/cat version.
            let fused = conv.forward_nhwc(x.as_tensor()).unwrap();
            let narrow = conv.forward_nhwc_narrow(x.as_tensor()).unwrap();
            for (name, y) in [("fused", fused), ("narrow", narrow)] {
                assert_eq!(y.dims(), oracle.dims());
                assert!(max_abs_diff(&y, &oracle) < 1e-5, "{name}: values differ for {h} {c} {o} {k} {s} {p}");
                let g = (&y * &coef).unwrap().sum_all().unwrap().backward().unwrap();
                for t in [&conv.weight, &conv.bias, x.as_tensor()] {
                    let (a, b) = (g.get(t).unwrap(), g_oracle.get(t).unwrap());
                    let scale = b.abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar::<f32>().unwrap();
                    assert!(
                        max_abs_diff(a, b) < 1e-4 * scale.max(1.0),
                        "{name}: grads differ for {h} {c} {o} {k} {s} {p}"
                    );
                }
            }
        }
    }

    /// The fused conv+ReLU and Linear+ReLU nodes == the unfused ops (values and all grads).
    #[test]
    fn fused_relu_layers_match_unfused_values_and_grads() {
        let dev = Device::Cpu;
        let mut rng = StdRng::seed_from_u64(12);
        let vm = VarMap::new();
        let mut b = Builder::new(&vm, &dev, &mut rng);
        let conv = b.conv2d("c", 3, 5, 3, 2, 1, Init::Torch).unwrap();
        let lin = b.linear("l", 6, 4, Init::Torch).unwrap();
        let x =
            Var::from_tensor(&Tensor::from_vec(init::uniform(2 * 9 * 9, 3, 1.0, b.rng()), (2, 9, 9, 3), &dev).unwrap())
                .unwrap();
        let v = Var::from_tensor(&Tensor::from_vec(init::uniform(7, 6, 1.0, b.rng()), (7, 6), &dev).unwrap()).unwrap();
        let cases: [(Tensor, Tensor, Vec<&Tensor>); 2] = [
            (
                conv.forward_nhwc_relu(x.as_tensor()).unwrap(),
                conv.forward_nhwc(x.as_tensor()).unwrap().relu().unwrap(),
                vec![&conv.weight, &conv.bias, x.as_tensor()],
            ),
            (
                lin.forward_relu(v.as_tensor()).unwrap(),
                lin.forward(v.as_tensor()).unwrap().relu().unwrap(),
                vec![lin.weight(), lin.bias().unwrap(), v.as_tensor()],
            ),
        ];
        for (i, (fused, plain, ts)) in cases.into_iter().enumerate() {
            assert_eq!(fused.dims(), plain.dims());
            assert!(max_abs_diff(&fused, &plain) < 1e-5, "case {i}: values differ");
            let coef =
                Tensor::from_vec(init::uniform(plain.elem_count(), 1, 1.0, b.rng()), plain.dims(), &dev).unwrap();
            let gf = (&fused * &coef).unwrap().sum_all().unwrap().backward().unwrap();
            let gp = (&plain * &coef).unwrap().sum_all().unwrap().backward().unwrap();
            for t in ts {
                let (a, p) = (gf.get(t).unwrap(), gp.get(t).unwrap());
                assert_eq!(a.dims(), p.dims());
                assert!(max_abs_diff(a, p) < 1e-4, "case {i}: grads differ");
            }
        }
    }

    #[test]
    fn builder_names_are_stable_and_unique() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let mut rng = StdRng::seed_from_u64(0);
        let mut b = Builder::new(&vm, &dev, &mut rng);
        b.pp("enc").linear("fc", 4, 3, Init::relu()).unwrap();
        let err = b.pp("enc").linear("fc", 4, 3, Init::relu()).unwrap_err();
        assert!(err.to_string().contains("enc.fc.weight"), "{err}");
        let mut names: Vec<String> = vm.data().lock().unwrap().keys().cloned().collect();
        names.sort();
        assert_eq!(names, ["enc.fc.bias", "enc.fc.weight"]);
    }

    #[test]
    fn seeded_layers_are_reproducible_and_save_load_round_trips() {
        let dev = Device::Cpu;
        let make = |seed| {
            let vm = VarMap::new();
            let mut rng = StdRng::seed_from_u64(seed);
            let l = Builder::new(&vm, &dev, &mut rng).linear("l", 5, 4, Init::relu()).unwrap();
            (vm, l)
        };
        let (vm1, l1) = make(3);
        let (_, l2) = make(3);
        let (mut vm3, l3) = make(4);
        let w = |l: &Linear| l.weight().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(w(&l1), w(&l2));
        assert_ne!(w(&l1), w(&l3));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.safetensors");
        vm1.save(&path).unwrap();
        vm3.load(&path).unwrap();
        assert_eq!(w(&l1), w(&l3), "loading must overwrite the layer's own weights in place");
    }
}
