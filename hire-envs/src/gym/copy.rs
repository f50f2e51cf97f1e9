//! Copies of numpy batches into hire's channels-last buffers: a zero-copy borrow of the array,
//! then one memcpy where the layouts agree (or one transposing pass for channel-first stacks).

use hire_core::ObsData;
use numpy::{Element, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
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
    match dst {
        ObsData::U8(d) => typed_into::<u8>(src, layout, n, d, rows),
        ObsData::F32(d) => typed_into::<f32>(src, layout, n, d, rows),
    }
}

fn typed_into<T: Element + Copy>(
    src: &Bound<'_, PyAny>,
    layout: Layout,
    n: usize,
    dst: &mut [T],
    rows: Option<&[bool]>,
) -> PyResult<()> {
    let array = src.cast::<PyArrayDyn<T>>()?;
    let mut want = vec![n];
    want.extend(layout.python_shape());
    if array.shape() != want.as_slice() {
        return Err(PyValueError::new_err(format!("observations of shape {:?}, expected {want:?}", array.shape())));
    }
    let array = array.try_readonly()?;
    // Python arrays here are C-contiguous; a strided one is gathered once in logical order.
    let gathered: Vec<T>;
    let src = match array.as_slice() {
        Ok(s) => s,
        Err(_) => {
            gathered = array.as_array().iter().copied().collect();
            &gathered
        }
    };
    let len = layout.len();
    let wanted = |i: usize| rows.is_none_or(|r| r.get(i).copied().unwrap_or(false));
    match (layout, rows) {
        (Layout::Hwc { .. } | Layout::Vec { .. }, None) => dst.copy_from_slice(src),
        (Layout::Hwc { .. } | Layout::Vec { .. }, Some(_)) => {
            for i in (0..n).filter(|&i| wanted(i)) {
                dst[i * len..(i + 1) * len].copy_from_slice(&src[i * len..(i + 1) * len]);
            }
        }
        (Layout::Chw { h, w, c }, _) => {
            for i in (0..n).filter(|&i| wanted(i)) {
                chw_to_hwc(&src[i * len..(i + 1) * len], &mut dst[i * len..(i + 1) * len], h * w, c);
            }
        }
    }
    Ok(())
}

/// One observation from `C x (H*W)` planes to `(H*W) x C` pixels.
fn chw_to_hwc<T: Copy>(src: &[T], dst: &mut [T], hw: usize, c: usize) {
    for (ch, plane) in src.chunks_exact(hw).enumerate().take(c) {
        for (p, &v) in plane.iter().enumerate() {
            dst[p * c + ch] = v;
        }
    }
}

/// Copies a bool array of the right length.
pub fn bools_into(src: &[bool], dst: &mut [bool]) -> PyResult<()> {
    if src.len() != dst.len() {
        return Err(PyValueError::new_err(format!("{} flags for {} envs", src.len(), dst.len())));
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
    }
}
