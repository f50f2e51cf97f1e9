//! The four fusion strategies of HIRE (paper Table 1), registered with hire-core's registry.
//!
//! | code | strategy  | `I_t` |
//! |------|-----------|-------|
//! | S    | Summation | `sum_i w_i * I^i_t` |
//! | P    | Product   | `prod_i I^i_t` |
//! | C    | Cycle     | `I^{(t mod n)}_t`, `t` the global time step of the row |
//! | M    | Maximum   | `max_i I^i_t` |
//!
//! All four are computed in f64 and saturated to the finite f32 range, so finite inputs never give
//! NaN or Inf (a product of large rewards would otherwise overflow).

use hire_core::{Error, Fusion, FusionEntry, Result, RewardMatrix};

fn check(inputs: &[&RewardMatrix], weights: &[f32]) -> Result<(usize, usize)> {
    let first = inputs.first().ok_or_else(|| Error::Invalid("a fusion needs at least one input".into()))?;
    let (t, n) = (first.steps, first.envs);
    if let Some(bad) = inputs.iter().find(|m| m.steps != t || m.envs != n) {
        return Err(Error::Invalid(format!("fusion inputs differ in shape: {t}x{n} and {}x{}", bad.steps, bad.envs)));
    }
    if weights.len() != inputs.len() {
        return Err(Error::Invalid(format!("{} weights for {} fusion inputs", weights.len(), inputs.len())));
    }
    Ok((t, n))
}

/// Saturate an f64 into the finite f32 range.
fn finite(x: f64) -> f32 {
    if x.is_nan() { 0.0 } else { x.clamp(f32::MIN as f64, f32::MAX as f64) as f32 }
}

/// Element-wise fold over the inputs.
fn elementwise(inputs: &[&RewardMatrix], init: f64, f: impl Fn(f64, usize, f64) -> f64) -> RewardMatrix {
    let (t, n) = (inputs[0].steps, inputs[0].envs);
    let data = (0..t * n)
        .map(|k| finite(inputs.iter().enumerate().fold(init, |acc, (i, m)| f(acc, i, m.data[k] as f64))))
        .collect();
    RewardMatrix { steps: t, envs: n, data }
}

/// Summation: `I_t = sum_i w_i * I^i_t`.
#[derive(Debug, Default, Clone, Copy)]
pub struct Summation;

impl Fusion for Summation {
    fn fuse(&self, inputs: &[&RewardMatrix], weights: &[f32], _t0: u64) -> Result<RewardMatrix> {
        check(inputs, weights)?;
        Ok(elementwise(inputs, 0.0, |acc, i, x| acc + weights[i] as f64 * x))
    }
}

/// Product: `I_t = prod_i I^i_t` (weights do not apply).
#[derive(Debug, Default, Clone, Copy)]
pub struct Product;

impl Fusion for Product {
    fn fuse(&self, inputs: &[&RewardMatrix], weights: &[f32], _t0: u64) -> Result<RewardMatrix> {
        check(inputs, weights)?;
        Ok(elementwise(inputs, 1.0, |acc, _, x| acc * x))
    }
}

/// Cycle: `I_t = I^i_t` with `i = t mod n`, `t` the global time step of the row (all envs share `i`).
#[derive(Debug, Default, Clone, Copy)]
pub struct Cycle;

impl Fusion for Cycle {
    fn fuse(&self, inputs: &[&RewardMatrix], weights: &[f32], t0: u64) -> Result<RewardMatrix> {
        let (t, n) = check(inputs, weights)?;
        let k = inputs.len() as u64;
        let mut data = Vec::with_capacity(t * n);
        for row in 0..t {
            let pick = ((t0 + row as u64) % k) as usize;
            data.extend_from_slice(inputs[pick].row(row));
        }
        Ok(RewardMatrix { steps: t, envs: n, data })
    }
}

/// Maximum: `I_t = max_i I^i_t`.
#[derive(Debug, Default, Clone, Copy)]
pub struct Maximum;

impl Fusion for Maximum {
    fn fuse(&self, inputs: &[&RewardMatrix], weights: &[f32], _t0: u64) -> Result<RewardMatrix> {
        check(inputs, weights)?;
        Ok(elementwise(inputs, f64::NEG_INFINITY, |acc, _, x| acc.max(x)))
    }
}

hire_core::inventory::submit! {
    FusionEntry { code: "S", name: "summation", summary: "weighted sum of the rewards, w_i = 1 unless given", crate_name: env!("CARGO_PKG_NAME"), takes_weights: true, build: || Box::new(Summation) }
}
hire_core::inventory::submit! {
    FusionEntry { code: "P", name: "product", summary: "product of the rewards (NGU-style multiplicative bonus)", crate_name: env!("CARGO_PKG_NAME"), takes_weights: false, build: || Box::new(Product) }
}
hire_core::inventory::submit! {
    FusionEntry { code: "C", name: "cycle", summary: "one reward at a time, i = t mod n over global time steps", crate_name: env!("CARGO_PKG_NAME"), takes_weights: false, build: || Box::new(Cycle) }
}
hire_core::inventory::submit! {
    FusionEntry { code: "M", name: "maximum", summary: "the largest reward at each step", crate_name: env!("CARGO_PKG_NAME"), takes_weights: false, build: || Box::new(Maximum) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(t: usize, n: usize, v: &[f32]) -> RewardMatrix {
        RewardMatrix::from_vec(t, n, v.to_vec()).unwrap()
    }

    #[test]
    fn summation_weights_by_hand() {
        let a = m(2, 2, &[1.0, 2.0, 3.0, 4.0]);
        let b = m(2, 2, &[10.0, 0.0, -1.0, 0.5]);
        let out = Summation.fuse(&[&a, &b], &[0.7, 0.3], 0).unwrap();
        let want = [0.7 + 3.0, 1.4, 2.1 - 0.3, 2.8 + 0.15];
        for (o, w) in out.data.iter().zip(want) {
            assert!((o - w).abs() < 1e-6, "{o} vs {w}");
        }
        assert_eq!(Summation.fuse(&[&a, &b], &[1.0, 1.0], 0).unwrap().data, vec![11.0, 2.0, 2.0, 4.5]);
    }

    #[test]
    fn product_by_hand_and_saturates() {
        let a = m(1, 3, &[2.0, 0.0, -1.5]);
        let b = m(1, 3, &[3.0, 9.0, 2.0]);
        let c = m(1, 3, &[0.5, 1.0, 1.0]);
        assert_eq!(Product.fuse(&[&a, &b, &c], &[1.0; 3], 0).unwrap().data, vec![3.0, 0.0, -3.0]);
        let big = m(1, 1, &[1e30]);
        let out = Product.fuse(&[&big, &big], &[1.0; 2], 0).unwrap();
        assert_eq!(out.data[0], f32::MAX);
    }

    #[test]
    fn cycle_uses_global_time_step() {
        // Three rewards, rows are global steps 7, 8, 9, 10: 7 % 3 = 1, then 2, 0, 1.
        let a = m(4, 2, &[0.0; 8]);
        let b = m(4, 2, &[1.0; 8]);
        let c = m(4, 2, &[2.0; 8]);
        let out = Cycle.fuse(&[&a, &b, &c], &[1.0; 3], 7).unwrap();
        assert_eq!(out.data, vec![1.0, 1.0, 2.0, 2.0, 0.0, 0.0, 1.0, 1.0]);
        // With t0 = 0 the first row takes the first reward.
        assert_eq!(Cycle.fuse(&[&a, &b, &c], &[1.0; 3], 0).unwrap().row(0), &[0.0, 0.0]);
    }

    #[test]
    fn maximum_by_hand() {
        let a = m(1, 3, &[1.0, -5.0, 0.2]);
        let b = m(1, 3, &[0.5, -2.0, 0.3]);
        assert_eq!(Maximum.fuse(&[&a, &b], &[1.0; 2], 0).unwrap().data, vec![1.0, -2.0, 0.3]);
    }

    #[test]
    fn single_input_is_identity_for_every_strategy() {
        let a = m(2, 1, &[0.25, 4.0]);
        for f in [&Summation as &dyn Fusion, &Product, &Cycle, &Maximum] {
            assert_eq!(f.fuse(&[&a], &[1.0], 3).unwrap().data, a.data);
        }
    }

    #[test]
    fn shape_mismatch_and_empty_are_errors() {
        let a = m(1, 2, &[1.0, 2.0]);
        let b = m(2, 1, &[1.0, 2.0]);
        assert!(Summation.fuse(&[&a, &b], &[1.0, 1.0], 0).is_err());
        assert!(Maximum.fuse(&[], &[], 0).is_err());
        assert!(Summation.fuse(&[&a], &[1.0, 2.0], 0).is_err());
    }

    #[test]
    fn finite_inputs_give_finite_outputs() {
        let extremes = [f32::MAX, f32::MIN, 0.0, -0.0, 1e-38, 3.0];
        let a = m(1, 6, &extremes);
        let mut rev = extremes;
        rev.reverse();
        let b = m(1, 6, &rev);
        for f in [&Summation as &dyn Fusion, &Product, &Cycle, &Maximum] {
            let out = f.fuse(&[&a, &b, &a], &[2.0, 2.0, 2.0], 1).unwrap();
            assert!(out.is_finite());
        }
    }

    #[test]
    fn all_four_are_registered() {
        for code in ["S", "P", "C", "M"] {
            assert!(hire_core::registry::find_fusion(code).is_some(), "{code}");
        }
        assert!(hire_core::registry::find_fusion("cycle").unwrap().code == "C");
        hire_core::registry::validate().unwrap();
    }
}
