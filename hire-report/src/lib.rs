//! hire-report: the paper's study as two commands.
//!
//! - [`sweep`]: expand `--specs ALL|HIRE-C2,...|"C(N,R);M(N,E)"` over envs and seeds into runs,
//!   execute them locally with K parallel `hire run` processes ([`sweep::run_local`]) or write a
//!   Slurm job array ([`sweep::write_slurm`], [`sweep::submit`]), keeping a JSON manifest.
//! - [`report`]: read every `summary.json` under a runs directory and write per-env rankings,
//!   strategy-level IQM with stratified-bootstrap intervals, top-candidate proportions, the
//!   quantity-level comparison and SPS, as Markdown/CSV tables and PNG/SVG plots
//!   ([`report::write_report`]).
//! - [`scores`]: rliable aggregates of score matrices given directly ([`scores::score_report`]).
//! - [`stats`]: the statistics themselves (IQM, mean, median, optimality gap, profiles, bootstrap).
//!
//! The crate depends only on hire-core: the CLI links the rewards and passes nothing else.

mod fsutil;
mod plot;
pub mod report;
pub mod scores;
pub mod stats;
pub mod sweep;

pub use fsutil::write_atomic;
pub use hire_core::{Error, Result};
pub use report::{Normalization, ReportOptions, ReportSummary, RunSummary, write_report};
pub use scores::score_report;
pub use sweep::{
    LocalOptions, Manifest, ManifestRun, PlannedRun, RunState, SlurmJob, SlurmOptions, SweepOutcome, expand, run_local,
    submit, write_slurm,
};
