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
//! - [`optim::Adam`] (torch semantics, serialisable moments) and global gradient-norm clipping,
//! - [`par`]: the worker pool a trainer runs on, and the fork-join the tape's GEMMs use.
//!
//! # Threads
//! `RAYON_NUM_THREADS` is read in two places: candle's matmul and the [`tape`]'s GEMM read it on
//! every call (`candle_core::utils::get_num_threads`; 1 means single-threaded, no pool at all),
//! and with more than one the work runs on rayon's global pool, which rayon sizes from the same
//! variable once, when it is first used. So set it before any tensor work and leave it. On the
//! 2-core CI machines run with `RAYON_NUM_THREADS=1` (more threads make candle slower when the
//! other core is busy).
//!
//! Parallelism comes instead from [`par`]: a trainer runs on a pool of its own workers, and the
//! tape cuts each large GEMM into two halves that an idle worker may take (by shape only, so the
//! bits do not depend on the number of workers).

mod alloc;
mod backend;
pub mod encoder;
pub mod im2col;
pub mod init;
pub mod layers;
pub mod obs;
pub mod optim;
pub mod par;
pub mod tape;

pub use alloc::keep_freed_memory;
pub use backend::{HireResultExt, candle_error, device};
pub use encoder::{Encoder, EncoderChoice, EncoderKind};
pub use init::{Init, InitKind};
pub use layers::{Builder, Conv2d, Linear};
pub use obs::obs_to_tensor;
pub use optim::{Adam, AdamConfig, clip_grad_norm, sorted_vars};
pub use tape::Tape;
