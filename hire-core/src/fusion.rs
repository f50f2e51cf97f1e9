//! Fusion strategies: n reward matrices in, one out.

use crate::error::Result;
use crate::rollout::RewardMatrix;

/// A fusion strategy `f(I_1..I_n)`.
pub trait Fusion: Send + Sync {
    /// Fuse `inputs` (all `T x N`, n >= 1). `weights` has one entry per input (1.0 unless the spec
    /// gave weights). Row `t` of the matrices is global time step `t0 + t`.
    fn fuse(&self, inputs: &[&RewardMatrix], weights: &[f32], t0: u64) -> Result<RewardMatrix>;
}

/// A registered fusion strategy.
#[derive(Debug)]
pub struct FusionEntry {
    /// One-letter code (`S`, `P`, `C`, `M`), unique.
    pub code: &'static str,
    /// Lower-case full name (`summation`), unique.
    pub name: &'static str,
    pub summary: &'static str,
    pub crate_name: &'static str,
    /// Only Summation takes weights in the spec language.
    pub takes_weights: bool,
    pub build: fn() -> Box<dyn Fusion>,
}

inventory::collect!(FusionEntry);
