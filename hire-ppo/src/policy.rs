//! A trained policy on its own, for evaluation: the checkpoint's `state.json` (`config`, the
//! evaluation RNG) and `model.safetensors` into an [`Agent`], without the optimiser, the reward
//! hook or the env replay log (`actions.bin`) that [`Trainer::resume`](crate::Trainer::resume)
//! needs to continue training.

use std::path::Path;

use hire_core::{Error, ObsRef, ObsSpace, Result};
use serde::Deserialize;

use crate::agent::{Agent, argmax, sample_categorical};
use crate::config::PpoConfig;
use crate::rng::Pcg32;

use crate::trainer::{FORMAT, POLICY_FORMAT};

#[derive(Deserialize)]
struct Meta {
    format: u32,
    config: PpoConfig,
    #[serde(default)]
    state: Option<EvalState>,
}

#[derive(Deserialize)]
struct EvalState {
    eval_rng: Pcg32,
}

/// A loaded policy: the run's configuration, the agent with the trained weights, and the
/// evaluation RNG where the checkpoint left it (so sampled actions equal the trainer's
/// [`act`](crate::Trainer::act) on the same checkpoint).
pub struct Policy {
    pub config: PpoConfig,
    pub agent: Agent,
    eval_rng: Pcg32,
    actions: usize,
    obs_len: usize,
}

impl std::fmt::Debug for Policy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Policy").field("agent", &self.agent).field("actions", &self.actions).finish()
    }
}

fn read_meta(dir: &Path) -> Result<Meta> {
    let sp = dir.join("state.json");
    let text = std::fs::read_to_string(&sp).map_err(|e| Error::io(&sp, e))?;
    let meta: Meta = serde_json::from_str(&text).map_err(|e| Error::Config(format!("{}: {e}", sp.display())))?;
    if !(POLICY_FORMAT..=FORMAT).contains(&meta.format) {
        return Err(Error::Config(format!(
            "{}: checkpoint format {} (this build reads {POLICY_FORMAT} to {FORMAT})",
            sp.display(),
            meta.format
        )));
    }
    Ok(meta)
}

/// The agent of the checkpoint in `dir` for an env with `obs_space` and `actions` actions, and
/// the run's configuration. Reads only `state.json` and `model.safetensors`.
pub fn load_policy(dir: &Path, obs_space: &ObsSpace, actions: usize) -> Result<(PpoConfig, Agent)> {
    let p = Policy::load(dir, obs_space, actions)?;
    Ok((p.config, p.agent))
}

impl Policy {
    /// See [`load_policy`].
    pub fn load(dir: &Path, obs_space: &ObsSpace, actions: usize) -> Result<Self> {
        let meta = read_meta(dir)?;
        let cfg = meta.config;
        cfg.validate()?;
        if actions == 0 {
            return Err(Error::Env("the env has no actions".into()));
        }
        // As the trainer builds its agent: the same scale, encoder and heads.
        let scale = cfg.obs_scale_for(obs_space);
        let kind = cfg.encoder_kind(obs_space);
        let device = hire_nn::device(hire_core::Device::Cpu)?;
        let model = dir.join("model.safetensors");
        let bad_model =
            |e: candle_core::Error| Error::Backend(format!("{}: {}", model.display(), hire_nn::candle_error(e)));
        // One or two value heads (the trainer picks from the config and the reward hook, which a
        // policy does not need): the saved value layer says which.
        let tensors = candle_core::safetensors::load(&model, &device).map_err(bad_model)?;
        let heads = match tensors.get("value.bias").map(|t| t.dims().to_vec()).as_deref() {
            Some([h @ (1 | 2)]) => *h,
            other => {
                return Err(Error::Config(format!(
                    "{}: `value.bias` has shape {other:?}, expected [1] or [2]",
                    model.display()
                )));
            }
        };
        drop(tensors);
        let mut init_rng = Pcg32::new(cfg.seed, 1);
        let mut agent =
            Agent::new(obs_space, actions, kind, cfg.latent, heads, scale, cfg.init, &device, &mut init_rng)?;
        agent.varmap.load(&model).map_err(bad_model)?;
        let eval_rng = meta.state.map_or_else(|| Pcg32::new(cfg.seed, 3), |s| s.eval_rng);
        Ok(Self { config: cfg, agent, eval_rng, actions, obs_len: obs_space.len() })
    }

    /// Actions for a batch of observations, greedy (arg-max) or sampled from the evaluation RNG.
    pub fn act(&mut self, obs: ObsRef<'_>, greedy: bool) -> Result<Vec<u32>> {
        let len = self.obs_len;
        if len == 0 || obs.is_empty() || !obs.len().is_multiple_of(len) {
            return Err(Error::Invalid(format!("act needs whole observations of {len} values, got {}", obs.len())));
        }
        let b = obs.len() / len;
        let (logp, _) = self.agent.act_host(&self.agent.input(obs, b)?)?;
        let a = self.actions;
        if logp.len() != a * b {
            return Err(Error::Invalid(format!("the policy gives {} log-probabilities for {b} x {a}", logp.len())));
        }
        Ok((0..b)
            .map(|i| {
                let row = &logp[i * a..(i + 1) * a];
                (if greedy { argmax(row) } else { sample_categorical(row, self.eval_rng.uniform_f32()) }) as u32
            })
            .collect())
    }
}
