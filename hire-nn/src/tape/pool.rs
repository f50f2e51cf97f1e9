//! The tape's buffers: a pool of reusable f32 vectors, and the f32 view of a CPU tensor.

use std::sync::Mutex;

use candle_core::{CpuStorage, Result, Storage, Tensor, bail};

/// Reusable f32 buffers. Every use overwrites what it reads back (patches write their zero
/// padding, col2im and max-pool gradients clear their buffer first), so stale contents are fine.
#[derive(Default)]
pub(crate) struct Pool(Mutex<Vec<Vec<f32>>>);

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Pool")
    }
}

impl Pool {
    /// A buffer of length `n`: the smallest pooled one that fits, else a new one.
    pub(super) fn take(&self, n: usize) -> Vec<f32> {
        let mut bufs = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let best = bufs.iter().enumerate().filter(|(_, b)| b.capacity() >= n).min_by_key(|(_, b)| b.capacity());
        let mut v = match best {
            Some((i, _)) => bufs.swap_remove(i),
            None => Vec::new(),
        };
        v.resize(n, 0.0);
        v
    }

    pub(super) fn put(&self, v: Vec<f32>) {
        if v.capacity() > 0 {
            self.0.lock().unwrap_or_else(|e| e.into_inner()).push(v);
        }
    }
}

/// Run `f` on the contiguous f32 contents of a CPU tensor.
pub(super) fn with_f32<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Result<R> {
    let (s, l) = t.storage_and_layout();
    let Some((start, end)) = l.contiguous_offsets() else { bail!("tape: tensor must be contiguous") };
    match &*s {
        Storage::Cpu(CpuStorage::F32(v)) => Ok(f(&v[start..end])),
        _ => bail!("tape: only CPU f32 tensors are supported"),
    }
}
