//! One description of a `hire run`, declared once: [`RunRequest`] is at the same time the clap
//! arguments of `hire run`, the plain data that `hire bench` fills in, and, through
//! [`RunRequest::to_args`], the argv of a sweep's child processes and Slurm tasks.
//!
//! The fields are declared once, inside `run_args!`: clap parses them, and the macro writes
//! the one walk over them that turns a request back into words, each field under the flag clap
//! gave it. A new field is therefore parsed, written back and passed on by `hire sweep` (which
//! flattens [`RunOptions`]) without a second list to keep.

use std::path::{Path, PathBuf};

use clap::Args;
use hire_core::{Result, Spec, registry};
use hire_report::PlannedRun;
use hire_run::{SUMMARY_FILE, spec_run_dir};

/// `hire run --out`'s default: runs go to `./runs/` unless told otherwise.
pub const DEFAULT_OUT: &str = "runs";

/// The preset a run gets when neither `--preset` nor its env family names one.
pub const FALLBACK_PRESET: &str = "minigrid";

/// A field's value as command-line words, given the clap id of its flag (the field's name) and
/// the command that declares it; a flattened struct hands the call on to its own fields.
trait Words {
    fn words(&self, id: &str, cmd: &clap::Command, out: &mut Vec<String>);
}

/// Declares a struct of `hire run` arguments and its [`Words`] walk, one field after the other.
macro_rules! run_args {
    ($(#[$m:meta])* pub struct $name:ident { $( $(#[$fm:meta])* pub $field:ident : $ty:ty, )* }) => {
        $(#[$m])*
        pub struct $name { $( $(#[$fm])* pub $field: $ty, )* }

        impl Words for $name {
            fn words(&self, _id: &str, cmd: &clap::Command, out: &mut Vec<String>) {
                $( Words::words(&self.$field, stringify!($field), cmd, out); )*
            }
        }
    };
}

run_args! {
    /// Everything `hire run` accepts: one field per flag, `None` / empty / `false` for a flag not
    /// given (the preset's value then applies). Paths must not be empty (`hire run` refuses an
    /// empty path value), and the spec must not start with `-` (it is the positional argument).
    #[derive(Debug, Clone, PartialEq, Args)]
    pub struct RunRequest {
        /// The intrinsic reward: `C(N,R,I)`, `S(0.7*N,0.3*R)`, `HIRE-C3`, `re3`, `extrinsic`.
        pub spec: String,
        /// Env id, e.g. `MultiRoom-N12-S10` or `MiniGrid-DoorKey-8x8-v0`.
        #[arg(long)]
        pub env: String,
        #[arg(long, default_value_t = 0)]
        pub seed: u64,
        /// Output root; the run writes `OUT/<env>/<spec>/seed<S>/`.
        #[arg(long, default_value = DEFAULT_OUT)]
        pub out: PathBuf,
        #[command(flatten)]
        pub options: RunOptions,
        /// Worker threads (default: one per core). The reward modules train beside the PPO update and
        /// score side by side; each GEMM stays on one thread. Seeded results are the same for any count.
        #[arg(long)]
        pub threads: Option<usize>,
        /// Continue the run in this directory from its last checkpoint.
        #[arg(long)]
        pub resume: Option<PathBuf>,
        /// Replace an existing run directory.
        #[arg(long)]
        pub force: bool,
    }
}

run_args! {
    /// What a run trains with besides its identity (spec, env, seed, output) and its process
    /// (threads, resume, force): the options `hire sweep` takes too and passes to every run.
    #[derive(Debug, Clone, Default, PartialEq, Args)]
    pub struct RunOptions {
        /// Environment steps of training (default: the preset's; MiniGrid 10M).
        #[arg(long)]
        pub steps: Option<u64>,
        /// Envs per rollout (default: the preset's); unless `minibatch_size` is set, the rollout
        /// keeps the preset's number of minibatches.
        #[arg(long)]
        pub num_envs: Option<usize>,
        /// PPO preset (`minigrid`, `procgen`, `ale5`); default: the env family's.
        #[arg(long)]
        pub preset: Option<String>,
        /// TOML file: PPO fields at top level, reward fields under `[rewards.<name>]`; or a
        /// built-in one by name: `espeholt-128` (the study's small networks: the espeholt encoder
        /// for the policy and every module, at latent 128; docs/study-minigrid.md), `paper`
        /// (the paper's eq. 2 on the env's own reward, and the papers' ICM and E3B) or `rllte`
        /// (the authors' MiniGrid recipe; docs/configuration.md).
        #[arg(long)]
        pub config: Option<PathBuf>,
        /// Override one field: `lr=3e-4` (PPO) or `re3.k=3` (a reward's).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        pub set: Vec<String>,
        /// Intrinsic weight at update 0: `r = E + beta_u * f(I)`, `beta_u = beta0 * (1 - kappa)^u`
        /// (default: the preset's; MiniGrid 0.25, Procgen and ALE-5 0.1).
        #[arg(long)]
        pub beta0: Option<f64>,
        /// Decay of the intrinsic weight per update, in `[0, 1)` (default 0: no decay).
        #[arg(long)]
        pub kappa: Option<f64>,
        /// Unsupervised mode: train on intrinsic rewards only for N steps first...
        #[arg(long)]
        pub pretrain_steps: Option<u64>,
        /// ...then on extrinsic rewards only for M steps (default: --steps or the preset's).
        #[arg(long, requires = "pretrain_steps")]
        pub finetune_steps: Option<u64>,
        /// Write the first N rollouts (observations, actions, rewards, episode flags) and the
        /// intrinsic rewards computed for them as NumPy `.npy` files under the run's `rollouts/`, to
        /// check another implementation (or hire's Python package) against these numbers.
        #[arg(long, value_name = "N")]
        pub record_rollouts: Option<u64>,
        /// Plain progress lines only.
        #[arg(long)]
        pub quiet: bool,
    }
}

/// A flag's words: `--flag`, or `--flag value` for each value (a positional: the value alone).
fn push_flag(id: &str, cmd: &clap::Command, values: &[String], out: &mut Vec<String>) {
    let arg = cmd.get_arguments().find(|a| a.get_id() == id);
    if arg.is_some_and(|a| a.is_positional()) {
        out.extend(values.iter().cloned());
        return;
    }
    // Every field is an argument of `cmd` (`RunRequest`'s tests check it); the field's name in
    // kebab case is clap's default long name otherwise.
    let long = arg.and_then(|a| a.get_long()).map_or_else(|| id.replace('_', "-"), str::to_string);
    let flag = format!("--{long}");
    if values.is_empty() {
        out.push(flag);
        return;
    }
    for v in values {
        push_value(out, &flag, v);
    }
}

/// `flag value` as two words, or `flag=value` as one when the value is empty or starts with `-`
/// (a parser would take it for a flag, and a Slurm task list cannot hold an empty word).
fn push_value(args: &mut Vec<String>, flag: &str, value: &str) {
    if value.is_empty() || value.starts_with('-') {
        args.push(format!("{flag}={value}"));
    } else {
        args.push(flag.to_string());
        args.push(value.to_string());
    }
}

/// A value of one word.
trait Word {
    fn word(&self) -> String;
}

macro_rules! word_by_display {
    ($($t:ty),*) => {$(
        impl Word for $t {
            fn word(&self) -> String {
                self.to_string()
            }
        }
        impl Words for $t {
            fn words(&self, id: &str, cmd: &clap::Command, out: &mut Vec<String>) {
                push_flag(id, cmd, &[self.word()], out);
            }
        }
    )*};
}
word_by_display!(String, u64, usize, f64);

impl Word for PathBuf {
    /// Paths that are not UTF-8 are converted lossily.
    fn word(&self) -> String {
        self.to_string_lossy().into_owned()
    }
}

impl Words for PathBuf {
    fn words(&self, id: &str, cmd: &clap::Command, out: &mut Vec<String>) {
        push_flag(id, cmd, &[self.word()], out);
    }
}

impl Words for bool {
    fn words(&self, id: &str, cmd: &clap::Command, out: &mut Vec<String>) {
        if *self {
            push_flag(id, cmd, &[], out);
        }
    }
}

impl<T: Word> Words for Option<T> {
    fn words(&self, id: &str, cmd: &clap::Command, out: &mut Vec<String>) {
        if let Some(v) = self {
            push_flag(id, cmd, &[v.word()], out);
        }
    }
}

impl<T: Word> Words for Vec<T> {
    fn words(&self, id: &str, cmd: &clap::Command, out: &mut Vec<String>) {
        if !self.is_empty() {
            push_flag(id, cmd, &self.iter().map(Word::word).collect::<Vec<_>>(), out);
        }
    }
}

impl Default for RunRequest {
    fn default() -> Self {
        RunRequest::new("extrinsic", "", 0)
    }
}

impl RunRequest {
    /// A request with every optional flag left out and the default output root.
    pub fn new(spec: impl Into<String>, env: impl Into<String>, seed: u64) -> Self {
        RunRequest {
            spec: spec.into(),
            env: env.into(),
            seed,
            out: PathBuf::from(DEFAULT_OUT),
            options: RunOptions::default(),
            threads: None,
            resume: None,
            force: false,
        }
    }

    /// The request of one run a sweep planned, under the sweep's output root `out`: its spec,
    /// env and seed, written where the plan looks ([`PlannedRun::out_root`]), with the sweep's
    /// shared options and then its grid point's settings as the last `--set`s.
    pub fn planned(run: &PlannedRun, out: &Path, shared: &RunOptions) -> Self {
        let mut options = shared.clone();
        options.set.extend(run.settings.iter().cloned());
        RunRequest { out: run.out_root(out), options, ..RunRequest::new(&run.spec, &run.env, run.seed) }
    }

    /// The spec, parsed against the link-time registry (its `Display` is the canonical form).
    pub fn parsed_spec(&self) -> Result<Spec> {
        Spec::parse(&self.spec)
    }

    /// `--preset` if given, else the env family's preset, else [`FALLBACK_PRESET`].
    pub fn preset_name(&self) -> String {
        match &self.options.preset {
            Some(p) => p.clone(),
            None => registry::find_env_family(&self.env).map_or(FALLBACK_PRESET, |f| f.preset).to_string(),
        }
    }

    /// `(steps, pretrain steps)` given the preset's (config-adjusted) budget: `--finetune-steps`,
    /// else `--steps`, else the preset's total; `--pretrain-steps`, else the preset's pre-training
    /// (the ALE-5 preset carries the paper's unsupervised protocol), except that an extrinsic-only
    /// spec has nothing to pre-train on.
    pub fn budget(&self, spec: &Spec, preset_steps: u64, preset_pretrain: u64) -> (u64, u64) {
        let o = &self.options;
        let default_pretrain = if *spec == Spec::Extrinsic { 0 } else { preset_pretrain };
        let pretrain = o.pretrain_steps.unwrap_or(default_pretrain);
        let steps = o.finetune_steps.or(o.steps).unwrap_or(preset_steps);
        (steps, pretrain)
    }

    /// The run's directory: `--resume DIR` if given, else `out/<env dir>/<spec dir>/seed<S>`
    /// ([`hire_run::run_dir`], the one function a sweep looks in too).
    pub fn run_dir(&self) -> Result<PathBuf> {
        match &self.resume {
            Some(dir) => Ok(dir.clone()),
            None => Ok(spec_run_dir(&self.out, &self.env, &self.parsed_spec()?, self.seed)),
        }
    }

    /// Where the run writes its `summary.json`.
    pub fn summary_path(&self) -> Result<PathBuf> {
        Ok(self.run_dir()?.join(SUMMARY_FILE))
    }

    /// `hire run`'s arguments (the words after `run`) parsed as `hire run` parses them; `Err`: clap's
    /// message, first line.
    pub fn parse_words(words: &[String]) -> std::result::Result<Self, String> {
        use clap::FromArgMatches as _;
        let cmd = RunRequest::augment_args(clap::Command::new("run").no_binary_name(true));
        let first_line = |e: clap::Error| {
            let text = e.to_string();
            text.lines().next().unwrap_or_default().trim().trim_start_matches("error: ").to_string()
        };
        let matches = cmd.try_get_matches_from(words).map_err(first_line)?;
        RunRequest::from_arg_matches(&matches).map_err(first_line)
    }

    /// The arguments of `hire` that run this request, exactly what `hire run` parses back into
    /// it: `run`, then every field that is given, in declaration order, under its flag.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = vec!["run".to_string()];
        self.words("", &RunRequest::augment_args(clap::Command::new("run")), &mut args);
        args
    }
}
