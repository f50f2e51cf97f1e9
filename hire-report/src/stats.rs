//! Aggregate statistics with rliable 1.2's conventions (Agarwal et al., 2021).
//!
//! Scores are held per task (env): `tasks[m]` is the list of run scores of task `m`. rliable's
//! matrices are `num_runs x num_tasks`; holding columns lets tasks have different run counts (a
//! sweep with a missing seed) without inventing values. On a rectangular matrix every function
//! equals its rliable counterpart:
//!
//! | here | rliable / scipy |
//! | --- | --- |
//! | [`trim_mean`] | `scipy.stats.trim_mean(a, p, axis=None)`: cuts `floor(p * n)` values from each end |
//! | [`ScoreMatrix::iqm`] | `metrics.aggregate_iqm`: 25% trimmed mean over all runs x tasks |
//! | [`ScoreMatrix::mean`] | `metrics.aggregate_mean`: mean of the per-task means |
//! | [`ScoreMatrix::median`] | `metrics.aggregate_median`: median of the per-task means (`np.median`) |
//! | [`ScoreMatrix::optimality_gap`] | `metrics.aggregate_optimality_gap`: `gamma - mean(min(s, gamma))` over all scores |
//! | [`ScoreMatrix::profile`] | `library.run_score_deviation`: fraction of all scores strictly `> tau` |
//! | [`stratified_bootstrap`] | `StratifiedBootstrap` (runs resampled with replacement within each task) + `conf_int(method="percentile")` (`np.percentile`, linear) |
//!
//! The bootstrap uses `rand`'s `StdRng` seeded explicitly, so intervals are reproducible for a
//! seed but are not numpy's draws: they agree with rliable's in distribution, not digit for digit.
//! With an unequal number of runs per task the optimality gap averages over all scores (as
//! rliable's formula does), while mean and median average task means.

use hire_core::{Error, Result};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// The four point estimates rliable reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aggregates {
    pub iqm: f64,
    pub mean: f64,
    pub median: f64,
    pub optimality_gap: f64,
}

impl Aggregates {
    /// The estimates in the fixed order iqm, mean, median, optimality gap.
    pub fn to_array(self) -> [f64; 4] {
        [self.iqm, self.mean, self.median, self.optimality_gap]
    }
    /// Names matching [`Aggregates::to_array`].
    pub const NAMES: [&'static str; 4] = ["iqm", "mean", "median", "optimality_gap"];
}

/// A lower and upper bound.
pub type Interval = (f64, f64);

/// Scores of one algorithm: for each task, the scores of its runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreMatrix {
    tasks: Vec<Vec<f64>>,
}

impl ScoreMatrix {
    /// From per-task run scores. Every task needs at least one run and every score must be finite.
    pub fn from_tasks(tasks: Vec<Vec<f64>>) -> Result<Self> {
        if tasks.is_empty() {
            return Err(Error::Invalid("a score matrix needs at least one task".into()));
        }
        for (m, t) in tasks.iter().enumerate() {
            if t.is_empty() {
                return Err(Error::Invalid(format!("task {m} has no runs")));
            }
            if let Some(x) = t.iter().find(|x| !x.is_finite()) {
                return Err(Error::Invalid(format!("task {m} has a non-finite score {x}")));
            }
        }
        Ok(Self { tasks })
    }

    /// From rliable's layout: `rows[n][m]` is run `n` on task `m`; rows must have equal length.
    pub fn from_runs(rows: &[Vec<f64>]) -> Result<Self> {
        let Some(first) = rows.first() else {
            return Err(Error::Invalid("a score matrix needs at least one run".into()));
        };
        let m = first.len();
        if let Some((n, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != m) {
            return Err(Error::Invalid(format!(
                "run {n} has {} scores but run 0 has {m}: every run needs one score per task",
                r.len()
            )));
        }
        Self::from_tasks((0..m).map(|t| rows.iter().map(|r| r[t]).collect()).collect())
    }

    /// Per-task run scores.
    pub fn tasks(&self) -> &[Vec<f64>] {
        &self.tasks
    }

    /// Number of tasks.
    pub fn num_tasks(&self) -> usize {
        self.tasks.len()
    }

    /// Every score, task by task.
    pub fn flat(&self) -> Vec<f64> {
        self.tasks.iter().flatten().copied().collect()
    }

    fn task_means(&self) -> Vec<f64> {
        self.tasks.iter().map(|t| mean(t)).collect()
    }

    /// Interquartile mean: the 25% trimmed mean over all runs x tasks.
    pub fn iqm(&self) -> f64 {
        // Construction guarantees a non-empty finite set, for which trimming 25% cannot fail.
        trim_mean(&self.flat(), 0.25).unwrap_or(f64::NAN)
    }

    /// Mean of the per-task means.
    pub fn mean(&self) -> f64 {
        mean(&self.task_means())
    }

    /// Median of the per-task means.
    pub fn median(&self) -> f64 {
        median(&self.task_means())
    }

    /// Optimality gap against `gamma`: `gamma - mean(min(score, gamma))` over all scores.
    pub fn optimality_gap(&self, gamma: f64) -> f64 {
        let clipped: Vec<f64> = self.tasks.iter().flatten().map(|&s| s.min(gamma)).collect();
        gamma - mean(&clipped)
    }

    /// The four estimates (optimality gap with gamma = 1).
    pub fn aggregates(&self) -> Aggregates {
        Aggregates {
            iqm: self.iqm(),
            mean: self.mean(),
            median: self.median(),
            optimality_gap: self.optimality_gap(1.0),
        }
    }

    /// Performance profile (score distribution): for each tau, the fraction of all scores `> tau`.
    pub fn profile(&self, taus: &[f64]) -> Vec<f64> {
        let all = self.flat();
        taus.iter().map(|&tau| all.iter().filter(|&&s| s > tau).count() as f64 / all.len() as f64).collect()
    }

    /// One stratified resample: within each task, as many runs as it has, drawn with replacement.
    fn resample_into(&self, rng: &mut StdRng, out: &mut ScoreMatrix) {
        for (src, dst) in self.tasks.iter().zip(out.tasks.iter_mut()) {
            for d in dst.iter_mut() {
                *d = src[rng.random_range(0..src.len())];
            }
        }
    }
}

/// Arithmetic mean (NaN for an empty slice).
pub fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// Median, averaging the two middle values for an even count (`np.median`); NaN when empty.
pub fn median(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 }
}

/// Standard error of the mean (sample standard deviation / sqrt(n)); 0 for fewer than two values.
pub fn std_err(xs: &[f64]) -> f64 {
    let n = xs.len();
    if n < 2 {
        return 0.0;
    }
    let m = mean(xs);
    let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    (var / n as f64).sqrt()
}

/// `scipy.stats.trim_mean(values, proportion)`: sort, cut `floor(proportion * n)` values from
/// each end (fewer than the exact proportion when it is fractional), average the rest.
pub fn trim_mean(values: &[f64], proportion: f64) -> Result<f64> {
    if values.is_empty() {
        return Err(Error::Invalid("trimmed mean of no values".into()));
    }
    if !(0.0..0.5).contains(&proportion) {
        return Err(Error::Invalid(format!("trim proportion {proportion} must be in [0, 0.5)")));
    }
    let n = values.len();
    let cut = (proportion * n as f64).floor() as usize;
    let mut v = values.to_vec();
    // Selecting the two cut points is enough: the kept middle need not be sorted (as numpy's
    // partition), which keeps 50,000 bootstrap reps cheap.
    let kept: &mut [f64] = if cut == 0 {
        &mut v
    } else {
        v.select_nth_unstable_by(cut - 1, f64::total_cmp);
        let rest = &mut v[cut..];
        let hi = rest.len() - cut;
        rest.select_nth_unstable_by(hi, f64::total_cmp);
        &mut rest[..hi]
    };
    Ok(mean(kept))
}

/// `np.percentile(sorted, q)` with linear interpolation; `sorted` ascending and non-empty,
/// `q` in [0, 100].
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q / 100.0;
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Percentile intervals of a statistic under the stratified bootstrap.
///
/// `stat` maps a (resampled) matrix to `k` values; the result has `k` intervals
/// `[percentile(50 - 50 c), percentile(50 + 50 c)]` over `reps` resamples, `c` the coverage
/// (0.95 for rliable's default). The same `seed` gives the same intervals.
pub fn stratified_bootstrap(
    scores: &ScoreMatrix,
    reps: usize,
    coverage: f64,
    seed: u64,
    stat: impl Fn(&ScoreMatrix) -> Vec<f64>,
) -> Result<Vec<Interval>> {
    if reps == 0 {
        return Err(Error::Invalid("bootstrap needs at least one repetition".into()));
    }
    if !(coverage > 0.0 && coverage < 1.0) {
        return Err(Error::Invalid(format!("coverage {coverage} must be in (0, 1)")));
    }
    let k = stat(scores).len();
    let mut draws: Vec<Vec<f64>> = vec![Vec::with_capacity(reps); k];
    let mut rng = StdRng::seed_from_u64(seed);
    let mut buf = scores.clone();
    for _ in 0..reps {
        scores.resample_into(&mut rng, &mut buf);
        let values = stat(&buf);
        if values.len() != k {
            return Err(Error::Invalid("the bootstrap statistic changed its output length".into()));
        }
        for (d, v) in draws.iter_mut().zip(values) {
            d.push(v);
        }
    }
    let alpha = 1.0 - coverage;
    Ok(draws
        .into_iter()
        .map(|mut d| {
            d.sort_by(f64::total_cmp);
            (percentile(&d, 100.0 * alpha / 2.0), percentile(&d, 100.0 * (1.0 - alpha / 2.0)))
        })
        .collect())
}

/// Point estimates and 95% percentile intervals of iqm, mean, median and optimality gap.
pub fn aggregate_intervals(scores: &ScoreMatrix, reps: usize, seed: u64) -> Result<(Aggregates, [Interval; 4])> {
    let ci = stratified_bootstrap(scores, reps, 0.95, seed, |m| m.aggregates().to_array().to_vec())?;
    Ok((scores.aggregates(), [ci[0], ci[1], ci[2], ci[3]]))
}
