//! The statistics against values worked out by hand and a brute-force bootstrap.

use hire_report::stats::{
    ScoreMatrix, aggregate_intervals, median, percentile, std_err, stratified_bootstrap, trim_mean,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

/// 3 runs x 3 tasks (rliable layout: rows are runs).
fn fixed() -> ScoreMatrix {
    ScoreMatrix::from_runs(&[vec![0.0, 0.2, 1.5], vec![0.3, 0.4, 0.8], vec![0.6, 0.9, 1.0]]).unwrap()
}

#[test]
fn trim_mean_follows_scipy() {
    // scipy's docstring: trim_mean(arange(20), 0.1) == 9.5.
    let a: Vec<f64> = (0..20).map(f64::from).collect();
    assert!(close(trim_mean(&a, 0.1).unwrap(), 9.5));
    // 10 values, 25%: floor(2.5) = 2 cut from each end -> mean of 3..=8 (of 1..=10) = 5.5.
    let b: Vec<f64> = (1..=10).rev().map(f64::from).collect();
    assert!(close(trim_mean(&b, 0.25).unwrap(), 5.5));
    // Fewer than four values: nothing is cut.
    assert!(close(trim_mean(&[1.0, 2.0, 9.0], 0.25).unwrap(), 4.0));
    assert!(trim_mean(&[], 0.25).is_err());
    assert!(trim_mean(&[1.0], 0.5).is_err());
}

#[test]
fn point_estimates_by_hand() {
    let m = fixed();
    // All 9 sorted: 0.0 0.2 0.3 0.4 0.6 0.8 0.9 1.0 1.5; floor(0.25 * 9) = 2 cut per end
    // (not 2.25): IQM = (0.3 + 0.4 + 0.6 + 0.8 + 0.9) / 5 = 0.6.
    assert!(close(m.iqm(), 0.6), "{}", m.iqm());
    // Task means 0.3, 0.5, 1.1.
    assert!(close(m.mean(), 1.9 / 3.0));
    assert!(close(m.median(), 0.5));
    // min(s, 1) sums to 5.2 over 9 scores.
    assert!(close(m.optimality_gap(1.0), 1.0 - 5.2 / 9.0));
    let p = m.profile(&[0.0, 0.5, 1.0, 2.0]);
    assert_eq!(p, vec![8.0 / 9.0, 5.0 / 9.0, 1.0 / 9.0, 0.0]);
    assert!(close(median(&[3.0, 1.0, 2.0, 10.0]), 2.5));
    assert!(close(std_err(&[1.0, 3.0]), 1.0));
    assert_eq!(std_err(&[4.0]), 0.0);
}

#[test]
fn percentile_is_numpy_linear() {
    // np.percentile([1, 2, 3, 4], [25, 50, 97.5]) == [1.75, 2.5, 3.925]
    let s = [1.0, 2.0, 3.0, 4.0];
    assert!(close(percentile(&s, 25.0), 1.75));
    assert!(close(percentile(&s, 50.0), 2.5));
    assert!((percentile(&s, 97.5) - 3.925).abs() < 1e-12);
}

#[test]
fn bad_matrices_are_errors() {
    assert!(ScoreMatrix::from_runs(&[]).is_err());
    assert!(ScoreMatrix::from_runs(&[vec![1.0, 2.0], vec![1.0]]).unwrap_err().to_string().contains("run 1"));
    assert!(ScoreMatrix::from_tasks(vec![vec![1.0], vec![]]).is_err());
    assert!(ScoreMatrix::from_tasks(vec![vec![f64::NAN]]).is_err());
    assert!(stratified_bootstrap(&fixed(), 0, 0.95, 0, |m| vec![m.iqm()]).is_err());
}

/// An independent re-implementation: the same draws (task by task, slot by slot, from the same
/// seeded StdRng), aggregates computed by full sorts, percentiles by the textbook formula.
fn brute_force(tasks: &[Vec<f64>], reps: usize, seed: u64) -> [(f64, f64); 4] {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut draws: [Vec<f64>; 4] = Default::default();
    for _ in 0..reps {
        let res: Vec<Vec<f64>> =
            tasks.iter().map(|t| (0..t.len()).map(|_| t[rng.random_range(0..t.len())]).collect()).collect();
        let mut all: Vec<f64> = res.iter().flatten().copied().collect();
        all.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let cut = all.len() / 4;
        let kept = &all[cut..all.len() - cut];
        let iqm = kept.iter().sum::<f64>() / kept.len() as f64;
        let mut means: Vec<f64> = res.iter().map(|t| t.iter().sum::<f64>() / t.len() as f64).collect();
        let mean = means.iter().sum::<f64>() / means.len() as f64;
        means.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let k = means.len();
        let med = if k % 2 == 1 { means[k / 2] } else { (means[k / 2 - 1] + means[k / 2]) / 2.0 };
        let og = 1.0 - all.iter().map(|s| s.min(1.0)).sum::<f64>() / all.len() as f64;
        for (d, v) in draws.iter_mut().zip([iqm, mean, med, og]) {
            d.push(v);
        }
    }
    draws.map(|mut d| {
        d.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let q = |p: f64| {
            let h = (d.len() - 1) as f64 * p;
            let (l, u) = (h.floor() as usize, h.ceil() as usize);
            d[l] + (h - l as f64) * (d[u] - d[l])
        };
        (q(0.025), q(0.975))
    })
}

#[test]
fn bootstrap_matches_brute_force_and_is_reproducible() {
    let m = fixed();
    let (point, ci) = aggregate_intervals(&m, 2000, 42).unwrap();
    let expected = brute_force(m.tasks(), 2000, 42);
    for i in 0..4 {
        assert!(
            (ci[i].0 - expected[i].0).abs() < 1e-9 && (ci[i].1 - expected[i].1).abs() < 1e-9,
            "stat {i}: {:?} vs {:?}",
            ci[i],
            expected[i]
        );
    }
    let again = aggregate_intervals(&m, 2000, 42).unwrap().1;
    assert_eq!(ci, again);
    let other = aggregate_intervals(&m, 2000, 43).unwrap().1;
    assert_ne!(ci, other);
    for (v, (lo, hi)) in point.to_array().into_iter().zip(ci) {
        assert!(lo <= v && v <= hi, "{v} outside [{lo}, {hi}]");
        assert!(lo < hi);
    }
}

#[test]
fn bootstrap_of_one_run_per_task_is_degenerate() {
    // With one run per task every resample equals the data: the interval collapses on the point.
    let m = ScoreMatrix::from_runs(&[vec![0.1, 0.7, 0.4, 0.9]]).unwrap();
    let (point, ci) = aggregate_intervals(&m, 200, 7).unwrap();
    for (v, (lo, hi)) in point.to_array().into_iter().zip(ci) {
        assert!(close(lo, v) && close(hi, v));
    }
}

#[test]
fn ragged_tasks_resample_within_each_task() {
    // Task 0 has one run (always 5.0), task 1 two runs: resampled means of task 0 never move.
    let m = ScoreMatrix::from_tasks(vec![vec![5.0], vec![0.0, 1.0]]).unwrap();
    let ci =
        stratified_bootstrap(&m, 500, 0.95, 1, |x| vec![x.tasks()[0].iter().sum::<f64>(), x.tasks()[1].len() as f64])
            .unwrap();
    assert_eq!(ci[0], (5.0, 5.0));
    assert_eq!(ci[1], (2.0, 2.0));
}
