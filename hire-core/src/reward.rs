//! The intrinsic-reward module trait and its registry entry.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::rollout::{RewardMatrix, Rollout, Transition};
use crate::space::{ActionSpace, ObsRef, ObsSpace};

/// Where networks run. Backends map it to their own device type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Device {
    #[default]
    Cpu,
    Cuda(usize),
}

/// What a reward module is built for.
#[derive(Debug, Clone)]
pub struct RewardContext {
    pub obs_space: ObsSpace,
    pub action_space: ActionSpace,
    pub num_envs: usize,
    pub num_steps: usize,
    /// Seed for this module's networks and sampling (the run seed mixed with the module's position).
    pub seed: u64,
    pub device: Device,
}

/// Training statistics of one `update`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Named scalar losses (e.g. `inverse_loss`, `forward_loss`).
    pub losses: Vec<(String, f32)>,
}

/// A piece of training that may run on any thread (it borrows only what it trains).
pub type UpdateJob<'a> = Box<dyn FnOnce() -> Result<()> + Send + 'a>;

/// An intrinsic reward module with the paper's life cycle.
///
/// Per env step the loop calls [`watch`](Self::watch) (episodic memories live there); per rollout it
/// calls [`compute`](Self::compute) with the networks as they were during the rollout, then
/// [`update`](Self::update) to train them. `compute` returns the module's **normalised** rewards
/// (its own obs/reward normalisers applied), before any fusion or `beta`.
pub trait IntrinsicReward: Send {
    /// Registry name (e.g. `"re3"`).
    fn name(&self) -> &str;

    /// Called after every vector-env step.
    fn watch(&mut self, _step: &Transition<'_>) -> Result<()> {
        Ok(())
    }

    /// Does this module normalise observations with running statistics (and so want the warm-up)?
    fn wants_obs_warmup(&self) -> bool {
        false
    }

    /// Does this module count full states ([`Rollout::state_keys`](crate::Rollout::state_keys))
    /// where the env keeps them? The trainer then asks the env to track them.
    fn wants_state_keys(&self) -> bool {
        false
    }

    /// Feed a batch of observations (`count` of them) from the random-action warm-up.
    fn warmup(&mut self, _obs: ObsRef<'_>, _count: usize) -> Result<()> {
        Ok(())
    }

    /// `T x N` normalised intrinsic rewards for the rollout.
    fn compute(&mut self, rollout: &Rollout) -> Result<RewardMatrix>;

    /// Train the module's networks on the rollout (one epoch by default config).
    fn update(&mut self, _rollout: &Rollout) -> Result<UpdateStats> {
        Ok(UpdateStats::default())
    }

    /// [`update`](Self::update) as parts that touch disjoint state, so they may run on different
    /// threads (a module made of modules, as NGU, gives one per part). Default: one part.
    fn update_parts<'a>(&'a mut self, rollout: &'a Rollout) -> Vec<UpdateJob<'a>> {
        vec![Box::new(move || self.update(rollout).map(drop))]
    }

    /// Write the whole state (networks, optimisers, normalisers, memories) under `dir`.
    fn save(&self, dir: &Path) -> Result<()>;

    /// Restore what [`save`](Self::save) wrote.
    fn load(&mut self, dir: &Path) -> Result<()>;
}

/// A registered reward. Submit one with `inventory::submit!` from any crate.
#[derive(Debug)]
pub struct RewardEntry {
    /// Lower-case full name, unique (e.g. `"ngu"`).
    pub name: &'static str,
    /// One-letter code where it has one (`N`, `R`, `I`, `E`).
    pub code: Option<&'static str>,
    /// Display name (e.g. `"NGU"`).
    pub display: &'static str,
    /// One-line summary.
    pub summary: &'static str,
    /// The crate that registered it (use `env!("CARGO_PKG_NAME")`).
    pub crate_name: &'static str,
    /// Position in the paper's order N, R, I, E (used by `HIRE-<T><n>`); `None` for others.
    pub paper_order: Option<u8>,
    /// Default configuration as JSON (an object).
    pub default_config: fn() -> serde_json::Value,
    /// Build from a context and a full configuration (defaults merged with overrides).
    pub build: fn(&RewardContext, &serde_json::Value) -> Result<Box<dyn IntrinsicReward>>,
}

inventory::collect!(RewardEntry);
