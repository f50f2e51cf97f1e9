//! The activations of the tape's layers and their loops: `act(y + bias)` forward and `act'(y)`
//! backward in plain f32 code the compiler vectorises (the AVX-512 and AVX2 entry points that run
//! these loops 16 and 8 lanes wide are in [`super::gemm`]).

/// Activation after a layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Act {
    Relu,
    /// ELU with alpha 1.
    Elu,
    Identity,
}

/// `e^x` for `x <= 0` in plain f32 arithmetic, so loops over it vectorise (libm's `expf` is one
/// scalar call per element, a tenth of an ICM update with ELU encoders). `x = n ln 2 + r` with
/// `|r| <= ln 2 / 2`, Cephes' degree-6 polynomial for `e^r`, and `2^n` built in the exponent bits;
/// within 2e-7 relative of `exp` (tested). Inputs below -87 give `e^-87`, far under f32 ELU's
/// resolution of `e^x - 1`.
#[inline(always)]
pub(super) fn exp_nonpos(x: f32) -> f32 {
    let x = x.max(-87.0);
    // Round to nearest with the 1.5 * 2^23 trick: `f32::round` is a libm call without SSE4.1.
    const SHIFT: f32 = 12_582_912.0;
    let t = x * std::f32::consts::LOG2_E + SHIFT;
    let n = t - SHIFT;
    let r = x - n * 0.693_359_4 - n * -2.121_944_4e-4;
    let mut p = 1.987_569_1e-4f32;
    p = p * r + 1.398_2e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 0.5;
    let e = p * r * r + r + 1.0;
    // n sits in the low mantissa bits of t (its ulp is 1): 2^n without a float-to-int cast,
    // which would keep the loop scalar.
    let n_bits = t.to_bits().wrapping_sub(SHIFT.to_bits());
    e * f32::from_bits(n_bits.wrapping_add(127) << 23)
}

#[inline(always)]
pub(super) fn bias_act_plain(y: &mut [f32], bias: &[f32], act: Act) {
    for row in y.chunks_exact_mut(bias.len()) {
        match act {
            Act::Relu => row.iter_mut().zip(bias).for_each(|(v, b)| *v = (*v + b).max(0.0)),
            // exp(x) - 1 as candle computes it (the exp branch-free, so the loop vectorises).
            Act::Elu => row.iter_mut().zip(bias).for_each(|(v, b)| {
                let x = *v + b;
                let e = exp_nonpos(x.min(0.0)) - 1.0;
                *v = if x < 0.0 { e } else { x };
            }),
            Act::Identity => row.iter_mut().zip(bias).for_each(|(v, b)| *v += b),
        }
    }
}

#[inline(always)]
pub(super) fn act_backward_plain(g: &mut [f32], y: &[f32], act: Act, cols: usize) -> Vec<f32> {
    let mut db = vec![0f32; cols];
    for (gr, yr) in g.chunks_exact_mut(cols).zip(y.chunks_exact(cols)) {
        for ((g, &y), d) in gr.iter_mut().zip(yr).zip(db.iter_mut()) {
            *g = match act {
                Act::Relu if y <= 0.0 => 0.0,
                Act::Elu if y < 0.0 => *g * (y + 1.0),
                _ => *g,
            };
            *d += *g;
        }
    }
    db
}
