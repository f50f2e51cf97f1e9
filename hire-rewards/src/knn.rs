//! Nearest-neighbour helpers shared by RE3 and the episodic pseudo-counts.
//!
//! Distances are found in two passes: a matrix product `||q||^2 + ||c||^2 - 2 q c^T` ranks the
//! candidates (fast, but f32 cancellation makes a duplicate's distance ~1e-2 instead of 0), then the
//! selected `k` are recomputed exactly from the rows (`k * L` work per query).

/// Squared Euclidean distance, computed directly (the oracle and the exact recomputation).
pub fn sq_dist(a: &[f32], b: &[f32]) -> f32 {
    // Four accumulators let the compiler vectorise without reassociating a single sum.
    let mut acc = [0.0f32; 4];
    let (ca, ra) = a.as_chunks::<4>();
    let (cb, rb) = b.as_chunks::<4>();
    for (x, y) in ca.iter().zip(cb) {
        for j in 0..4 {
            let d = x[j] - y[j];
            acc[j] += d * d;
        }
    }
    let tail: f32 = ra.iter().zip(rb).map(|(x, y)| (x - y) * (x - y)).sum();
    acc.iter().sum::<f32>() + tail
}

/// Squared norm of every `dim`-row of `x`.
pub fn row_sq_norms(x: &[f32], dim: usize) -> Vec<f32> {
    if dim == 0 {
        return vec![0.0; 0];
    }
    x.chunks_exact(dim).map(|r| r.iter().map(|v| v * v).sum()).collect()
}

/// Indices of the `k` smallest finite values of `scores` (fewer when fewer are finite), unordered.
///
/// `scratch` is reused between calls to avoid an allocation per query.
pub fn k_smallest(scores: &[f32], k: usize, scratch: &mut Vec<(f32, u32)>) -> usize {
    scratch.clear();
    scratch.extend(scores.iter().enumerate().filter(|(_, s)| s.is_finite()).map(|(j, &s)| (s, j as u32)));
    let k = k.min(scratch.len());
    if k > 0 && k < scratch.len() {
        scratch.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
    }
    scratch.truncate(k);
    k
}

/// Brute force: the `k` smallest exact squared distances from `q` to the rows of `cands`
/// (`dim`-wide), skipping row `skip`; sorted ascending. The test oracle for both users.
pub fn brute_force_k_sq(q: &[f32], cands: &[f32], dim: usize, skip: Option<usize>, k: usize) -> Vec<f32> {
    let mut d: Vec<f32> =
        cands.chunks_exact(dim).enumerate().filter(|(j, _)| Some(*j) != skip).map(|(_, c)| sq_dist(q, c)).collect();
    d.sort_by(f32::total_cmp);
    d.truncate(k);
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn k_smallest_picks_the_smallest_and_skips_infinite() {
        let s = [5.0, 1.0, f32::INFINITY, 3.0, 0.5, 2.0];
        let mut scratch = Vec::new();
        let k = k_smallest(&s, 3, &mut scratch);
        assert_eq!(k, 3);
        let mut idx: Vec<u32> = scratch.iter().map(|p| p.1).collect();
        idx.sort();
        assert_eq!(idx, vec![1, 4, 5]);
        assert_eq!(k_smallest(&s, 10, &mut scratch), 5);
        assert_eq!(k_smallest(&[f32::INFINITY], 2, &mut scratch), 0);
    }

    #[test]
    fn sq_dist_matches_naive() {
        let a: Vec<f32> = (0..13).map(|i| i as f32 * 0.3).collect();
        let b: Vec<f32> = (0..13).map(|i| (i * i) as f32 * 0.01).collect();
        let naive: f32 = a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum();
        assert!((sq_dist(&a, &b) - naive).abs() < 1e-4);
    }
}
