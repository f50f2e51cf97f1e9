//! PPO configuration: the paper's presets (Appendix B, table "ppo_params"), TOML round-trip,
//! and validation with one-line errors naming the field.

use serde::{Deserialize, Serialize};

use hire_core::{Error, Result};
use hire_nn::EncoderKind;

use crate::loss::LossCoefs;

/// Which rewards PPO trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum RewardMode {
    /// `r = ext_scale * E + beta_u * f(I)` (the default).
    #[default]
    Mixed,
    /// `r = beta_u * f(I)` only (unsupervised pre-training).
    Intrinsic,
    /// `r = ext_scale * E` only; the reward hook is not called at all.
    Extrinsic,
}

/// How the intrinsic reward reaches the policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Mixing {
    /// hire's default: the critic has a second value head for `beta_u * f(I)` with its own GAE
    /// (`gamma_int`, returns continuing across episode ends unless `int_episodic`, value loss
    /// unclipped), and the policy follows `c_ext * A_ext + c_int * A_int`, as RND (Burda et al.
    /// 2019) and CleanRL's RND PPO do. Ending an episode then costs the agent no future bonus,
    /// so the bonus does not pay it to avoid the goal (see docs/faithfulness.md).
    /// `f(I)` is scaled by `int_norm` first, and the mixed advantage is normalised per
    /// minibatch only with `norm_adv_bonus`.
    #[default]
    TwoHead,
    /// The paper's eq. (2) literally: `r = ext_scale * E + beta_u * f(I)` before GAE, one value
    /// head, returns cut at episode ends (`int_episodic`, `gamma_int`, `c_ext`, `c_int` unused).
    Paper,
}

impl Mixing {
    /// The name used in configs (`two-head`, `paper`).
    pub fn name(self) -> &'static str {
        match self {
            Mixing::TwoHead => "two-head",
            Mixing::Paper => "paper",
        }
    }
}

/// How the intrinsic stream of two-head mixing is scaled before `beta_u` weighs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum IntNorm {
    /// hire's default: `f(I)` divided by a running std of its discounted return, per env, as
    /// RND (Burda et al. 2019) does. Every reward and every fusion then reaches the critic at the
    /// same scale, so `beta` alone sets the bonus's weight (docs/study-log.md, §2).
    #[default]
    ReturnStd,
    /// `f(I)` as the fusion gives it (the modules' own normalisers only).
    None,
}

/// How the actor-critic's weights are drawn (`PpoConfig::init`). Both are orthogonal with zero
/// biases; they differ in the gains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PolicyInit {
    /// CleanRL's ppo.py (the default): gain sqrt 2 in the encoder, 0.01 for the policy head and 1
    /// for the value head, so the first policy is near uniform in every state.
    #[default]
    Cleanrl,
    /// The authors' library (rllte's `orthogonal` init): convs at gain sqrt 2, every linear layer
    /// at gain 1, the policy head too, so the first policy already prefers some actions in each
    /// state (docs/faithfulness.md).
    Rllte,
}

/// The policy encoder (`PpoConfig::network`): `auto` ([`EncoderKind::for_policy`] of the env's
/// observation space) or a named encoder, as the reward modules' `encoder`.
pub type Network = hire_nn::EncoderChoice;

/// Training phase, recorded in every metrics line (hire-run's, beside the metrics row).
pub use hire_run::Phase;

/// Every PPO setting. Unknown keys in a TOML file are errors; missing keys take the `minigrid`
/// preset's value (load a preset with [`PpoConfig::preset`] and override fields instead when the
/// env family is not MiniGrid).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Name of the preset these values started from (informational).
    pub preset: String,
    pub num_envs: usize,
    /// Rollout length T per env.
    pub num_steps: usize,
    /// Environment steps of the main phase (sets the learning-rate annealing horizon).
    pub total_steps: u64,
    /// Intrinsic-only pre-training steps before the main phase (ALE-5: 5M; 0 = none). Used by the CLI.
    pub pretrain_steps: u64,
    pub lr: f64,
    /// Linear learning-rate annealing to 0 over the phase, as CleanRL.
    pub anneal_lr: bool,
    pub gamma: f64,
    pub gae_lambda: f64,
    /// Samples per minibatch (the paper's "batch size"); a rollout is `num_envs * num_steps`.
    pub minibatch_size: usize,
    /// Rows per forward and backward pass within a minibatch (0 = the whole minibatch). The
    /// parts' gradients are summed before the minibatch's one clip and Adam step, so the update
    /// is the same up to rounding while only one part's activations are held: bounded memory
    /// for frames.
    pub micro_batch_size: usize,
    pub update_epochs: usize,
    /// Normalise advantages per minibatch (see [`PpoConfig::normalises_advantages`]).
    pub norm_adv: bool,
    /// Two-head mixing with both rewards: normalise the mixed advantage `c_ext A_ext + c_int
    /// A_int` per minibatch too (false, the default). While the goal is unseen `A_ext` is ~0,
    /// and normalising would blow the bonus's noise up to unit scale whatever `beta` is.
    pub norm_adv_bonus: bool,
    /// Policy ratio clip.
    pub clip_coef: f64,
    /// Clip the value loss (range `vf_clip`).
    pub clip_vloss: bool,
    pub vf_clip: f64,
    pub ent_coef: f64,
    /// The advantage std at which `ent_coef` has its full weight (0 = always full, the
    /// default). Where the policy's advantage is not normalised and the rollout's std is below
    /// it, the entropy bonus shrinks in proportion: `ent_coef * min(1, std(A) / ent_ref_std)`
    /// ([`PpoConfig::ent_coef_for`]). Before the first success the policy follows the bonus's
    /// advantage alone, whose std is ~0.04 under two-head mixing, and a full entropy bonus keeps
    /// it near uniform; after, the goal's advantage is past the reference and nothing changes
    /// (docs/study-log.md §21, probe 8).
    pub ent_ref_std: f64,
    pub vf_coef: f64,
    pub max_grad_norm: f64,
    pub adam_eps: f64,
    /// Stop the epochs of an update early once the approximate KL exceeds this (0 = never).
    pub target_kl: f64,
    /// Intrinsic weight at update 0; `beta_u = beta0 * (1 - kappa)^u`.
    pub beta0: f64,
    pub kappa: f64,
    pub mode: RewardMode,
    /// Multiplier of the extrinsic reward: 10 in the MiniGrid preset, 1 elsewhere; logged returns
    /// stay the env's own. Two-head mixing does not normalise the policy's advantage, so this
    /// scale sets what the entropy bonus weighs against a learnt path: at 10 a learnt MiniGrid
    /// path's advantage has a std of ~1.2-1.5, so `ent_coef` weighs what it weighs in CleanRL's
    /// normalised PPO. At 1 the bonus pulls a learnt policy back to near uniform again and again;
    /// at 100 (the authors' MiniGrid wrapper) the policy turns deterministic before it has solved
    /// every layout. Before the first success `A_ext` is 0 at any scale, so exploration is
    /// unchanged (docs/study-log.md §21).
    pub ext_scale: f64,
    /// How `beta_u * f(I)` reaches the policy: `two-head` (default) or the paper's one-head sum.
    pub mixing: Mixing,
    /// Two-head mixing: intrinsic returns cut at episode ends (true) or continuing across them
    /// (false, the default, as RND).
    pub int_episodic: bool,
    /// Two-head mixing: how `f(I)` is scaled before `beta_u` (`return-std`, the default, or `none`).
    pub int_norm: IntNorm,
    /// Two-head mixing: discount of the intrinsic stream.
    pub gamma_int: f64,
    /// Advantage weights of the two-head critic: `c_ext * A_ext + c_int * A_int`.
    pub c_ext: f64,
    pub c_int: f64,
    /// Bootstrap truncated episodes with `V(final obs)` (CleanRL treats truncation as termination).
    pub bootstrap_truncated: bool,
    /// Policy encoder: `auto` (from the obs space) or an encoder name (`espeholt` for the peer
    /// comparison, `minigrid`, `impala`, `nature`, `mnih`, `mlp`).
    pub network: Network,
    /// Encoder output size (0 = the network's own).
    pub latent: usize,
    /// Initial weights of the actor-critic: `cleanrl` (the default) or `rllte` (the authors').
    pub init: PolicyInit,
    /// Observation multiplier; 0 = auto (1/255 when the space's high is 255, else 1).
    pub obs_scale: f64,
    /// Random-action warm-up steps per env for observation normalisers (0 = `20 * num_steps`).
    pub warmup_steps: usize,
    /// Worker threads (0 = one per core the OS gives the process). With more than one, the reward
    /// modules' training runs beside the PPO update, their scoring is spread over the threads, and
    /// an idle worker takes halves of large GEMMs and of Adam's passes (`hire_nn::par`); no GEMM
    /// spreads over threads by itself ([`crate::set_threads`]). Results do not depend on it.
    pub threads: usize,
    /// Write a checkpoint every this many updates (0 = only by the clock below and at the end).
    pub checkpoint_every: u64,
    /// Also write one when this many minutes of wall time have passed since the last (0 = never
    /// by the clock), so that a killed or crashed long run resumes from at most this far back
    /// (`--resume`). Saving does not change the run.
    pub checkpoint_minutes: f64,
    pub seed: u64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self::minigrid()
    }
}

impl PpoConfig {
    /// Largest `num_envs` accepted: hire-core's, which the Python package checks too.
    pub const MAX_ENVS: usize = hire_core::MAX_ENVS;
    /// Largest rollout (`num_envs * num_steps`) accepted.
    pub const MAX_BATCH: usize = 1 << 24;
    /// Largest `threads` accepted: each is an OS thread with its own stack, and past the cores
    /// they only take turns.
    pub const MAX_THREADS: usize = 1024;

    /// Preset names.
    pub const PRESETS: [&'static str; 4] = ["minigrid", "procgen", "ale5", "classic"];

    /// The paper's MiniGrid column (clip 0.1 as the authors' MiniGrid runs in RLeXplore).
    pub fn minigrid() -> Self {
        Self {
            preset: "minigrid".into(),
            num_envs: 256,
            num_steps: 32,
            total_steps: 10_000_000,
            pretrain_steps: 0,
            lr: 2.5e-4,
            anneal_lr: true,
            gamma: 0.99,
            gae_lambda: 0.95,
            minibatch_size: 1024,
            micro_batch_size: 0,
            update_epochs: 4,
            norm_adv: true,
            norm_adv_bonus: false,
            clip_coef: 0.1,
            clip_vloss: true,
            vf_clip: 0.1,
            ent_coef: 0.01,
            ent_ref_std: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            adam_eps: 1e-5,
            target_kl: 0.0,
            beta0: 0.25,
            kappa: 0.0,
            mode: RewardMode::Mixed,
            // A learnt path's advantage at unit scale (the field's docs; docs/study-log.md §21).
            ext_scale: 10.0,
            mixing: Mixing::TwoHead,
            int_episodic: false,
            int_norm: IntNorm::ReturnStd,
            gamma_int: 0.99,
            c_ext: 2.0,
            c_int: 1.0,
            bootstrap_truncated: true,
            network: Network::Auto,
            latent: 0,
            init: PolicyInit::Cleanrl,
            obs_scale: 0.0,
            warmup_steps: 0,
            threads: 0,
            checkpoint_every: 0,
            checkpoint_minutes: 10.0,
            seed: 0,
        }
    }

    /// The paper's Procgen column (policy clip 0.2 as the library's Procgen config).
    pub fn procgen() -> Self {
        Self {
            preset: "procgen".into(),
            num_envs: 64,
            num_steps: 256,
            total_steps: 25_000_000,
            lr: 5e-4,
            gamma: 0.999,
            minibatch_size: 2048,
            // IMPALA on 2048 frames of 64x64x3 at once holds ~14 GB of activations; in parts of 64
            // the update is faster and a run's peak RSS is ~3 GB (docs/speed.md, "Procgen memory").
            micro_batch_size: 64,
            update_epochs: 3,
            clip_coef: 0.2,
            vf_clip: 0.2,
            beta0: 0.1,
            gamma_int: 0.99,
            ext_scale: 1.0,
            ..Self::minigrid()
        }
    }

    /// The paper's ALE-5 column (5M steps after 5M intrinsic-only pre-training).
    pub fn ale5() -> Self {
        Self {
            preset: "ale5".into(),
            num_envs: 8,
            num_steps: 128,
            total_steps: 5_000_000,
            pretrain_steps: 5_000_000,
            minibatch_size: 256,
            beta0: 0.1,
            ext_scale: 1.0,
            ..Self::minigrid()
        }
    }

    /// Small classic-control tasks through Gymnasium (`gym:CartPole-v1`): CleanRL ppo.py's defaults.
    pub fn classic() -> Self {
        Self {
            preset: "classic".into(),
            num_envs: 4,
            num_steps: 128,
            total_steps: 500_000,
            minibatch_size: 128,
            clip_coef: 0.2,
            vf_clip: 0.2,
            beta0: 0.1,
            ext_scale: 1.0,
            ..Self::minigrid()
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        match name.to_ascii_lowercase().as_str() {
            "minigrid" => Ok(Self::minigrid()),
            "classic" => Ok(Self::classic()),
            "procgen" => Ok(Self::procgen()),
            "ale5" | "ale-5" | "ale" => Ok(Self::ale5()),
            _ => {
                Err(Error::Config(format!("unknown PPO preset `{name}`; expected one of {}", Self::PRESETS.join(", "))))
            }
        }
    }

    /// Parse TOML (unknown keys are errors); missing keys come from `base`.
    pub fn from_toml_over(base: &Self, text: &str) -> Result<Self> {
        let over: toml::Table = toml::from_str(text).map_err(|e| Error::Config(first_line(&e.to_string())))?;
        let mut v = toml::Table::try_from(base).map_err(|e| Error::Config(e.to_string()))?;
        for (k, val) in over {
            if !v.contains_key(&k) {
                let keys: Vec<&str> = v.keys().map(|s| s.as_str()).collect();
                let near = hire_core::registry::closest(&k, keys.iter().copied(), 3);
                return Err(Error::Config(format!(
                    "unknown PPO key `{k}`; did you mean {}?",
                    hire_core::registry::quote(&near)
                )));
            }
            v.insert(k, val);
        }
        let cfg: Self = v.try_into().map_err(|e: toml::de::Error| Error::Config(first_line(e.message())))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Set one field from a `key=value` string (value parsed as TOML, bare words as strings).
    pub fn set(&mut self, key: &str, value: &str) -> Result<()> {
        let raw = format!("{key} = {value}");
        let text = if toml::from_str::<toml::Table>(&raw).is_ok() {
            raw
        } else {
            format!("{key} = {}", toml::Value::String(value.to_string()))
        };
        // A value the field's type refuses says so without the field's name: add it.
        *self = Self::from_toml_over(self, &text).map_err(|e| match e {
            Error::Config(m) if !m.contains(&format!("`{key}`")) => Error::Config(format!("`{key}`: {m}")),
            e => e,
        })?;
        Ok(())
    }

    /// TOML text of every field (the resolved config written next to a run).
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::Config(e.to_string()))
    }

    /// The PPO loss's coefficients for an update whose rollout advantage has std `adv_std`
    /// (the entropy weight is [`PpoConfig::ent_coef_for`]'s). Value clipping is the extrinsic
    /// head's only: a second, intrinsic head is unclipped (`crate::loss`).
    pub fn loss_coefs(&self, adv_std: f32, heads: usize, mode: RewardMode) -> LossCoefs {
        LossCoefs {
            clip_coef: self.clip_coef,
            clip_vloss: self.clip_vloss,
            vf_clip: self.vf_clip,
            clipped_heads: 1,
            ent_coef: self.ent_coef_for(adv_std, heads, mode),
            vf_coef: self.vf_coef,
        }
    }

    /// The policy encoder for an obs space (`network`, or the space's default when `auto`).
    pub fn encoder_kind(&self, space: &hire_core::ObsSpace) -> EncoderKind {
        self.network.or_auto(EncoderKind::for_policy(space))
    }

    /// The observation multiplier (`obs_scale`, or for 0: 1/255 for u8 frames, 1 otherwise).
    pub fn obs_scale_for(&self, space: &hire_core::ObsSpace) -> f32 {
        if self.obs_scale > 0.0 {
            self.obs_scale as f32
        } else if space.dtype == hire_core::space::ObsDtype::U8 && space.high >= 255.0 {
            1.0 / 255.0
        } else {
            1.0
        }
    }

    /// Samples per rollout.
    pub fn batch_size(&self) -> usize {
        self.num_envs * self.num_steps
    }

    /// Worker threads actually used (`threads`, or the available cores for 0).
    pub fn resolved_threads(&self) -> usize {
        match self.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        }
    }

    /// Warm-up steps per env actually used.
    pub fn warmup_steps_per_env(&self) -> usize {
        if self.warmup_steps == 0 { 20 * self.num_steps } else { self.warmup_steps }
    }

    /// Is the advantage normalised per minibatch, for a critic of `heads` value heads in reward
    /// `mode`? As CleanRL (`norm_adv`) when the policy follows one signal: one head (extrinsic
    /// only, or the paper's eq. 2), intrinsic-only pre-training, extrinsic-only fine-tuning.
    /// When it follows the extrinsic and the intrinsic advantage side by side, only with
    /// `norm_adv_bonus`: then `beta` keeps the weight it gives the bonus.
    pub fn normalises_advantages(&self, heads: usize, mode: RewardMode) -> bool {
        self.norm_adv && (heads == 1 || mode != RewardMode::Mixed || self.norm_adv_bonus)
    }

    /// The entropy coefficient of an update whose rollout advantage has std `adv_std`:
    /// `ent_coef * min(1, adv_std / ent_ref_std)` where the advantage reaches the policy
    /// unnormalised and `ent_ref_std > 0`, `ent_coef` otherwise. A normalised advantage has
    /// unit std whatever `adv_std` is, so there the bonus keeps the weight CleanRL gives it.
    pub fn ent_coef_for(&self, adv_std: f32, heads: usize, mode: RewardMode) -> f64 {
        if self.ent_ref_std <= 0.0 || self.normalises_advantages(heads, mode) {
            return self.ent_coef;
        }
        let std = if adv_std.is_finite() { adv_std as f64 } else { self.ent_ref_std };
        self.ent_coef * (std / self.ent_ref_std).min(1.0)
    }

    /// `beta_u = beta0 * (1 - kappa)^u`.
    pub fn beta(&self, update: u64) -> f64 {
        self.beta0 * (1.0 - self.kappa).powf(update as f64)
    }

    /// Check every value; the error names the field and the allowed range.
    pub fn validate(&self) -> Result<()> {
        fn bad(field: &str, want: &str, got: impl std::fmt::Display) -> Result<()> {
            Err(Error::Config(format!("`{field}` must be {want}, got {got}")))
        }
        let pos_usize = [
            ("num_envs", self.num_envs),
            ("num_steps", self.num_steps),
            ("minibatch_size", self.minibatch_size),
            ("update_epochs", self.update_epochs),
        ];
        for (f, v) in pos_usize {
            if v == 0 {
                return bad(f, "at least 1", v);
            }
        }
        // Sizes a machine can hold: the rollout buffers are `num_envs * num_steps` long.
        if self.num_envs > Self::MAX_ENVS {
            return bad("num_envs", &format!("at most {}", Self::MAX_ENVS), self.num_envs);
        }
        if self.threads > Self::MAX_THREADS {
            return bad("threads", &format!("at most {} (0 = one per core)", Self::MAX_THREADS), self.threads);
        }
        if self.num_envs.checked_mul(self.num_steps).is_none_or(|b| b > Self::MAX_BATCH) {
            return bad(
                "num_steps",
                &format!("such that num_envs * num_steps is at most {}", Self::MAX_BATCH),
                self.num_steps,
            );
        }
        if self.minibatch_size > self.batch_size() {
            return bad(
                "minibatch_size",
                &format!("at most num_envs * num_steps = {}", self.batch_size()),
                self.minibatch_size,
            );
        }
        let positive = [
            ("lr", self.lr),
            ("clip_coef", self.clip_coef),
            ("vf_clip", self.vf_clip),
            ("max_grad_norm", self.max_grad_norm),
            ("adam_eps", self.adam_eps),
        ];
        for (f, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(f, "a positive number", v);
            }
        }
        let non_negative = [
            ("ent_coef", self.ent_coef),
            ("ent_ref_std", self.ent_ref_std),
            ("vf_coef", self.vf_coef),
            ("beta0", self.beta0),
            ("target_kl", self.target_kl),
            ("c_ext", self.c_ext),
            ("c_int", self.c_int),
            ("obs_scale", self.obs_scale),
            ("checkpoint_minutes", self.checkpoint_minutes),
        ];
        for (f, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(f, "a number >= 0", v);
            }
        }
        for (f, v) in [("gamma", self.gamma), ("gamma_int", self.gamma_int)] {
            if !(v > 0.0 && v <= 1.0) {
                return bad(f, "in (0, 1]", v);
            }
        }
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            return bad("gae_lambda", "in [0, 1]", self.gae_lambda);
        }
        if !(0.0..1.0).contains(&self.kappa) {
            return bad("kappa", "in [0, 1)", self.kappa);
        }
        if !self.ext_scale.is_finite() {
            return bad("ext_scale", "finite", self.ext_scale);
        }
        Ok(())
    }
}

fn first_line(s: &str) -> String {
    s.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ").replace("  ", " ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_match_the_paper_table() {
        let m = PpoConfig::preset("minigrid").unwrap();
        assert_eq!(
            (m.num_envs, m.num_steps, m.total_steps, m.minibatch_size, m.update_epochs),
            (256, 32, 10_000_000, 1024, 4)
        );
        assert_eq!((m.lr, m.gamma, m.vf_clip, m.clip_coef, m.beta0), (2.5e-4, 0.99, 0.1, 0.1, 0.25));
        let p = PpoConfig::preset("procgen").unwrap();
        assert_eq!(
            (p.num_envs, p.num_steps, p.total_steps, p.minibatch_size, p.update_epochs),
            (64, 256, 25_000_000, 2048, 3)
        );
        assert_eq!((p.lr, p.gamma, p.vf_clip, p.beta0), (5e-4, 0.999, 0.2, 0.1));
        let a = PpoConfig::preset("ale5").unwrap();
        assert_eq!(
            (a.num_envs, a.num_steps, a.total_steps, a.pretrain_steps, a.minibatch_size),
            (8, 128, 5_000_000, 5_000_000, 256)
        );
        assert_eq!((a.lr, a.gamma, a.vf_clip, a.beta0), (2.5e-4, 0.99, 0.1, 0.1));
        // MiniGrid's goal at x10 (docs/study-log.md §21); the other families at their own scale.
        assert_eq!((m.ext_scale, p.ext_scale, a.ext_scale, PpoConfig::classic().ext_scale), (10.0, 1.0, 1.0, 1.0));
        for c in [m, p, a] {
            c.validate().unwrap();
            assert_eq!(
                (c.gae_lambda, c.ent_coef, c.vf_coef, c.max_grad_norm, c.adam_eps),
                (0.95, 0.01, 0.5, 0.5, 1e-5)
            );
        }
        assert!(PpoConfig::preset("atari").unwrap_err().to_string().contains("minigrid, procgen, ale5"));
    }

    #[test]
    fn the_entropy_bonus_shrinks_with_a_small_unnormalised_advantage_only() {
        let mut c = PpoConfig::minigrid();
        let two = |c: &PpoConfig, std: f32| c.ent_coef_for(std, 2, RewardMode::Mixed);
        assert_eq!((two(&c, 0.04), two(&c, 3.0)), (0.01, 0.01), "off by default");
        c.set("ent_ref_std", "0.4").unwrap();
        assert!((two(&c, 0.04) - 0.001).abs() < 1e-9, "0.04 / 0.4 of the full weight: {}", two(&c, 0.04));
        assert_eq!((two(&c, 0.4), two(&c, 1.5)), (0.01, 0.01), "never more than ent_coef");
        assert_eq!(two(&c, f32::NAN), 0.01, "a non-finite std leaves the weight as it is");
        assert_eq!(c.ent_coef_for(0.04, 1, RewardMode::Mixed), 0.01, "one head: the advantage is normalised");
        assert_eq!(c.ent_coef_for(0.04, 2, RewardMode::Intrinsic), 0.01, "pre-training normalises too");
        c.set("norm_adv_bonus", "true").unwrap();
        assert_eq!(two(&c, 0.04), 0.01, "a normalised mixed advantage has unit std");
        assert!(c.set("ent_ref_std", "-1").unwrap_err().to_string().contains("`ent_ref_std`"));
    }

    #[test]
    fn toml_round_trips_and_rejects_unknown_keys() {
        let c = PpoConfig::procgen();
        let text = c.to_toml().unwrap();
        assert_eq!(PpoConfig::from_toml_over(&PpoConfig::minigrid(), &text).unwrap(), c);
        let e = PpoConfig::from_toml_over(&c, "learning_rate = 0.1").unwrap_err().to_string();
        assert!(e.contains("unknown PPO key `learning_rate`") && !e.contains('\n'), "{e}");
        let over = PpoConfig::from_toml_over(&c, "lr = 0.001\nnetwork = \"espeholt\"").unwrap();
        assert_eq!((over.lr, over.network.as_str(), over.num_envs), (0.001, "espeholt", 64));
    }

    #[test]
    fn set_parses_values_and_validation_names_the_field() {
        let mut c = PpoConfig::minigrid();
        c.set("kappa", "0.001").unwrap();
        c.set("mode", "intrinsic").unwrap();
        c.set("network", "espeholt").unwrap();
        assert_eq!((c.kappa, c.mode, c.network.as_str()), (0.001, RewardMode::Intrinsic, "espeholt"));
        let cases = [
            ("lr", "-1", "`lr` must be a positive number"),
            ("gamma", "1.5", "`gamma` must be in (0, 1]"),
            ("num_envs", "0", "`num_envs` must be at least 1"),
            ("num_envs", "1152921504606846976", "`num_envs` must be at most 65536"),
            ("num_steps", "100000000", "num_envs * num_steps is at most"),
            ("minibatch_size", "100000", "`minibatch_size` must be at most"),
            ("threads", "15746", "`threads` must be at most 1024"),
            ("kappa", "1", "`kappa` must be in [0, 1)"),
            ("network", "resnet", "`network`: `auto` or an encoder name"),
        ];
        for (k, v, want) in cases {
            let e = c.clone().set(k, v).unwrap_err().to_string();
            assert!(e.contains(want), "{k}={v}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
        assert!(c.clone().set("mode", "both").is_err());
        c.set("mixing", "paper").unwrap();
        assert_eq!(c.mixing, Mixing::Paper);
        let e = c.clone().set("mixing", "one-head").unwrap_err().to_string();
        assert!(e.contains("two-head") && e.contains("paper") && !e.contains('\n'), "{e}");
        assert_eq!(c.init, PolicyInit::Cleanrl);
        c.set("init", "rllte").unwrap();
        assert_eq!(c.init, PolicyInit::Rllte);
        let e = c.clone().set("init", "xavier").unwrap_err().to_string();
        assert!(e.contains("cleanrl") && e.contains("rllte") && !e.contains('\n'), "{e}");
    }

    #[test]
    fn advantages_are_normalised_unless_the_policy_follows_both_streams() {
        let mut c = PpoConfig::minigrid();
        assert!(c.normalises_advantages(1, RewardMode::Mixed), "one head: the paper's eq. 2 or extrinsic only");
        assert!(c.normalises_advantages(1, RewardMode::Extrinsic));
        assert!(!c.normalises_advantages(2, RewardMode::Mixed), "two heads, both rewards: unnormalised");
        assert!(c.normalises_advantages(2, RewardMode::Intrinsic), "pre-training follows one signal");
        assert!(c.normalises_advantages(2, RewardMode::Extrinsic), "fine-tuning follows one signal");
        c.set("norm_adv_bonus", "true").unwrap();
        assert!(c.normalises_advantages(2, RewardMode::Mixed));
        c.set("norm_adv", "false").unwrap();
        for (h, m) in [(1, RewardMode::Mixed), (2, RewardMode::Mixed), (2, RewardMode::Intrinsic)] {
            assert!(!c.normalises_advantages(h, m), "norm_adv = false turns it off everywhere");
        }
        c.set("int_norm", "none").unwrap();
        assert_eq!(c.int_norm, IntNorm::None);
        let e = c.clone().set("int_norm", "rms").unwrap_err().to_string();
        assert!(e.contains("return-std") && e.contains("none") && !e.contains('\n'), "{e}");
    }

    #[test]
    fn beta_decays_per_update() {
        let mut c = PpoConfig::minigrid();
        assert_eq!(c.beta(0), 0.25);
        c.kappa = 0.5;
        assert_eq!(c.beta(2), 0.0625);
    }
}
