//! A run request resolved into the one [`RunConfig`] that `hire run`, `hire bench` and `hire eval`
//! share: spec, env, preset, config file, `--set` overrides and flags, in that order, all checked
//! before anything is stepped or written.
//!
//! Reward configs have one representation from flag to file: JSON values (what each reward's
//! `default_config` returns and what [`HybridReward::build`] merges), written into `config.toml`
//! and read back by serde alone. TOML has no null, so nulls are dropped when a config is
//! resolved: a missing key means the reward's default when it is merged again.

use std::collections::BTreeMap;
use std::path::Path;

use hire_core::{Device, EnvOptions, HybridReward, RewardContext, Spec, VecEnv, registry};
use hire_ppo::{Phase, PpoConfig, RewardMode};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::failure::Failure;
use crate::request::RunRequest;

/// The name of the resolved config in a run directory (the run directory's layout, hire-run's).
pub use hire_run::CONFIG_FILE;

/// Each reward's configuration by registry name: its defaults merged with the overrides.
pub type RewardConfigs = BTreeMap<String, Value>;

/// One training phase: (phase, reward mode, global step to train until, the phase's steps).
pub type PhasePlan = (Phase, RewardMode, u64, u64);

/// The resolved run, as written to `config.toml` (and read back by `--resume` and `hire eval`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The parsed spec, written in its canonical form.
    #[serde(with = "spec_text")]
    pub spec: Spec,
    pub env: String,
    pub seed: u64,
    /// Training steps after pre-training (the whole budget when there is no pre-training).
    pub steps: u64,
    #[serde(default)]
    pub pretrain_steps: u64,
    pub ppo: PpoConfig,
    /// Each reward's full configuration (defaults merged with overrides).
    #[serde(default)]
    pub rewards: RewardConfigs,
}

/// `Spec` as its canonical text in `config.toml`; reading it back parses it against this
/// binary's registry, so a run whose reward is not linked in fails with the parser's message.
mod spec_text {
    use hire_core::Spec;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(spec: &Spec, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(spec)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Spec, D::Error> {
        let text = String::deserialize(d)?;
        Spec::parse(&text).map_err(serde::de::Error::custom)
    }
}

impl RunConfig {
    /// The `config.toml` of the run directory `dir`; `what` names the command's argument in
    /// the error (`--resume DIR`).
    pub fn load(dir: &Path, what: &str) -> Result<Self, Failure> {
        let path = dir.join(CONFIG_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            usage(format!("{what} {}: cannot read {CONFIG_FILE} ({e}); is it a run directory?", dir.display()))
        })?;
        toml::from_str(&text).map_err(|e| usage(format!("{}: {}", path.display(), e.message())))
    }

    /// Write `config.toml` into `dir`, atomically.
    pub fn write(&self, dir: &Path) -> Result<(), Failure> {
        let text = toml::to_string(self).map_err(|e| usage(format!("cannot write {CONFIG_FILE}: {e}")))?;
        hire_core::fs::write_atomic(&dir.join(CONFIG_FILE), text.as_bytes()).map_err(Failure::from)
    }

    /// The training phases: one, or intrinsic-only pre-training then extrinsic-only fine-tuning.
    pub fn phases(&self) -> Vec<PhasePlan> {
        if self.pretrain_steps > 0 {
            vec![
                (Phase::Pretrain, RewardMode::Intrinsic, self.pretrain_steps, self.pretrain_steps),
                (Phase::Finetune, RewardMode::Extrinsic, self.pretrain_steps + self.steps, self.steps),
            ]
        } else {
            vec![(Phase::Train, self.ppo.mode, self.steps, self.steps)]
        }
    }

    /// The env (with `num_envs` envs) and the reward hook of the run.
    pub fn build(&self, num_envs: usize) -> Result<(Box<dyn VecEnv>, HybridReward), Failure> {
        let env = registry::make_env(&self.env, &EnvOptions { num_envs, ..EnvOptions::default() })?;
        let ctx = RewardContext {
            obs_space: env.obs_space(),
            action_space: env.action_space(),
            num_envs,
            num_steps: self.ppo.num_steps,
            seed: self.seed,
            device: Device::Cpu,
        };
        let hook = HybridReward::build(&self.spec, &ctx, &self.rewards)?;
        Ok((env, hook))
    }
}

fn usage(e: impl std::fmt::Display) -> Failure {
    Failure::usage(e.to_string())
}

/// Resolve a run request: spec, env, preset, config file, `--set` overrides and flags, in that
/// order; no env is built or stepped and nothing is written.
pub fn resolve_request(a: &RunRequest) -> Result<RunConfig, Failure> {
    let spec = a.parsed_spec()?;
    registry::env_family(&a.env)?;
    let mut ppo = PpoConfig::preset(&a.preset_name())?;
    let preset_minibatches = (ppo.batch_size() / ppo.minibatch_size).max(1);
    let mut over = Overrides::default();
    if let Some(path) = &a.options.config {
        apply_config_file(path, &mut ppo, &mut over)?;
    }
    for item in &a.options.set {
        apply_set(item, &mut ppo, &mut over)?;
    }
    let (steps, pretrain) = apply_flags(a, &spec, &mut ppo)?;
    // Another rollout shape than the preset's (`--num-envs`, `num_steps`): keep its number of
    // minibatches, as CleanRL's `num_minibatches` does, unless a size was given. Keeping the
    // size instead would leave a 32 x 32 rollout one minibatch per epoch, 4 Adam steps per
    // update where the preset takes 32 (docs/study-log.md, §3).
    if !over.explicit_minibatch {
        ppo.minibatch_size = (ppo.batch_size() / preset_minibatches).max(1);
    }
    ppo.validate()?;
    let rewards = reward_configs(&spec, &over.rewards)?;
    Ok(RunConfig { spec, env: a.env.clone(), seed: a.seed, steps, pretrain_steps: pretrain, ppo, rewards })
}

/// What `--config` and `--set` give besides PPO fields.
#[derive(Default)]
struct Overrides {
    /// Reward fields by the reward's registry name (merged over its defaults later).
    rewards: RewardConfigs,
    /// Whether `minibatch_size` was given (else it follows the rollout: the preset's number of minibatches).
    explicit_minibatch: bool,
}

/// The `--config` file: PPO fields at top level, `[rewards.<name>]` tables.
#[derive(Deserialize)]
struct ConfigFile {
    #[serde(default, deserialize_with = "reward_tables")]
    rewards: RewardConfigs,
    #[serde(flatten)]
    ppo: toml::Table,
}

/// `rewards` of a config file: a table of `[rewards.<name>]` tables, or a one-line error.
fn reward_tables<'de, D: serde::Deserializer<'de>>(d: D) -> Result<RewardConfigs, D::Error> {
    RewardConfigs::deserialize(d)
        .map_err(|_| serde::de::Error::custom("`rewards` must be a table of `[rewards.<name>]` tables"))
}

/// The configs built into the binary, by the name `--config` takes instead of a path.
pub const BUILT_IN_CONFIGS: [(&str, &str); 3] = [
    // The study's small networks (docs/study-minigrid.md): scripts/study-minigrid.sh,
    // scripts/coverage-grid.sh and `hire bench --peer` run with it.
    ("espeholt-128", include_str!("../configs/espeholt-128.toml")),
    // The paper's formulas in one switch (docs/faithfulness.md).
    ("paper", include_str!("../configs/paper.toml")),
    // The authors' MiniGrid recipe as closely as hire expresses it (docs/study-log.md §21).
    ("rllte", include_str!("../configs/rllte.toml")),
];

/// The text of `--config PATH`: a built-in config's when `PATH` is one's name (a file of that
/// name is read as `./NAME`), else the file's.
fn config_text(path: &Path) -> Result<String, Failure> {
    if let Some((_, text)) = BUILT_IN_CONFIGS.iter().find(|(name, _)| path.as_os_str() == *name) {
        return Ok(text.to_string());
    }
    std::fs::read_to_string(path).map_err(|e| {
        let names: Vec<&str> = BUILT_IN_CONFIGS.iter().map(|(n, _)| *n).collect();
        usage(format!("cannot read --config {}: {e} (built-in configs: {})", path.display(), names.join(", ")))
    })
}

/// `--config FILE`: PPO fields at top level over `ppo`, `[rewards.<name>]` tables into `over`.
fn apply_config_file(path: &Path, ppo: &mut PpoConfig, over: &mut Overrides) -> Result<(), Failure> {
    let shown = path.display();
    let text = config_text(path)?;
    let file: ConfigFile = toml::from_str(&text).map_err(|e| usage(format!("{shown}: {}", e.message())))?;
    for (name, v) in file.rewards {
        if !v.is_object() {
            return Err(usage(format!("{shown}: `rewards.{name}` must be a table (`[rewards.{name}]`)")));
        }
        over.rewards.insert(registry::reward(&name)?.name.to_string(), v);
    }
    let table = file.ppo;
    over.explicit_minibatch |= table.contains_key("minibatch_size");
    if table.contains_key("num_envs") || table.contains_key("num_steps") {
        follow_rollout(ppo, over);
    }
    let n = table.get("num_envs").and_then(toml_count).unwrap_or(ppo.num_envs as u64);
    let t = table.get("num_steps").and_then(toml_count).unwrap_or(ppo.num_steps as u64);
    check_rollout_size(&shown.to_string(), n, t)?;
    let rest = toml::to_string(&table).map_err(usage)?;
    *ppo = PpoConfig::from_toml_over(ppo, &rest).map_err(|e| usage(format!("{shown}: {e}")))?;
    Ok(())
}

/// Before the rollout's shape changes: a minibatch size nobody gave is worked out again from the
/// final shape (`resolve_request`), so the preset's must not refuse a smaller rollout meanwhile.
fn follow_rollout(ppo: &mut PpoConfig, over: &Overrides) {
    if !over.explicit_minibatch {
        ppo.minibatch_size = 1;
    }
}

/// A `--set` value as TOML reads it (`3`, `1e-3`, `true`, `"x"`, `[1, 2]`), else the bare word
/// as a string.
fn set_value(value: &str) -> Value {
    toml::from_str::<BTreeMap<String, Value>>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(value.to_string()))
}

/// One `--set KEY=VALUE`: `reward.field` into `over`, anything else a PPO field of `ppo`.
fn apply_set(item: &str, ppo: &mut PpoConfig, over: &mut Overrides) -> Result<(), Failure> {
    let (key, value) = item.split_once('=').ok_or_else(|| usage(format!("--set `{item}`: expected KEY=VALUE")))?;
    let key = key.trim();
    match key.split_once('.') {
        Some((reward, field)) if registry::find_reward(reward).is_some() => {
            let name = registry::reward(reward)?.name.to_string();
            let slot = over.rewards.entry(name).or_insert_with(|| serde_json::json!({}));
            if let Some(fields) = slot.as_object_mut() {
                fields.insert(field.to_string(), set_value(value));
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
                if let Some(c) = set_value(value.trim()).as_u64() {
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
    if let Some(n) = a.options.num_envs {
        check_rollout_size("--num-envs", n as u64, ppo.num_steps as u64)?;
        ppo.num_envs = n;
    }
    if let Some(b) = a.options.beta0 {
        ppo.beta0 = b;
    }
    if let Some(k) = a.options.kappa {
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

/// Each reward's full config ([`hire_core::hybrid::reward_configs`]: defaults with overrides,
/// checked now), nulls dropped.
fn reward_configs(spec: &Spec, reward_over: &RewardConfigs) -> Result<RewardConfigs, Failure> {
    let merged = hire_core::hybrid::reward_configs(spec, reward_over)?;
    Ok(merged.into_iter().filter_map(|(name, cfg)| without_nulls(cfg).map(|c| (name, c))).collect())
}

/// `v` without its nulls, at any depth (`None` for a null itself).
fn without_nulls(v: Value) -> Option<Value> {
    Some(match v {
        Value::Null => return None,
        Value::Array(a) => Value::Array(a.into_iter().filter_map(without_nulls).collect()),
        Value::Object(o) => {
            Value::Object(o.into_iter().filter_map(|(k, v)| without_nulls(v).map(|v| (k, v))).collect())
        }
        v => v,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (rollout, minibatch size) that `hire run N --env DoorKey-8x8` resolves to.
    fn shape(num_envs: Option<usize>, set: &[&str]) -> (usize, usize) {
        let mut r = RunRequest::new("N", "DoorKey-8x8", 0);
        r.options.num_envs = num_envs;
        r.options.set = set.iter().map(|s| s.to_string()).collect();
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

    #[test]
    fn set_values_take_toml_types_and_bare_words_are_strings() {
        assert_eq!(set_value("3"), serde_json::json!(3));
        assert_eq!(set_value("1e-3"), serde_json::json!(0.001));
        assert_eq!(set_value("true"), serde_json::json!(true));
        assert_eq!(set_value("\"espeholt\""), serde_json::json!("espeholt"));
        assert_eq!(set_value("espeholt"), serde_json::json!("espeholt"));
        assert_eq!(set_value("[1, 2]"), serde_json::json!([1, 2]));
    }

    #[test]
    fn nulls_go_at_any_depth() {
        let v = serde_json::json!({"a": null, "b": [1, null], "c": {"d": null, "e": 2}});
        assert_eq!(without_nulls(v), Some(serde_json::json!({"b": [1], "c": {"e": 2}})));
        assert_eq!(without_nulls(Value::Null), None);
    }

    /// Every registered reward's resolved config goes to `config.toml` and back unchanged, with
    /// an override, in a fusion, and the spec in its canonical form.
    #[test]
    fn a_resolved_config_reads_back_from_its_toml() {
        let names: Vec<&str> = registry::rewards().iter().map(|r| r.name).collect();
        let spec = format!("S({})", names.join(","));
        let mut r = RunRequest::new(spec, "DoorKey-8x8", 3);
        r.options.set = vec!["re3.k=5".into(), "lr=1e-4".into()];
        let rc = resolve_request(&r).unwrap();
        assert_eq!(rc.rewards["re3"]["k"], serde_json::json!(5));
        let text = toml::to_string(&rc).unwrap();
        let back: RunConfig = toml::from_str(&text).unwrap();
        assert_eq!(back.spec, rc.spec);
        assert_eq!(back.rewards, rc.rewards);
        assert_eq!(toml::to_string(&back).unwrap(), text);
        assert!(text.starts_with(&format!("spec = \"{}\"", rc.spec)), "{text}");
    }

    /// `--config`: PPO fields at top level, reward tables by any registered name, then `--set`
    /// over both; a `rewards` that is not a table of tables, or an unknown reward, is refused.
    #[test]
    fn a_config_file_sets_ppo_and_reward_fields() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let mut r = RunRequest::new("S(N,R)", "DoorKey-8x8", 0);
        r.options.config = Some(write("ok.toml", "lr = 1e-4\n[rewards.re3]\nk = 5\n[rewards.N]\nk = 7\n"));
        r.options.set = vec!["re3.k=6".into()];
        let rc = resolve_request(&r).unwrap();
        assert_eq!(rc.ppo.lr, 1e-4);
        assert_eq!((&rc.rewards["re3"]["k"], &rc.rewards["ngu"]["k"]), (&serde_json::json!(6), &serde_json::json!(7)));
        for (text, want) in
            [("rewards = 3\n", "rewards"), ("rewards.re3 = 3\n", "rewards.re3"), ("[rewards.nope]\n", "nope")]
        {
            r.options.config = Some(write("bad.toml", text));
            let f = resolve_request(&r).unwrap_err();
            assert!(f.code == 2 && f.message.contains(want), "{text:?}: {}", f.message);
        }
    }

    /// `--config espeholt-128` resolves to exactly the config that the study's `--set`s gave
    /// (the policy's network and every module's encoder and latent), for every reward, and
    /// `--set`s after it still win; an unknown name says which configs are built in.
    #[test]
    fn the_built_in_small_networks_are_the_studys_sets() {
        let names: Vec<&str> = registry::rewards().iter().map(|r| r.name).collect();
        let mut sets = vec!["network=espeholt".to_string()];
        for m in &names {
            sets.extend([format!("{m}.encoder=espeholt"), format!("{m}.latent=128")]);
        }
        let mut by_sets = RunRequest::new(format!("S({})", names.join(",")), "DoorKey-8x8", 0);
        by_sets.options.num_envs = Some(32);
        by_sets.options.set = sets;
        let mut by_name = by_sets.clone();
        by_name.options.set = Vec::new();
        by_name.options.config = Some("espeholt-128".into());
        let text = |r: &RunRequest| toml::to_string(&resolve_request(r).unwrap()).unwrap();
        assert_eq!(text(&by_name), text(&by_sets));
        assert!(text(&by_name).contains("latent = 128"));
        by_name.options.set = vec!["re3.latent=64".into()];
        assert_eq!(resolve_request(&by_name).unwrap().rewards["re3"]["latent"], serde_json::json!(64));
        by_name.options.config = Some("espeholt-256".into());
        let f = resolve_request(&by_name).unwrap_err();
        assert!(f.code == 2 && f.message.contains("built-in configs: espeholt-128"), "{}", f.message);
    }

    /// `--config paper` is the paper's eq. (2) on the env's own reward, with the papers' ICM and
    /// E3B, whatever the preset's defaults are.
    #[test]
    fn the_built_in_paper_config_gives_the_papers_formulas() {
        let mut r = RunRequest::new("S(I,E)", "DoorKey-8x8", 0);
        r.options.config = Some("paper".into());
        let c = resolve_request(&r).unwrap();
        assert_eq!((c.ppo.mixing, c.ppo.ext_scale), (hire_ppo::config::Mixing::Paper, 1.0));
        assert_eq!(c.rewards["icm"]["first_visit"], serde_json::json!(false));
        assert_eq!(c.rewards["e3b"]["unit_features"], serde_json::json!(false));
        assert_eq!(c.rewards["e3b"]["zero_first"], serde_json::json!(false));
        let default = resolve_request(&RunRequest::new("S(I,E)", "DoorKey-8x8", 0)).unwrap();
        assert_eq!((default.ppo.mixing, default.ppo.ext_scale), (hire_ppo::config::Mixing::TwoHead, 10.0));
    }

    /// `--config rllte` is the authors' recipe: one head, the goal x100, their 4 minibatches of
    /// the 256 x 32 rollout, their init, truncation as termination and their module formulas.
    #[test]
    fn the_built_in_rllte_config_gives_the_authors_recipe() {
        use hire_ppo::config::{Mixing, PolicyInit};
        use serde_json::json;
        let mut r = RunRequest::new("S(N,R,I,E)", "LockedRoom", 0);
        r.options.config = Some("rllte".into());
        let c = resolve_request(&r).unwrap();
        assert_eq!((c.ppo.mixing, c.ppo.ext_scale, c.ppo.init), (Mixing::Paper, 100.0, PolicyInit::Rllte));
        assert_eq!((c.ppo.batch_size(), c.ppo.minibatch_size, c.ppo.bootstrap_truncated), (8192, 2048, false));
        assert_eq!((&c.rewards["re3"]["estimator"], &c.rewards["re3"]["rwd_norm"]), (&json!("kth"), &json!("rms")));
        let p = c.rewards["ngu"]["update_proportion"].as_f64().unwrap();
        assert!((p - 0.1).abs() < 1e-6, "{p}");
        assert_eq!(c.rewards["icm"]["first_visit"], json!(false));
        assert_eq!(c.rewards["e3b"]["unit_features"], json!(false));
        for m in ["icm", "e3b", "re3"] {
            assert_eq!(c.rewards[m]["obs_norm"], json!("none"), "{m}");
        }
        let default = resolve_request(&RunRequest::new("S(N,R,I,E)", "LockedRoom", 0)).unwrap();
        assert_eq!((default.ppo.init, default.ppo.bootstrap_truncated), (PolicyInit::Cleanrl, true));
    }

    #[test]
    fn an_unknown_env_is_named_with_the_closest_ids_before_anything_is_built() {
        let f = resolve_request(&RunRequest::new("N", "DoorKye-8x8", 0)).unwrap_err();
        assert_eq!(f.code, 2);
        assert!(f.message.contains("unknown env `DoorKye-8x8`") && f.message.contains("DoorKey-8x8"), "{}", f.message);
    }
}
