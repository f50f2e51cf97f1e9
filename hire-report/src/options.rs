//! The report's options: [`ReportOptions`] and its score [`Normalization`].

use std::collections::BTreeMap;
use std::path::PathBuf;

/// Per-env score normalisation before aggregating across envs.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Normalization {
    /// Min-max over all run scores of the env's candidates (default).
    #[default]
    MinMax,
    /// Given `(lo, hi)` per env id: `(s - lo) / (hi - lo)`.
    Bounds(BTreeMap<String, (f64, f64)>),
    /// Raw scores (only meaningful when envs share a scale).
    None,
}

/// Options of [`write_report`](crate::write_report).
#[derive(Debug, Clone)]
pub struct ReportOptions {
    pub normalization: Normalization,
    /// Bootstrap repetitions (rliable's default is 50,000).
    pub reps: usize,
    /// Bootstrap seed.
    pub seed: u64,
    /// The k of the top-k proportion table.
    pub top_k: Vec<usize>,
    /// Font for plot text; see the `plot` module for the search order.
    pub font: Option<PathBuf>,
    /// Draw text in plots (when a font is available).
    pub plot_text: bool,
    /// Bootstrap repetitions at each point of a learning curve (kept below `reps`: a curve has
    /// `curve_points` points per candidate).
    pub curve_reps: usize,
    /// Steps of a learning curve where runs must be interpolated (no shared update grid).
    pub curve_points: usize,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            normalization: Normalization::MinMax,
            reps: 50_000,
            seed: 0,
            top_k: vec![1, 5, 10, 20],
            font: None,
            plot_text: true,
            curve_reps: 2_000,
            curve_points: 100,
        }
    }
}
