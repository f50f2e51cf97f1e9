//! Copies of numpy batches into hire's channels-last buffers: a zero-copy borrow of the array,
//! then one memcpy where the layouts agree (or one transposing pass for channel-first stacks).

use hire_core::ObsData;
use hire_core::space::ObsDtype;
use numpy::{Element, PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// How one env's observation is laid out on the Python side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// `H x W x C` images, already hire's layout.
    Hwc { h: usize, w: usize, c: usize },
    /// `C x H x W` (ALE's frame stack), transposed to `H x W x C`.
    Chw { h: usize, w: usize, c: usize },
    /// Flat vectors.
    Vec { len: usize },
}

impl Layout {
    pub fn new(kind: &str, shape: &[usize]) -> PyResult<Self> {
        match (kind, shape) {
            ("hwc", &[h, w, c]) => Ok(Layout::Hwc { h, w, c }),
            ("chw", &[c, h, w]) => Ok(Layout::Chw { h, w, c }),
            ("vec", &[len]) => Ok(Layout::Vec { len }),
            _ => Err(PyValueError::new_err(format!("unsupported observation layout {kind} {shape:?}"))),
        }
    }

    fn python_shape(self) -> Vec<usize> {
        match self {
            Layout::Hwc { h, w, c } => vec![h, w, c],
            Layout::Chw { h, w, c } => vec![c, h, w],
            Layout::Vec { len } => vec![len],
        }
    }

    fn len(self) -> usize {
        self.python_shape().iter().product()
    }
}

/// Copies the `N x ...` array `src` into `dst` (all rows, or only those where `rows` is true).
pub fn obs_into(
    src: &Bound<'_, PyAny>,
    layout: Layout,
    n: usize,
    dst: &mut ObsData,
    rows: Option<&[bool]>,
) -> PyResult<()> {
    let len = layout.len();
    let wanted = |i: usize| rows.is_none_or(|r| r.get(i).copied().unwrap_or(false));
    let mut want = vec![n];
    want.extend(layout.python_shape());
    match dst {
        ObsData::U8(d) => with_slice::<u8>(src, &want, |s| copy_rows(s, d, layout, len, n, wanted)),
        ObsData::F32(d) => with_slice::<f32>(src, &want, |s| copy_rows(s, d, layout, len, n, wanted)),
    }
}

/// Copies one env's observation (no batch axis) into row `i` of `dst`.
pub fn row_into(src: &Bound<'_, PyAny>, layout: Layout, dst: &mut ObsData, i: usize) -> PyResult<()> {
    let len = layout.len();
    let mut want = vec![1];
    want.extend(layout.python_shape());
    let src = src.call_method1("reshape", (want.clone(),))?;
    let rows = |r: usize| r == 0;
    match dst {
        ObsData::U8(d) => {
            with_slice::<u8>(&src, &want, |s| copy_rows(s, &mut d[i * len..(i + 1) * len], layout, len, 1, rows))
        }
        ObsData::F32(d) => {
            with_slice::<f32>(&src, &want, |s| copy_rows(s, &mut d[i * len..(i + 1) * len], layout, len, 1, rows))
        }
    }
}

/// Whether `src` is already a `N x ...` array of `dtype` (else Gymnasium obs go through `cast`).
pub fn is_batch_of(src: &Bound<'_, PyAny>, dtype: ObsDtype, n: usize) -> PyResult<bool> {
    let ok = match dtype {
        ObsDtype::U8 => src.cast::<PyArrayDyn<u8>>().is_ok_and(|a| a.ndim() == 4 && a.shape()[0] == n),
        ObsDtype::F32 => src.cast::<PyArrayDyn<f32>>().is_ok_and(|a| a.ndim() == 2 && a.shape()[0] == n),
    };
    Ok(ok)
}

/// Borrows `src` as a `T` array of shape `want` and hands its elements, in C order, to `f`.
fn with_slice<T: Element + Copy>(src: &Bound<'_, PyAny>, want: &[usize], f: impl FnOnce(&[T])) -> PyResult<()> {
    let array = src.cast::<PyArrayDyn<T>>()?;
    if array.shape() != want {
        return Err(PyValueError::new_err(format!("observations of shape {:?}, expected {want:?}", array.shape())));
    }
    let array = array.try_readonly()?;
    match array.as_slice() {
        Ok(s) => f(s),
        // Arrays from these packages are C-contiguous; a strided one is gathered once.
        Err(_) => f(&array.as_array().iter().copied().collect::<Vec<_>>()),
    }
    Ok(())
}

fn copy_rows<T: Copy>(src: &[T], dst: &mut [T], layout: Layout, len: usize, n: usize, wanted: impl Fn(usize) -> bool) {
    match layout {
        Layout::Hwc { .. } | Layout::Vec { .. } => {
            if (0..n).all(&wanted) {
                dst.copy_from_slice(src);
            } else {
                for i in (0..n).filter(|&i| wanted(i)) {
                    dst[i * len..(i + 1) * len].copy_from_slice(&src[i * len..(i + 1) * len]);
                }
            }
        }
        Layout::Chw { h, w, c } => {
            for i in (0..n).filter(|&i| wanted(i)) {
                chw_to_hwc(&src[i * len..(i + 1) * len], &mut dst[i * len..(i + 1) * len], h * w, c);
            }
        }
    }
}

/// Reads a length-`dst.len()` reward array of float32, float64 or an integer type.
pub fn f32s_into(src: &Bound<'_, PyAny>, dst: &mut [f32]) -> PyResult<()> {
    fn read<T: Element + Copy>(src: &Bound<'_, PyAny>, dst: &mut [f32], conv: fn(T) -> f32) -> Option<PyResult<()>> {
        let array = src.cast::<PyArray1<T>>().ok()?;
        Some((|| {
            let array = array.try_readonly()?;
            let s = array.as_slice()?;
            if s.len() != dst.len() {
                return Err(PyValueError::new_err(format!("{} rewards for {} envs", s.len(), dst.len())));
            }
            dst.iter_mut().zip(s).for_each(|(d, &v)| *d = conv(v));
            Ok(())
        })())
    }
    read::<f32>(src, dst, |v| v)
        .or_else(|| read::<f64>(src, dst, |v| v as f32))
        .or_else(|| read::<i32>(src, dst, |v| v as f32))
        .or_else(|| read::<i64>(src, dst, |v| v as f32))
        .unwrap_or_else(|| Err(PyValueError::new_err("rewards are not a 1-d float or int array")))
}

/// One observation from `C x (H*W)` planes to `(H*W) x C` pixels: sequential writes, `C`
/// sequential read streams, and no index arithmetic in the 4-frame case (ALE) so it vectorises.
fn chw_to_hwc<T: Copy>(src: &[T], dst: &mut [T], hw: usize, c: usize) {
    if c == 4 {
        let (p0, rest) = src.split_at(hw);
        let (p1, rest) = rest.split_at(hw);
        let (p2, p3) = rest.split_at(hw);
        let planes = p0.iter().zip(p1).zip(p2).zip(&p3[..hw]);
        for (px, (((&a, &b), &c), &d)) in dst.chunks_exact_mut(4).zip(planes) {
            px.copy_from_slice(&[a, b, c, d]);
        }
        return;
    }
    for (p, px) in dst.chunks_exact_mut(c).take(hw).enumerate() {
        for (ch, v) in px.iter_mut().enumerate() {
            *v = src[ch * hw + p];
        }
    }
}

/// Copies a flag / lives array of the right length.
pub fn same_len_into<T: Copy>(src: &[T], dst: &mut [T]) -> PyResult<()> {
    if src.len() != dst.len() {
        return Err(PyValueError::new_err(format!("{} values for {} envs", src.len(), dst.len())));
    }
    dst.copy_from_slice(src);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::chw_to_hwc;

    #[test]
    fn transposes_planes_to_pixels() {
        // 2 channels of 3 pixels.
        let src = [1, 2, 3, 10, 20, 30];
        let mut dst = [0; 6];
        chw_to_hwc(&src, &mut dst, 3, 2);
        assert_eq!(dst, [1, 10, 2, 20, 3, 30]);
        // The 4-plane fast path agrees with the general one.
        let src: Vec<u8> = (0..20).collect();
        let mut dst = [0; 20];
        chw_to_hwc(&src, &mut dst, 5, 4);
        assert_eq!(dst[..8], [0, 5, 10, 15, 1, 6, 11, 16]);
        assert_eq!(dst[16..], [4, 9, 14, 19]);
    }
}
