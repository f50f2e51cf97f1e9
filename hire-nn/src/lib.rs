//! hire-nn: candle building blocks shared by hire's intrinsic rewards and its PPO.
//!
//! hire-core stays framework-free; everything that needs tensors and shares weights, optimisers or
//! encoders lives here:
//! - [`device`] and [`HireResultExt`] (candle errors become one-line [`hire_core::Error::Backend`]),
//! - seeded initialisation ([`init`]: orthogonal via Householder QR, the library's "default"),
//!   because candle's CPU RNG cannot be seeded,
//! - layers registered under stable names in a [`candle_nn::VarMap`] ([`layers::Builder`]), so
//!   `VarMap::save`/`load` round-trips through safetensors,
//! - observation encoders for every preset ([`encoder`]), with the MiniGrid convolutions written
//!   as im2col + matmul (candle's conv2d backward is the CPU bottleneck),
//! - [`tape`]: the encoders' forward and backward written out on CPU (candle's graph costs as
//!   much as the arithmetic for these small networks), with candle's graph as the oracle,
//! - [`optim::Adam`] (torch semantics, serialisable moments) and global gradient-norm clipping.
//!
//! # Threads
//! `RAYON_NUM_THREADS` is read in two places: candle's matmul and the [`tape`]'s GEMM read it on
//! every call (`candle_core::utils::get_num_threads`; 1 means single-threaded, no pool at all),
//! and with more than one the work runs on rayon's global pool, which rayon sizes from the same
//! variable once, when it is first used. So set it before any tensor work and leave it. On the
//! 2-core CI machines run with `RAYON_NUM_THREADS=1` (more threads make candle slower when the
//! other core is busy).

pub mod encoder;
pub mod im2col;
pub mod init;
pub mod layers;
pub mod obs;
pub mod optim;
pub mod tape;

pub use encoder::{Encoder, EncoderKind};
pub use init::Init;
pub use layers::{Builder, Conv2d, Linear};
pub use obs::obs_to_tensor;
pub use optim::{Adam, AdamConfig, clip_grad_norm, sorted_vars};
pub use tape::Tape;

/// Ask the C allocator to keep freed memory for reuse (call once, at the start of a program).
///
/// Why: glibc serves blocks over its mmap threshold with fresh mappings and trims the heap top
/// when it is freed, so each minibatch's multi-megabyte tensors come back as new pages that the
/// kernel must fault in and zero (5-10% of a PPO update here). This raises the mmap threshold to
/// its 32 MiB maximum and the trim threshold to 1 GiB; the cost is that up to that much freed
/// memory stays with the process. A no-op off glibc.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[allow(unsafe_code)]
    {
        // glibc's <malloc.h>: int mallopt(int param, int value).
        unsafe extern "C" {
            fn mallopt(param: i32, value: i32) -> i32;
        }
        const M_TRIM_THRESHOLD: i32 = -1;
        const M_MMAP_THRESHOLD: i32 = -3;
        // SAFETY: mallopt only changes allocator tuning; both values are in glibc's valid ranges.
        unsafe {
            mallopt(M_MMAP_THRESHOLD, 32 << 20);
            mallopt(M_TRIM_THRESHOLD, 1 << 30);
        }
    }
}

/// The candle device for a hire device.
///
/// `Cuda` works only when candle was built with its `cuda` feature; otherwise the error says so.
pub fn device(d: hire_core::Device) -> hire_core::Result<candle_core::Device> {
    match d {
        hire_core::Device::Cpu => Ok(candle_core::Device::Cpu),
        hire_core::Device::Cuda(i) => candle_core::Device::new_cuda(i)
            .map_err(|e| hire_core::Error::Backend(format!("cannot open CUDA device {i}: {}", one_line(&e)))),
    }
}

/// Convert a candle error into hire's one-line backend error.
pub fn candle_error(e: candle_core::Error) -> hire_core::Error {
    hire_core::Error::Backend(format!("candle: {}", one_line(&e)))
}

/// First line of an error's display (candle errors may carry a multi-line backtrace).
fn one_line(e: &impl std::fmt::Display) -> String {
    e.to_string().lines().next().unwrap_or_default().trim().to_string()
}

/// `.hire()` on candle results: `tensor_op().hire()?` inside functions returning `hire_core::Result`.
pub trait HireResultExt<T> {
    fn hire(self) -> hire_core::Result<T>;
}

impl<T> HireResultExt<T> for candle_core::Result<T> {
    fn hire(self) -> hire_core::Result<T> {
        self.map_err(candle_error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candle_errors_become_one_line_backend_errors() {
        let t = candle_core::Tensor::zeros((2, 3), candle_core::DType::F32, &candle_core::Device::Cpu).unwrap();
        let e = t.reshape((4, 4)).hire().unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, hire_core::Error::Backend(_)));
        assert!(msg.starts_with("candle: "), "{msg}");
        assert!(!msg.contains('\n'), "{msg}");
        assert!(device(hire_core::Device::Cpu).unwrap().is_cpu());
    }
}
