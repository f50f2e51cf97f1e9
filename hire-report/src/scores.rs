//! `hire report --scores FILE.json`: rliable aggregates of score matrices given directly, so the
//! statistics can be checked independently of any training.
//!
//! Input: `{"cases": {CASE: {"algorithms": {NAME: {"tasks": [names], "scores": [[per task] per run]}}}}}`.
//! Output: `{"cases": {CASE: {NAME: {"point": {"iqm", "mean", "median", "optimality_gap"},
//! "profile": [fraction of scores > tau, per tau], "ci": {"REPS": {"iqm": [lo, hi], ...}}}}}}`.

use std::collections::BTreeMap;

use hire_core::{Error, Result};
use serde::{Deserialize, Serialize};

use crate::stats::{Aggregates, ScoreMatrix, aggregate_intervals};

/// Default repetition counts (rliable's profile default and its interval default).
pub const DEFAULT_REPS: [usize; 2] = [2000, 50000];
/// Default profile thresholds.
pub const DEFAULT_TAUS: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

#[derive(Debug, Deserialize)]
struct Input {
    cases: BTreeMap<String, InputCase>,
}

#[derive(Debug, Deserialize)]
struct InputCase {
    algorithms: BTreeMap<String, InputAlgorithm>,
}

#[derive(Debug, Deserialize)]
struct InputAlgorithm {
    tasks: Vec<String>,
    scores: Vec<Vec<f64>>,
}

/// The four estimates of one algorithm, as written in the output.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Point {
    pub iqm: f64,
    pub mean: f64,
    pub median: f64,
    pub optimality_gap: f64,
}

impl From<Aggregates> for Point {
    fn from(a: Aggregates) -> Self {
        Point { iqm: a.iqm, mean: a.mean, median: a.median, optimality_gap: a.optimality_gap }
    }
}

/// 95% intervals of the four estimates for one repetition count.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Intervals {
    pub iqm: [f64; 2],
    pub mean: [f64; 2],
    pub median: [f64; 2],
    pub optimality_gap: [f64; 2],
}

/// The result for one algorithm of one case.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct AlgorithmResult {
    pub point: Point,
    pub profile: Vec<f64>,
    /// Keyed by the repetition count as a string (`"2000"`).
    pub ci: BTreeMap<String, Intervals>,
}

/// The whole output document.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ScoreReport {
    pub cases: BTreeMap<String, BTreeMap<String, AlgorithmResult>>,
}

/// Compute the aggregates of every algorithm of every case in `input_json` and return the output
/// document as pretty JSON. Each bootstrap is seeded with `seed`, so the result is reproducible.
pub fn score_report(input_json: &str, reps: &[usize], taus: &[f64], seed: u64) -> Result<String> {
    let report = score_report_value(input_json, reps, taus, seed)?;
    serde_json::to_string_pretty(&report).map_err(Error::backend)
}

/// [`score_report`] as a typed value.
pub fn score_report_value(input_json: &str, reps: &[usize], taus: &[f64], seed: u64) -> Result<ScoreReport> {
    let input: Input = serde_json::from_str(input_json)
        .map_err(|e| Error::Invalid(format!("scores JSON: {e} (expected {{\"cases\": {{CASE: {{\"algorithms\": {{NAME: {{\"tasks\": [...], \"scores\": [[...]]}}}}}}}}}})")))?;
    if reps.is_empty() || reps.contains(&0) {
        return Err(Error::Invalid("--reps needs positive repetition counts, e.g. 2000,50000".into()));
    }
    if let Some(t) = taus.iter().find(|t| !t.is_finite()) {
        return Err(Error::Invalid(format!("tau {t} is not finite")));
    }
    let mut cases = BTreeMap::new();
    for (case, c) in input.cases {
        let mut algos = BTreeMap::new();
        for (name, a) in c.algorithms {
            let ctx = |e: Error| Error::Invalid(format!("case `{case}`, algorithm `{name}`: {}", strip(&e)));
            if let Some((n, r)) = a.scores.iter().enumerate().find(|(_, r)| r.len() != a.tasks.len()) {
                return Err(ctx(Error::Invalid(format!("run {n} has {} scores for {} tasks", r.len(), a.tasks.len()))));
            }
            let m = ScoreMatrix::from_runs(&a.scores).map_err(ctx)?;
            let mut ci = BTreeMap::new();
            for &r in reps {
                let (_, iv) = aggregate_intervals(&m, r, seed).map_err(ctx)?;
                let pair = |i: usize| [iv[i].0, iv[i].1];
                ci.insert(
                    r.to_string(),
                    Intervals { iqm: pair(0), mean: pair(1), median: pair(2), optimality_gap: pair(3) },
                );
            }
            algos.insert(name, AlgorithmResult { point: m.aggregates().into(), profile: m.profile(taus), ci });
        }
        cases.insert(case, algos);
    }
    Ok(ScoreReport { cases })
}

/// The message of an `Invalid` error without its prefix, so nested context reads as one line.
fn strip(e: &Error) -> String {
    match e {
        Error::Invalid(m) => m.clone(),
        other => other.to_string(),
    }
}

/// Parse a comma list of repetition counts (`2000,50000`).
pub fn parse_reps(s: &str) -> Result<Vec<usize>> {
    s.split(',')
        .map(|t| match t.trim().parse::<usize>() {
            Ok(n) if n > 0 => Ok(n),
            _ => Err(Error::Invalid(format!("`{t}` in --reps is not a positive integer"))),
        })
        .collect()
}

/// Parse a comma list of thresholds (`0,0.25,0.5`).
pub fn parse_taus(s: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|t| match t.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(Error::Invalid(format!("`{t}` in --taus is not a finite number"))),
        })
        .collect()
}
