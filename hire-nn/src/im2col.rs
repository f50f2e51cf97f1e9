//! im2col / col2im as candle custom ops on CPU (NHWC, f32).
//!
//! A convolution becomes `im2col(x) @ W`: the forward gathers each output position's `k x k x C`
//! patch into one row (plus a trailing 1 so the bias rides in the matmul), and the backward
//! scatters the row gradients back (col2im). Everything else is matmul, whose backward is cheap
//! in candle, unlike its conv2d backward (conv_transpose2d and a batch-as-channel conv2d) and
//! unlike `narrow`+`cat` patch gathering (non-contiguous copies and zero-padded adds).

use candle_core::{CpuStorage, CustomOp1, Layout, Result, Shape, Tensor, bail};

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

    /// Visit every (patch row offset, input offset) pair of `C` contiguous values.
    fn for_each(&self, batch: usize, mut f: impl FnMut(usize, usize)) {
        let g = *self;
        let rl = g.row_len();
        for b in 0..batch {
            for oy in 0..g.ho {
                for ox in 0..g.wo {
                    let row = ((b * g.ho + oy) * g.wo + ox) * rl;
                    for dy in 0..g.k {
                        let iy = (oy * g.stride + dy) as isize - g.pad as isize;
                        if iy < 0 || iy >= g.h as isize {
                            continue;
                        }
                        for dx in 0..g.k {
                            let ix = (ox * g.stride + dx) as isize - g.pad as isize;
                            if ix < 0 || ix >= g.w as isize {
                                continue;
                            }
                            let src = ((b * g.h + iy as usize) * g.w + ix as usize) * g.c;
                            f(row + (dy * g.k + dx) * g.c, src);
                        }
                    }
                }
            }
        }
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
        g.for_each(b, |dst, src| out[dst..dst + g.c].copy_from_slice(&x[src..src + g.c]));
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
        g.for_each(b, |src, dst| {
            out[dst..dst + g.c].iter_mut().zip(&cols[src..src + g.c]).for_each(|(o, v)| *o += v);
        });
        Ok((CpuStorage::F32(out), Shape::from((b, g.h, g.w, g.c))))
    }
}
