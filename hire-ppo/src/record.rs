//! What one PPO update logs: [`MetricsRecord`] with its [`Timing`] and [`ComponentMetric`]s.
//! Plain data, below both writers of it ([`crate::metrics`] and [`crate::tensorboard`]).

use serde::{Deserialize, Serialize};

use crate::config::Phase;

/// Where one update's wall time went, in seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Stepping the vector env.
    pub env_s: f64,
    /// Policy inference during the rollout (input building, forward, sampling).
    pub inference_s: f64,
    /// Intrinsic reward `compute` and `update` (from the hook).
    pub reward_compute_s: f64,
    pub reward_update_s: f64,
    /// GAE and the PPO epochs.
    pub ppo_s: f64,
    /// Everything of the update, including `watch` and bookkeeping.
    pub total_s: f64,
}

/// One intrinsic component's statistics over the rollout, before fusion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComponentMetric {
    pub name: String,
    pub mean: f32,
    pub std: f32,
}

/// Everything logged per PPO update. Episode statistics are over the last 100 episodes and are
/// `None` until one has finished.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsRecord {
    /// Update index `u` (0 for the first).
    pub update: u64,
    /// Environment steps after this update.
    pub global_step: u64,
    pub phase: Phase,
    /// Environment steps per second of this update (wall clock).
    pub sps: f64,
    /// Episodes finished since the start of training.
    pub episodes: u64,
    pub return_mean: Option<f64>,
    pub return_median: Option<f64>,
    pub success_rate: Option<f64>,
    pub length_mean: Option<f64>,
    /// Distinct agent cells per episode (mean over the window; native MiniGrid only): does the
    /// agent explore at all, whatever the goal.
    #[serde(default)]
    pub explore_cells: Option<f64>,
    /// Distinct (cell, carried object, door states) per episode (mean over the window).
    #[serde(default)]
    pub explore_states: Option<f64>,
    /// Distinct rooms entered per episode, the start room included (mean over the window; native
    /// MiniGrid only): on MultiRoom, how far along the chain of rooms episodes get.
    #[serde(default)]
    pub explore_rooms: Option<f64>,
    pub policy_loss: f32,
    pub value_loss: f32,
    pub entropy: f32,
    pub approx_kl: f32,
    pub clip_frac: f32,
    pub explained_variance: f32,
    /// Mean pre-clip gradient norm over the minibatches.
    pub grad_norm: f32,
    /// Std over the rollout of the advantage the policy follows (`sum_h c_h * A_h`), before any
    /// per-minibatch normalisation. Unnormalised (two-head mixing's default), its size against
    /// `ent_coef` sets how hard the entropy bonus pulls the policy back towards uniform.
    #[serde(default)]
    pub adv_std: f32,
    /// The same for the intrinsic head's part, `c_int * A_int` (two-head mixing only).
    #[serde(default)]
    pub adv_int_std: Option<f32>,
    pub lr: f64,
    /// `beta_u` used for this rollout.
    pub beta: f64,
    /// Mean of the fused intrinsic reward `f(I)` (before beta); 0 when none was computed.
    pub intrinsic_mean: f32,
    pub components: Vec<ComponentMetric>,
    pub time: Timing,
}

impl MetricsRecord {
    /// A copy with the wall-clock fields (`sps`, `time`) zeroed: what is reproducible run to run.
    pub fn without_wall_clock(&self) -> Self {
        Self { sps: 0.0, time: Timing::default(), ..self.clone() }
    }
}
