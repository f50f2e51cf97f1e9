//! `hire run SPEC --env ENV ...`: a spec string into a full training run.
//!
//! Everything is resolved and checked before the first env step: spec, env, preset, config file,
//! `--set` overrides and flags. Bad input exits 2 with one line. The run directory
//! `OUT/<env>/<spec>/seed<S>/` gets `config.toml` (resolved), `metrics.jsonl`, `metrics.csv`,
//! `checkpoints/last/` and, at the end or on Ctrl-C or failure, `summary.json`.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use clap::Args;
use hire_core::hybrid::merge_config;
use hire_core::{Device, EnvOptions, Error, HybridReward, RewardContext, RunRequest, Spec, VecEnv, registry};
use hire_ppo::{MetricsRecord, MetricsWriter, Phase, PpoConfig, RewardMode, Trainer};
use hire_report::RunSummary;
use serde::{Deserialize, Serialize};

use crate::failure::Failure;

#[derive(Debug, Args, Clone)]
pub struct RunArgs {
    /// The intrinsic reward: `C(N,R,I)`, `S(0.7*N,0.3*R)`, `HIRE-C3`, `re3`, `extrinsic`.
    pub spec: String,
    /// Env id, e.g. `MultiRoom-N12-S10` or `MiniGrid-DoorKey-8x8-v0`.
    #[arg(long)]
    pub env: String,
    /// Environment steps of training (default: the preset's; MiniGrid 10M).
    #[arg(long)]
    pub steps: Option<u64>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Envs per rollout (default: the preset's); unless `minibatch_size` is set, the rollout
    /// keeps the preset's number of minibatches.
    #[arg(long)]
    pub num_envs: Option<usize>,
    /// PPO preset (`minigrid`, `procgen`, `ale5`); default: the env family's.
    #[arg(long)]
    pub preset: Option<String>,
    /// TOML file: PPO fields at top level, reward fields under `[rewards.<name>]`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override one field: `lr=3e-4` (PPO) or `re3.k=3` (a reward's).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[arg(long)]
    pub beta0: Option<f64>,
    #[arg(long)]
    pub kappa: Option<f64>,
    /// Worker threads (default: one per core). The reward modules train beside the PPO update and
    /// score side by side; each GEMM stays on one thread. Seeded results are the same for any count.
    #[arg(long)]
    pub threads: Option<usize>,
    #[arg(long, default_value = "runs")]
    pub out: PathBuf,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Replace an existing run directory.
    #[arg(long)]
    pub force: bool,
    /// Plain progress lines only.
    #[arg(long)]
    pub quiet: bool,
    /// Unsupervised mode: train on intrinsic rewards only for N steps first...
    #[arg(long)]
    pub pretrain_steps: Option<u64>,
    /// ...then on extrinsic rewards only for M steps (default: --steps or the preset's).
    #[arg(long, requires = "pretrain_steps")]
    pub finetune_steps: Option<u64>,
}

impl From<&RunArgs> for RunRequest {
    /// The one conversion from the command line: every flag into its field of the request.
    fn from(a: &RunArgs) -> Self {
        RunRequest {
            spec: a.spec.clone(),
            env: a.env.clone(),
            seed: a.seed,
            steps: a.steps,
            num_envs: a.num_envs,
            preset: a.preset.clone(),
            config: a.config.clone(),
            set: a.set.clone(),
            beta0: a.beta0,
            kappa: a.kappa,
            threads: a.threads,
            out: a.out.clone(),
            resume: a.resume.clone(),
            force: a.force,
            quiet: a.quiet,
            pretrain_steps: a.pretrain_steps,
            finetune_steps: a.finetune_steps,
        }
    }
}

/// The resolved run, as written to `config.toml` (and read back by `--resume` and `hire eval`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    pub spec: String,
    pub env: String,
    pub seed: u64,
    /// Training steps after pre-training (the whole budget when there is no pre-training).
    pub steps: u64,
    #[serde(default)]
    pub pretrain_steps: u64,
    pub ppo: PpoConfig,
    /// Each reward's full configuration (defaults merged with overrides).
    #[serde(default)]
    pub rewards: BTreeMap<String, toml::Value>,
}

fn usage(e: impl std::fmt::Display) -> Failure {
    Failure::usage(e.to_string())
}

/// Drop JSON nulls (TOML has none; a missing key means "the default" when merged back).
fn json_to_toml(v: &serde_json::Value) -> Option<toml::Value> {
    use serde_json::Value as J;
    Some(match v {
        J::Null => return None,
        J::Bool(b) => toml::Value::Boolean(*b),
        J::Number(n) => match n.as_i64() {
            Some(i) => toml::Value::Integer(i),
            None => toml::Value::Float(n.as_f64().unwrap_or(0.0)),
        },
        J::String(s) => toml::Value::String(s.clone()),
        J::Array(a) => toml::Value::Array(a.iter().filter_map(json_to_toml).collect()),
        J::Object(o) => {
            toml::Value::Table(o.iter().filter_map(|(k, v)| json_to_toml(v).map(|t| (k.clone(), t))).collect())
        }
    })
}

fn toml_to_json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// A canonical, path-safe env name: `MiniGrid-DoorKey-8x8-v0` -> `DoorKey-8x8` (the one function,
/// shared with `hire sweep`, lives in hire-core).
pub use hire_core::layout::env_dir_name;

/// `num_envs * num_steps` (the rollout size) must fit in memory arithmetic: refuse sizes whose
/// product overflows before PpoConfig multiplies them (`PpoConfig::batch_size` would overflow).
fn check_rollout_size(what: &str, num_envs: u64, num_steps: u64) -> Result<(), Failure> {
    match usize::try_from(num_envs).ok().zip(usize::try_from(num_steps).ok()) {
        Some((n, t)) if n.checked_mul(t).is_some() => Ok(()),
        _ => Err(usage(format!("{what}: num_envs x num_steps = {num_envs} x {num_steps} is too large"))),
    }
}

/// A non-negative TOML integer, if `v` is one.
fn toml_count(v: &toml::Value) -> Option<u64> {
    v.as_integer().and_then(|i| u64::try_from(i).ok())
}

/// Resolve everything from the command line; no env is stepped and nothing is written.
pub fn resolve(a: &RunArgs) -> Result<RunConfig, Failure> {
    resolve_request(&RunRequest::from(a))
}

/// Resolve a run request: spec, env, preset, config file, `--set` overrides and flags, in that
/// order; no env is stepped and nothing is written.
pub fn resolve_request(a: &RunRequest) -> Result<RunConfig, Failure> {
    let spec = a.parsed_spec()?;
    if registry::find_env_family(&a.env).is_none() {
        // Not a registered id: `make`'s error names the closest ones.
        hire_envs::make(&a.env, &EnvOptions::default())?;
    }
    let mut ppo = PpoConfig::preset(&a.preset_name())?;
    let preset_minibatches = (ppo.batch_size() / ppo.minibatch_size).max(1);
    let mut over = Overrides::default();
    if let Some(path) = &a.config {
        apply_config_file(path, &mut ppo, &mut over)?;
    }
    for item in &a.set {
        apply_set(item, &mut ppo, &mut over)?;
    }
    let (steps, pretrain) = apply_flags(a, &spec, &mut ppo)?;
    // Another rollout shape than the preset's (`--num-envs`, `num_steps`): keep its number of
    // minibatches, as CleanRL's `num_minibatches` does, unless a size was given. Keeping the
    // size instead would leave a 32 x 32 rollout one minibatch per epoch, 4 Adam steps per
    // update where the preset takes 32 (docs/study-minigrid.md, §3).
    if !over.explicit_minibatch {
        ppo.minibatch_size = (ppo.batch_size() / preset_minibatches).max(1);
    }
    ppo.validate()?;
    let rewards = reward_configs(&spec, &over.rewards)?;
    Ok(RunConfig {
        spec: spec.to_string(),
        env: a.env.clone(),
        seed: a.seed,
        steps,
        pretrain_steps: pretrain,
        ppo,
        rewards,
    })
}

/// What `--config` and `--set` give besides PPO fields.
#[derive(Default)]
struct Overrides {
    /// Reward fields by the reward's registry name (merged over its defaults later).
    rewards: BTreeMap<String, serde_json::Value>,
    /// Whether `minibatch_size` was given (else it follows the rollout: the preset's number of minibatches).
    explicit_minibatch: bool,
}

/// `--config FILE`: PPO fields at top level over `ppo`, `[rewards.<name>]` tables into `over`.
fn apply_config_file(path: &Path, ppo: &mut PpoConfig, over: &mut Overrides) -> Result<(), Failure> {
    let text =
        std::fs::read_to_string(path).map_err(|e| usage(format!("cannot read --config {}: {e}", path.display())))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| usage(format!("{}: {}", path.display(), e.message())))?;
    if let Some(r) = table.remove("rewards") {
        let toml::Value::Table(r) = r else {
            return Err(usage(format!("{}: `rewards` must be a table of `[rewards.<name>]`", path.display())));
        };
        for (name, v) in r {
            let entry = registry::reward(&name)?;
            over.rewards.insert(entry.name.to_string(), toml_to_json(&v));
        }
    }
    over.explicit_minibatch |= table.contains_key("minibatch_size");
    if table.contains_key("num_envs") || table.contains_key("num_steps") {
        follow_rollout(ppo, over);
    }
    let n = table.get("num_envs").and_then(toml_count).unwrap_or(ppo.num_envs as u64);
    let t = table.get("num_steps").and_then(toml_count).unwrap_or(ppo.num_steps as u64);
    check_rollout_size(&path.display().to_string(), n, t)?;
    let rest = toml::to_string(&table).map_err(usage)?;
    *ppo = PpoConfig::from_toml_over(ppo, &rest).map_err(|e| usage(format!("{}: {e}", path.display())))?;
    Ok(())
}

/// Before the rollout's shape changes: a minibatch size nobody gave is worked out again from the
/// final shape (`resolve_request`), so the preset's must not refuse a smaller rollout meanwhile.
fn follow_rollout(ppo: &mut PpoConfig, over: &Overrides) {
    if !over.explicit_minibatch {
        ppo.minibatch_size = 1;
    }
}

/// One `--set KEY=VALUE`: `reward.field` into `over`, anything else a PPO field of `ppo`.
fn apply_set(item: &str, ppo: &mut PpoConfig, over: &mut Overrides) -> Result<(), Failure> {
    let (key, value) = item.split_once('=').ok_or_else(|| usage(format!("--set `{item}`: expected KEY=VALUE")))?;
    let key = key.trim();
    match key.split_once('.') {
        Some((reward, field)) if registry::find_reward(reward).is_some() => {
            let name = registry::reward(reward)?.name.to_string();
            let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(value.to_string()));
            let slot = over.rewards.entry(name).or_insert_with(|| serde_json::json!({}));
            if let Some(fields) = slot.as_object_mut() {
                fields.insert(field.to_string(), toml_to_json(&parsed));
            }
        }
        Some((prefix, _)) => {
            return Err(usage(format!(
                "--set `{key}`: `{prefix}` is not a reward of this binary (`hire list rewards`) and `{key}` is not a PPO field"
            )));
        }
        _ => {
            over.explicit_minibatch |= key == "minibatch_size";
            if key == "num_envs" || key == "num_steps" {
                let count = toml::from_str::<toml::Table>(&format!("v = {}", value.trim()))
                    .ok()
                    .and_then(|t| t.get("v").and_then(toml_count));
                if let Some(c) = count {
                    let (n, t) = if key == "num_envs" { (c, ppo.num_steps as u64) } else { (ppo.num_envs as u64, c) };
                    check_rollout_size(&format!("--set `{item}`"), n, t)?;
                }
                follow_rollout(ppo, over);
            }
            ppo.set(key, value.trim())?;
        }
    }
    Ok(())
}

/// The flags that override PPO fields and the step budget; returns (steps, pretrain steps).
fn apply_flags(a: &RunRequest, spec: &Spec, ppo: &mut PpoConfig) -> Result<(u64, u64), Failure> {
    if let Some(n) = a.num_envs {
        check_rollout_size("--num-envs", n as u64, ppo.num_steps as u64)?;
        ppo.num_envs = n;
    }
    if let Some(b) = a.beta0 {
        ppo.beta0 = b;
    }
    if let Some(k) = a.kappa {
        ppo.kappa = k;
    }
    if let Some(t) = a.threads {
        ppo.threads = t;
    }
    ppo.seed = a.seed;
    let (steps, pretrain) = a.budget(spec, ppo.total_steps, ppo.pretrain_steps);
    ppo.total_steps = steps;
    ppo.pretrain_steps = pretrain;
    if steps == 0 {
        return Err(usage("--steps must be at least 1"));
    }
    Ok((steps, pretrain))
}

/// Each reward's full config: defaults with overrides, checked now.
///
/// A config for a registered reward the spec does not use is allowed (a sweep passes one set of
/// module settings to every spec); an unregistered name is a typo and an error.
fn reward_configs(
    spec: &Spec,
    reward_over: &BTreeMap<String, serde_json::Value>,
) -> Result<BTreeMap<String, toml::Value>, Failure> {
    for (name, _) in reward_over.iter() {
        if !spec.rewards().iter().any(|r| r == name) {
            registry::reward(name)?;
        }
    }
    let mut rewards = BTreeMap::new();
    for name in spec.rewards() {
        let entry = registry::reward(name)?;
        let mut cfg = (entry.default_config)();
        if let Some(o) = reward_over.get(name) {
            merge_config(&format!("reward `{name}`"), &mut cfg, o)?;
        }
        if let Some(t) = json_to_toml(&cfg) {
            rewards.insert(name.to_string(), t);
        }
    }
    Ok(rewards)
}

/// The env and the reward hook of a resolved run.
pub fn build(rc: &RunConfig, num_envs: usize) -> Result<(Box<dyn VecEnv>, HybridReward), Failure> {
    let spec = Spec::parse(&rc.spec)?;
    let env = registry::make_env(&rc.env, &EnvOptions { num_envs, ..EnvOptions::default() })?;
    let ctx = RewardContext {
        obs_space: env.obs_space(),
        action_space: env.action_space(),
        num_envs,
        num_steps: rc.ppo.num_steps,
        seed: rc.seed,
        device: Device::Cpu,
    };
    let overrides: BTreeMap<String, serde_json::Value> =
        rc.rewards.iter().map(|(k, v)| (k.clone(), toml_to_json(v))).collect();
    let hook = HybridReward::build(&spec, &ctx, &overrides)?;
    Ok((env, hook))
}

/// Write `text` to `path` atomically (temp file in the same directory, then rename).
pub fn write_atomic(path: &Path, text: &str) -> Result<(), Failure> {
    hire_report::write_atomic(path, text.as_bytes()).map_err(Failure::from)
}

/// What progress and final lines say instead of a return before the first episode ends.
const NO_EPISODE: &str = "no episode finished yet";

struct Progress {
    bar: Option<indicatif::ProgressBar>,
    last_line: Instant,
    start: Instant,
    start_step: u64,
}

impl Progress {
    fn new(total: u64, done: u64, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  ETA {eta}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_position(done);
            b
        });
        Self { bar, last_line: Instant::now(), start: Instant::now(), start_step: done }
    }

    fn update(&mut self, r: &MetricsRecord, total: u64) {
        let sps = (r.global_step - self.start_step) as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        let episodes = match (r.return_mean, r.success_rate) {
            (Some(ret), succ) => {
                let succ = succ.map(|x| format!("{:.0}%", 100.0 * x)).unwrap_or_else(|| "-".into());
                format!("return {ret:.3}  success {succ}")
            }
            (None, _) => NO_EPISODE.to_string(),
        };
        let msg = format!("{} sps {sps:.0}  {episodes}  episodes {}", r.phase.name(), r.episodes);
        match &self.bar {
            Some(b) => {
                b.set_position(r.global_step);
                b.set_message(msg);
            }
            None => {
                if self.last_line.elapsed().as_secs_f64() >= 10.0 || r.global_step >= total || r.update == 0 {
                    eprintln!("step {}/{total}  {msg}", r.global_step);
                    self.last_line = Instant::now();
                }
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Running means of each component over the run (for summary.json).
#[derive(Default)]
struct ComponentMeans {
    sums: BTreeMap<String, (f64, u64)>,
}

impl ComponentMeans {
    fn add(&mut self, r: &MetricsRecord) {
        for c in &r.components {
            let e = self.sums.entry(c.name.clone()).or_default();
            e.0 += c.mean as f64;
            e.1 += 1;
        }
    }
    fn means(&self) -> BTreeMap<String, f64> {
        self.sums.iter().map(|(k, (s, n))| (k.clone(), s / (*n).max(1) as f64)).collect()
    }
}

pub fn run(a: RunArgs, interrupted: Arc<AtomicBool>) -> Result<(), Failure> {
    run_request(&RunRequest::from(&a), interrupted)
}

/// `hire run` for a request: resolve, build, train through its phases, write `summary.json`.
pub fn run_request(a: &RunRequest, interrupted: Arc<AtomicBool>) -> Result<(), Failure> {
    let (rc, dir, resuming) = match &a.resume {
        Some(dir) => (resumed_config(a, dir)?, dir.clone(), true),
        None => {
            let (rc, dir) = fresh_config(a)?;
            (rc, dir, false)
        }
    };
    // Build env and rewards before touching the disk: their errors are input errors too.
    let (env, hook) = build(&rc, rc.ppo.num_envs).map_err(|f| Failure { code: 2, ..f })?;
    if !resuming && dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(|e| Failure::from(Error::io(&dir, e)))?;
    }
    std::fs::create_dir_all(&dir).map_err(|e| Failure::from(Error::io(&dir, e)))?;
    if !resuming {
        let text = toml::to_string(&rc).map_err(|e| usage(format!("cannot write config.toml: {e}")))?;
        write_atomic(&dir.join("config.toml"), &text)?;
    }
    let ckpt = dir.join("checkpoints").join("last");
    let mut trainer = if resuming {
        Trainer::resume(&ckpt, env, Box::new(hook))?
    } else {
        Trainer::new(rc.ppo.clone(), env, Box::new(hook))?
    };
    trainer.set_checkpoint_dir(Some(ckpt.clone()));
    let components = trainer.component_names();
    let mut writer = if resuming {
        MetricsWriter::resume(&dir, &components, trainer.update_index().checked_sub(1))?
    } else {
        MetricsWriter::create(&dir, &components)?
    };

    let start = Instant::now();
    let start_step = trainer.global_step();
    let outcome = train_phases(&rc, &mut trainer, &mut writer, a.quiet, &interrupted);
    finish(&rc, &dir, &trainer, outcome, start, start_step, &interrupted)
}

/// `--resume DIR`: the run's own `config.toml`, checked against the command line and for a
/// checkpoint to continue from.
fn resumed_config(a: &RunRequest, dir: &Path) -> Result<RunConfig, Failure> {
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        usage(format!("--resume {}: cannot read config.toml ({e}); is it a run directory?", dir.display()))
    })?;
    let rc: RunConfig = toml::from_str(&text).map_err(|e| usage(format!("{}: {}", path.display(), e.message())))?;
    let given = a.parsed_spec()?.to_string();
    if given != rc.spec || env_dir_name(&a.env) != env_dir_name(&rc.env) {
        return Err(usage(format!(
            "--resume {}: that run is `{}` on {}, not `{given}` on {}",
            dir.display(),
            rc.spec,
            rc.env,
            a.env
        )));
    }
    if let Some(steps) = a.steps.or(a.finetune_steps)
        && steps != rc.steps
    {
        return Err(usage(format!(
            "--resume {}: the run was started with {} steps; a resumed run keeps its budget (got {steps})",
            dir.display(),
            rc.steps
        )));
    }
    if !dir.join("checkpoints/last/state.json").exists() {
        return Err(usage(format!(
            "--resume {}: no checkpoint in checkpoints/last; start it again with --force",
            dir.display()
        )));
    }
    Ok(rc)
}

/// A new run: the resolved config and its directory, which must not exist unless `--force`.
fn fresh_config(a: &RunRequest) -> Result<(RunConfig, PathBuf), Failure> {
    let rc = resolve_request(a)?;
    let dir = a.run_dir()?;
    if dir.exists() && !a.force {
        return Err(usage(format!(
            "{} already exists; pass --resume {} to continue it or --force to start over",
            dir.display(),
            dir.display()
        )));
    }
    Ok((rc, dir))
}

/// One training phase: (phase, reward mode, global step to train until, the phase's steps).
type PhasePlan = (Phase, RewardMode, u64, u64);

/// Phases: one, or intrinsic-only pre-training then extrinsic-only fine-tuning.
fn phases(rc: &RunConfig) -> Vec<PhasePlan> {
    if rc.pretrain_steps > 0 {
        vec![
            (Phase::Pretrain, RewardMode::Intrinsic, rc.pretrain_steps, rc.pretrain_steps),
            (Phase::Finetune, RewardMode::Extrinsic, rc.pretrain_steps + rc.steps, rc.steps),
        ]
    } else {
        vec![(Phase::Train, rc.ppo.mode, rc.steps, rc.steps)]
    }
}

/// What the training loop leaves for the summary.
struct Outcome {
    /// The trainer's result (the first error ends the run).
    result: Result<(), Error>,
    /// A metrics write that failed (it ends the run too).
    write_err: Option<Error>,
    means: ComponentMeans,
    /// Episodes finished, as of the last record.
    last_episodes: u64,
}

/// Train through the phases not yet done, writing each update's record and showing progress,
/// until done, an error, a failed write or Ctrl-C.
fn train_phases(
    rc: &RunConfig,
    trainer: &mut Trainer,
    writer: &mut MetricsWriter,
    quiet: bool,
    interrupted: &AtomicBool,
) -> Outcome {
    let phases = phases(rc);
    let total = phases.last().map(|p| p.2).unwrap_or(0);
    let mut progress = Progress::new(total, trainer.global_step(), quiet);
    let mut means = ComponentMeans::default();
    let mut write_err: Option<Error> = None;
    let mut last_episodes = 0u64;
    let mut result: Result<(), Error> = Ok(());
    for (phase, mode, until, steps) in phases {
        if trainer.global_step() >= until || interrupted.load(Ordering::SeqCst) {
            continue;
        }
        if trainer.phase() != phase {
            trainer.set_phase(phase, mode, steps);
        }
        let mut on_update = |r: &MetricsRecord| {
            if let Err(e) = writer.write(r) {
                write_err = Some(e);
                return ControlFlow::Break(());
            }
            means.add(r);
            last_episodes = r.episodes;
            progress.update(r, total);
            if interrupted.load(Ordering::SeqCst) { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
        };
        result = trainer.train_until(until, &mut on_update);
        if result.is_err() || write_err.is_some() {
            break;
        }
    }
    progress.finish();
    Outcome { result, write_err, means, last_episodes }
}

/// After training: a post-mortem checkpoint on failure, `summary.json`, the final line, and the
/// run's error as the exit (1).
fn finish(
    rc: &RunConfig,
    dir: &Path,
    trainer: &Trainer,
    outcome: Outcome,
    start: Instant,
    start_step: u64,
    interrupted: &AtomicBool,
) -> Result<(), Failure> {
    let (status, error) = match (&outcome.result, &outcome.write_err) {
        (Err(e), _) => ("failed", Some(e.to_string())),
        (_, Some(e)) => ("failed", Some(e.to_string())),
        _ if interrupted.load(Ordering::SeqCst) => ("interrupted", None),
        _ => ("complete", None),
    };
    if outcome.result.is_err() {
        // Keep what was learnt: the last good checkpoint stays in `last`; this one is for post-mortems.
        let _ = trainer.save_checkpoint(&dir.join("checkpoints").join("failed"));
    }
    let (ret, _, succ, _) = trainer.episodes().summary();
    let wall = start.elapsed().as_secs_f64();
    let done = trainer.global_step();
    let summary = RunSummary {
        spec: rc.spec.clone(),
        env: env_dir_name(&rc.env),
        seed: rc.seed,
        steps: done,
        wall_s: wall,
        sps: (done - start_step) as f64 / wall.max(1e-9),
        episodes: outcome.last_episodes,
        return_mean: ret.unwrap_or(f64::NAN),
        success_rate: succ.unwrap_or(f64::NAN),
        components: outcome.means.means(),
        status: Some(status.to_string()),
        error: error.clone(),
        num_envs: Some(rc.ppo.num_envs as u64),
        threads: Some(rc.ppo.resolved_threads() as u64),
        pretrain_steps: (rc.pretrain_steps > 0).then_some(rc.pretrain_steps),
        finetune_steps: (rc.pretrain_steps > 0).then_some(rc.steps),
        extra: BTreeMap::new(),
    };
    summary.write(&dir.join(hire_core::run::SUMMARY_FILE))?;
    let episodes = match (ret, succ) {
        (Some(r), Some(s)) => format!("return {r:.3}, success {s:.2}"),
        (Some(r), None) => format!("return {r:.3}"),
        (None, _) => NO_EPISODE.to_string(),
    };
    let line = format!(
        "{status}: {} on {} seed {}: {done} steps in {wall:.1} s ({:.0} sps), {episodes} -> {}",
        rc.spec,
        rc.env,
        rc.seed,
        summary.sps,
        dir.display()
    );
    eprintln!("{line}");
    match error {
        Some(e) => Err(Failure { code: 1, message: e }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (rollout, minibatch size) that `hire run N --env DoorKey-8x8` resolves to.
    fn shape(num_envs: Option<usize>, set: &[&str]) -> (usize, usize) {
        let mut r = RunRequest::new("N", "DoorKey-8x8", 0);
        r.num_envs = num_envs;
        r.set = set.iter().map(|s| s.to_string()).collect();
        let rc = resolve_request(&r).unwrap();
        (rc.ppo.batch_size(), rc.ppo.minibatch_size)
    }

    #[test]
    fn another_rollout_shape_keeps_the_presets_eight_minibatches() {
        // The MiniGrid preset: 256 x 32 in minibatches of 1024.
        assert_eq!(shape(None, &[]), (8192, 1024));
        assert_eq!(shape(Some(32), &[]), (1024, 128));
        assert_eq!(shape(Some(16), &["num_steps=128"]), (2048, 256));
        assert_eq!(shape(Some(512), &[]), (16384, 2048));
        assert_eq!(shape(Some(2), &["num_steps=2"]), (4, 1));
        // A size given is kept, wherever it is given.
        assert_eq!(shape(Some(32), &["minibatch_size=1024"]), (1024, 1024));
        assert_eq!(shape(Some(32), &["minibatch_size=64"]), (1024, 64));
    }
}
