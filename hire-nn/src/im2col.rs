//! im2col / col2im as candle custom ops on CPU (NHWC, f32).
//!
//! A convolution becomes `im2col(x) @ W`: the forward gathers each output position's `k x k x C`
//! patch into one row (plus a trailing 1 so the bias rides in the matmul), and the backward
//! scatters the row gradients back (col2im). Everything else is matmul, whose backward is cheap
//! in candle, unlike its conv2d backward (conv_transpose2d and a batch-as-channel conv2d) and
//! unlike `narrow`+`cat` patch gathering (non-contiguous copies and zero-padded adds).

use std::ops::Range;

use candle_core::backend::BackendStorage;
use candle_core::{CpuStorage, CustomOp1, CustomOp2, CustomOp3, Layout, Result, Shape, Tensor, bail};

/// Geometry of one square-kernel convolution over an NHWC input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Geometry {
    pub h: usize,
    pub w: usize,
    pub c: usize,
    pub k: usize,
    pub stride: usize,
    pub pad: usize,
    pub ho: usize,
    pub wo: usize,
}

impl Geometry {
    /// Columns of a patch row, including the trailing bias 1.
    pub fn row_len(&self) -> usize {
        self.k * self.k * self.c + 1
    }

    /// Images in the first half when `batch` images of patch rows of `rl` values are worth
    /// cutting in two.
    pub(crate) fn halves(&self, batch: usize, rl: usize) -> Option<usize> {
        (batch >= 2 && batch * self.ho * self.wo * rl >= crate::par::PAR_MIN).then_some(batch / 2)
    }

    /// Visit every `(row offset, input offset, len)` run of contiguous values of the im2col
    /// rows `rows` of NHWC images (row `r` is output pixel `r % (Ho * Wo)` of image
    /// `r / (Ho * Wo)`), in row order, each row `rl` values (the patch first, in `(dy, dx, c)`
    /// order): a whole kernel row (`k * C` values) when it lies inside the image, else one pixel
    /// (`C`) at a time. Row offsets count from the first of `rows`, input offsets from the first
    /// image; runs on the zero padding come with input offset `None`.
    fn for_each_run_in(&self, rows: Range<usize>, rl: usize, mut f: impl FnMut(usize, Option<usize>, usize)) {
        let g = *self;
        let (kc, per) = (g.k * g.c, g.ho * g.wo);
        if per == 0 || rows.is_empty() {
            return;
        }
        let (mut b, mut oy, mut ox) = (rows.start / per, rows.start % per / g.wo, rows.start % g.wo);
        for r in 0..rows.len() {
            let row = r * rl;
            let x0 = (ox * g.stride) as isize - g.pad as isize;
            let inside = x0 >= 0 && x0 as usize + g.k <= g.w;
            for dy in 0..g.k {
                let iy = (oy * g.stride + dy) as isize - g.pad as isize;
                if iy < 0 || iy >= g.h as isize {
                    f(row + dy * kc, None, kc);
                    continue;
                }
                let line = (b * g.h + iy as usize) * g.w;
                if inside {
                    f(row + dy * kc, Some((line + x0 as usize) * g.c), kc);
                    continue;
                }
                for dx in 0..g.k {
                    let ix = x0 + dx as isize;
                    let src = (ix >= 0 && ix < g.w as isize).then(|| (line + ix as usize) * g.c);
                    f(row + dy * kc + dx * g.c, src, g.c);
                }
            }
            ox += 1;
            if ox == g.wo {
                (ox, oy) = (0, oy + 1);
                if oy == g.ho {
                    (oy, b) = (0, b + 1);
                }
            }
        }
    }

    /// The im2col rows `rows` (`rl` values each, patch first) of the NHWC images `x` into `dst`
    /// (`rows.len() * rl` values): every patch value is written (padding as 0), columns past the
    /// patch are left alone. The building block of [`crate::tape`]'s blocked convolutions.
    pub(crate) fn gather_rows(&self, rows: Range<usize>, rl: usize, x: &[f32], dst: &mut [f32]) {
        self.for_each_run_in(rows, rl, |d, s, n| match s {
            Some(s) => dst[d..d + n].copy_from_slice(&x[s..s + n]),
            None => dst[d..d + n].fill(0.0),
        });
    }

    /// The adjoint of [`gather_rows`](Self::gather_rows), accumulating: adds the patch values of
    /// `cols` (the rows `rows`) onto the NHWC input gradient `dst`, in the order of
    /// [`scatter_add`](Self::scatter_add), so rows visited block by block, in order, give its sums.
    pub(crate) fn scatter_rows(&self, rows: Range<usize>, rl: usize, cols: &[f32], dst: &mut [f32]) {
        self.for_each_run_in(rows, rl, |s, d, n| {
            if let Some(d) = d {
                dst[d..d + n].iter_mut().zip(&cols[s..s + n]).for_each(|(o, v)| *o += v);
            }
        });
    }

    /// The im2col rows (`rl` values each, patch first) of `batch` NHWC images `x` into `dst`:
    /// every patch value is written (padding as 0), columns past the patch are left alone.
    ///
    /// A large batch is done in two halves of images ([`crate::par::join`]); each image's values
    /// are written as in one pass, so the halves change nothing but who writes them.
    pub(crate) fn gather(&self, batch: usize, rl: usize, x: &[f32], dst: &mut [f32]) {
        if let Some(b1) = self.halves(batch, rl) {
            let (x1, x2) = x.split_at(b1 * self.h * self.w * self.c);
            let (d1, d2) = dst.split_at_mut(b1 * self.ho * self.wo * rl);
            crate::par::join(|| self.gather(b1, rl, x1, d1), || self.gather(batch - b1, rl, x2, d2));
            return;
        }
        self.gather_rows(0..batch * self.ho * self.wo, rl, x, dst);
    }

    /// The adjoint of [`gather`](Self::gather): `dst` (NHWC, cleared first) gets the sum of the
    /// patch values of `cols` that were read from each input value.
    /// Split in image halves as [`gather`](Self::gather) is: an input value only gathers from
    /// its own image's rows, so each sum adds the same terms in the same order.
    pub(crate) fn scatter_add(&self, batch: usize, rl: usize, cols: &[f32], dst: &mut [f32]) {
        if let Some(b1) = self.halves(batch, rl) {
            let (c1, c2) = cols.split_at(b1 * self.ho * self.wo * rl);
            let (d1, d2) = dst.split_at_mut(b1 * self.h * self.w * self.c);
            crate::par::join(|| self.scatter_add(b1, rl, c1, d1), || self.scatter_add(batch - b1, rl, c2, d2));
            return;
        }
        dst.fill(0.0);
        self.scatter_rows(0..batch * self.ho * self.wo, rl, cols, dst);
    }
}

fn f32_slice<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    let Some((start, end)) = l.contiguous_offsets() else { bail!("{what}: input must be contiguous") };
    match s {
        CpuStorage::F32(v) => Ok(&v[start..end]),
        _ => bail!("{what}: only f32 is supported"),
    }
}

/// `(B, H, W, C)` -> `(B * Ho * Wo, k * k * C + 1)` patch rows (last column 1).
#[derive(Debug, Clone, Copy)]
pub struct Im2col(pub Geometry);

impl CustomOp1 for Im2col {
    fn name(&self) -> &'static str {
        "hire-im2col"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = self.0;
        let x = f32_slice(s, l, "im2col")?;
        let dims = l.dims();
        if dims.len() != 4 || dims[1] != g.h || dims[2] != g.w || dims[3] != g.c {
            bail!("im2col: expected (B, {}, {}, {}), got {dims:?}", g.h, g.w, g.c);
        }
        let b = dims[0];
        let rl = g.row_len();
        let mut out = vec![0f32; b * g.ho * g.wo * rl];
        g.gather(b, rl, x, &mut out);
        out.chunks_exact_mut(rl).for_each(|r| r[rl - 1] = 1.0);
        Ok((CpuStorage::F32(out), Shape::from((b * g.ho * g.wo, rl))))
    }

    fn bwd(&self, _arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(grad.contiguous()?.apply_op1_no_bwd(&Col2im(self.0))?))
    }
}

/// The adjoint of [`Im2col`]: `(B * Ho * Wo, k * k * C + 1)` -> `(B, H, W, C)` by summing.
#[derive(Debug, Clone, Copy)]
pub struct Col2im(pub Geometry);

impl CustomOp1 for Col2im {
    fn name(&self) -> &'static str {
        "hire-col2im"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = self.0;
        let cols = f32_slice(s, l, "col2im")?;
        let dims = l.dims();
        let per = g.ho * g.wo;
        if dims.len() != 2 || dims[1] != g.row_len() || per == 0 || !dims[0].is_multiple_of(per) {
            bail!("col2im: bad shape {dims:?}");
        }
        let b = dims[0] / per;
        let mut out = vec![0f32; b * g.h * g.w * g.c];
        g.scatter_add(b, g.row_len(), cols, &mut out);
        Ok((CpuStorage::F32(out), Shape::from((b, g.h, g.w, g.c))))
    }
}

/// Patch rows without the bias column: `(B, H, W, C)` -> `(B * Ho * Wo, k * k * C)`.
fn patches(g: &Geometry, x: &[f32], dims: &[usize]) -> Result<(Vec<f32>, usize)> {
    if dims.len() != 4 || dims[1] != g.h || dims[2] != g.w || dims[3] != g.c {
        bail!("im2col: expected (B, {}, {}, {}), got {dims:?}", g.h, g.w, g.c);
    }
    let b = dims[0];
    let rl = g.k * g.k * g.c;
    let mut out = vec![0f32; b * g.ho * g.wo * rl];
    g.gather(b, rl, x, &mut out);
    Ok((out, b * g.ho * g.wo))
}

/// [`patches`] as a (gradient-free) op, for the fused backward.
#[derive(Debug, Clone, Copy)]
struct Patches(Geometry);

impl CustomOp1 for Patches {
    fn name(&self) -> &'static str {
        "hire-patches"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = self.0;
        let (out, rows) = patches(&g, f32_slice(s, l, "patches")?, l.dims())?;
        Ok((CpuStorage::F32(out), Shape::from((rows, g.k * g.k * g.c))))
    }
}

/// The adjoint of [`Patches`] (scatter-add of bias-free patch rows).
#[derive(Debug, Clone, Copy)]
struct Unpatches(Geometry);

impl CustomOp1 for Unpatches {
    fn name(&self) -> &'static str {
        "hire-unpatches"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = self.0;
        let cols = f32_slice(s, l, "unpatches")?;
        let dims = l.dims();
        let (per, rl) = (g.ho * g.wo, g.k * g.k * g.c);
        if dims.len() != 2 || dims[1] != rl || per == 0 || !dims[0].is_multiple_of(per) {
            bail!("unpatches: bad shape {dims:?}");
        }
        let b = dims[0] / per;
        let mut out = vec![0f32; b * g.h * g.w * g.c];
        g.scatter_add(b, rl, cols, &mut out);
        Ok((CpuStorage::F32(out), Shape::from((b, g.h, g.w, g.c))))
    }
}

/// `grad * (res > 0)`: ReLU's backward from its output, in one pass.
#[derive(Debug, Clone, Copy)]
struct ReluMask;

impl CustomOp2 for ReluMask {
    fn name(&self) -> &'static str {
        "hire-relu-mask"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let (g, y) = (f32_slice(s1, l1, "relu-mask")?, f32_slice(s2, l2, "relu-mask")?);
        if l1.dims() != l2.dims() {
            bail!("relu-mask: shapes differ {:?} {:?}", l1.dims(), l2.dims());
        }
        let out: Vec<f32> = g.iter().zip(y).map(|(&g, &y)| if y > 0.0 { g } else { 0.0 }).collect();
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }
}

/// `relu(T(x) @ m + b)` as one graph node (CPU, f32), with `T` the bias-free im2col of a
/// convolution (`Some(geometry)`, `x` NHWC) or the identity (`None`, a Linear with `x` `(R, K)`);
/// `m` is `(K, O)` (any strides), `b` `(O)`. The output is `(R, O)`.
///
/// Its backward is three matmul-sized steps (mask, `T(x)^T g`, `g m^T` + col2im) instead of
/// candle's per-op chain (matmul, broadcast add, relu), each of which allocates a zeroed
/// gradient and adds into it; the input gradient is skipped when `x` is not tracked.
#[derive(Debug, Clone, Copy)]
pub struct AffineRelu(pub Option<Geometry>);

impl CustomOp3 for AffineRelu {
    fn name(&self) -> &'static str {
        "hire-affine-relu"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (md, bias) = (l2.dims(), f32_slice(s3, l3, "affine-relu bias")?);
        if md.len() != 2 || bias.len() != md[1] {
            bail!("affine-relu: bad weight/bias shapes {md:?} {:?}", l3.dims());
        }
        let (k, o) = (md[0], md[1]);
        let y = match self.0 {
            Some(g) => {
                let (cols, r) = patches(&g, f32_slice(s1, l1, "affine-relu")?, l1.dims())?;
                if k != g.k * g.k * g.c {
                    bail!("affine-relu: weight rows {k} != patch length {}", g.k * g.k * g.c);
                }
                CpuStorage::F32(cols).matmul(s2, (1, r, o, k), &Layout::contiguous((r, k)), l2)?
            }
            None => {
                let xd = l1.dims();
                if xd.len() != 2 || xd[1] != k {
                    bail!("affine-relu: input {xd:?} does not match weight {md:?}");
                }
                s1.matmul(s2, (1, xd[0], o, k), l1, l2)?
            }
        };
        let CpuStorage::F32(mut y) = y else { bail!("affine-relu: only f32 is supported") };
        y.chunks_exact_mut(o).for_each(|row| row.iter_mut().zip(bias).for_each(|(v, b)| *v = (*v + b).max(0.0)));
        let r = y.len() / o;
        Ok((CpuStorage::F32(y), Shape::from((r, o))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        m: &Tensor,
        b: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let g = grad.contiguous()?.apply_op2_no_bwd(res, &ReluMask)?;
        let dm = if m.track_op() {
            let rows = match self.0 {
                Some(geo) => x.detach().contiguous()?.apply_op1_no_bwd(&Patches(geo))?,
                None => x.detach(),
            };
            Some(rows.t()?.matmul(&g)?)
        } else {
            None
        };
        // Column sums as a matmul: candle's dim-0 sum reduction is several times slower.
        let db = if b.track_op() {
            let ones = Tensor::ones((1, g.dim(0)?), g.dtype(), g.device())?;
            Some(ones.matmul(&g)?.reshape(b.dims())?)
        } else {
            None
        };
        let dx = if x.track_op() {
            let d = g.matmul(&m.detach().t()?)?;
            Some(match self.0 {
                Some(geo) => d.apply_op1_no_bwd(&Unpatches(geo))?,
                None => d,
            })
        } else {
            None
        };
        Ok((dx, dm, db))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A batch large enough to be cut in halves gives, on one worker and on two, what the images
    /// give one at a time (never cut): the same patches, and the same sums bit for bit.
    #[test]
    fn gather_and_scatter_in_halves_equal_one_image_at_a_time() {
        let g = Geometry { h: 32, w: 31, c: 16, k: 3, stride: 1, pad: 1, ho: 32, wo: 31 };
        let (batch, rl) = (6, g.row_len());
        let (per_x, per_rows) = (g.h * g.w * g.c, g.ho * g.wo * rl);
        assert!(g.halves(batch, rl).is_some(), "the case must be cut");
        let x: Vec<f32> = (0..batch * per_x).map(|i| ((i * 7919) % 1013) as f32 * 0.01 - 5.0).collect();
        let cols: Vec<f32> = (0..batch * per_rows).map(|i| ((i * 104_729) % 997) as f32 * 0.003 - 1.5).collect();
        let (mut rows_one, mut dx_one) = (vec![f32::NAN; batch * per_rows], vec![f32::NAN; batch * per_x]);
        for b in 0..batch {
            let rows = &mut rows_one[b * per_rows..(b + 1) * per_rows];
            g.gather(1, rl, &x[b * per_x..(b + 1) * per_x], rows);
            g.scatter_add(1, rl, &cols[b * per_rows..(b + 1) * per_rows], &mut dx_one[b * per_x..(b + 1) * per_x]);
        }
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        let two = crate::par::Workers::new(2).unwrap();
        for on_two in [false, true] {
            let (mut rows, mut dx) = (vec![f32::NAN; batch * per_rows], vec![f32::NAN; batch * per_x]);
            let mut work = || {
                g.gather(batch, rl, &x, &mut rows);
                g.scatter_add(batch, rl, &cols, &mut dx);
            };
            if on_two {
                two.run(work)
            } else {
                work()
            }
            // The bias column is not the gather's to write: it stays NaN in both.
            assert_eq!(bits(&rows), bits(&rows_one), "patches, two workers: {on_two}");
            assert_eq!(bits(&dx), bits(&dx_one), "sums, two workers: {on_two}");
        }
    }
}
