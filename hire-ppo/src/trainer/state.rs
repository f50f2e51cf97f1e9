//! The [`Trainer`] struct and what it carries between updates: the counters and RNG streams a
//! resumed run needs (`State`), construction, accessors and phases. The loop itself is in
//! `update`, checkpoints in `checkpoint`.

use std::path::PathBuf;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::agent::Agent;
use crate::config::{Mixing, Phase, PpoConfig, RewardMode};
use crate::filter::ReturnFilter;
use crate::metrics::EpisodeWindow;
use crate::rng::Pcg32;
use hire_core::{Error, Result, RewardHook, Rollout, VecEnv};
use hire_nn::par::Workers;
use hire_nn::{Adam, AdamConfig};

/// Counters and RNG streams: everything besides networks that a resumed run needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct State {
    /// Index of the next update.
    pub(super) update: u64,
    pub(super) global_step: u64,
    pub(super) phase: Phase,
    pub(super) mode: RewardMode,
    /// Learning-rate annealing runs from `phase_start_update` over `phase_updates` updates.
    pub(super) phase_start_update: u64,
    pub(super) phase_updates: u64,
    /// Actions and minibatch shuffles.
    pub(super) rng: Pcg32,
    /// Sampling in [`Trainer::act`], kept apart so evaluation does not perturb training.
    pub(super) eval_rng: Pcg32,
    /// Warm-up done and envs reset with `env_seed`.
    pub(super) started: bool,
    pub(super) env_seed: u64,
    pub(super) episode_start: Vec<bool>,
    pub(super) episodes: EpisodeWindow,
    /// The intrinsic stream's return filter (`int_norm = "return-std"`). `default` so that a
    /// format-3 `state.json` still parses and `resume` refuses it by its format number.
    #[serde(default)]
    pub(super) int_filter: ReturnFilter,
}

/// PPO training of one agent on one vector env with one intrinsic-reward hook.
pub struct Trainer {
    pub(super) cfg: PpoConfig,
    pub(super) env: Box<dyn VecEnv>,
    pub(super) hook: Box<dyn RewardHook>,
    pub(super) agent: Agent,
    pub(super) opt: Adam,
    pub(super) st: State,
    pub(super) rollout: Rollout,
    /// Log-probability of the taken action, `T x N`.
    pub(super) logp: Vec<f32>,
    /// Rollout values, `T x N x heads`.
    pub(super) values: Vec<f32>,
    /// Every action since the envs were reset with `env_seed`: the env state a resume replays
    /// (the `VecEnv` trait has no state save).
    pub(super) action_log: Vec<u32>,
    pub(super) checkpoint_dir: Option<PathBuf>,
    /// `threads` workers: updates run on one of them, and the others take the reward modules'
    /// jobs and halves of large GEMMs (`hire_nn::par`).
    pub(super) workers: Arc<Workers>,
}

impl std::fmt::Debug for Trainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer").field("update", &self.st.update).field("global_step", &self.st.global_step).finish()
    }
}

fn updates_for(steps: u64, batch: usize) -> u64 {
    steps.div_ceil(batch as u64).max(1)
}

impl Trainer {
    /// A fresh agent for `env` (whose `num_envs` must equal `cfg.num_envs`). Nothing is stepped
    /// until the first [`train_until`](Self::train_until).
    pub fn new(cfg: PpoConfig, mut env: Box<dyn VecEnv>, mut hook: Box<dyn RewardHook>) -> Result<Self> {
        cfg.validate()?;
        let threads = cfg.resolved_threads();
        hook.set_threads(threads);
        if env.num_envs() != cfg.num_envs {
            return Err(Error::Config(format!(
                "`num_envs` is {} but the env has {} envs",
                cfg.num_envs,
                env.num_envs()
            )));
        }
        let space = env.obs_space();
        let actions = env.action_space().n;
        if actions == 0 {
            return Err(Error::Env("the env has no actions".into()));
        }
        let scale = cfg.obs_scale_for(&space);
        let kind = cfg.encoder_kind(&space);
        // Two-head mixing needs the second head only when there is an intrinsic reward at all.
        let heads = if cfg.mixing == Mixing::TwoHead && !hook.is_extrinsic() { 2 } else { 1 };
        let device = hire_nn::device(hire_core::Device::Cpu)?;
        // Separate streams: weights, training (actions, shuffles), evaluation.
        let mut init_rng = Pcg32::new(cfg.seed, 1);
        let agent = Agent::new(&space, actions, kind, cfg.latent, heads, scale, cfg.init, &device, &mut init_rng)?;
        let opt = Adam::new(&agent.varmap, AdamConfig { lr: cfg.lr, eps: cfg.adam_eps, ..Default::default() })?;
        let (t, n) = (cfg.num_steps, cfg.num_envs);
        let st = State {
            update: 0,
            global_step: 0,
            phase: Phase::Train,
            mode: cfg.mode,
            phase_start_update: 0,
            phase_updates: updates_for(cfg.total_steps, cfg.batch_size()),
            rng: Pcg32::new(cfg.seed, 2),
            eval_rng: Pcg32::new(cfg.seed, 3),
            started: false,
            env_seed: cfg.seed,
            episode_start: vec![true; n],
            episodes: EpisodeWindow::new(100),
            int_filter: ReturnFilter::default(),
        };
        let mut rollout = Rollout::new(t, n, space, env.action_space());
        // Full-state keys only where a module counts states and the env keeps them.
        if hook.wants_state_keys() && env.track_states() {
            (rollout.state_keys, rollout.next_state_keys) = (vec![0; t * n], vec![0; t * n]);
        }
        Ok(Self {
            logp: vec![0.0; t * n],
            values: vec![0.0; t * n * heads],
            cfg,
            env,
            hook,
            agent,
            opt,
            st,
            rollout,
            action_log: Vec::new(),
            checkpoint_dir: None,
            workers: Arc::new(Workers::new(threads)?),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &PpoConfig {
        &self.cfg
    }
    /// Index of the next update (= updates done).
    pub fn update_index(&self) -> u64 {
        self.st.update
    }
    /// Environment steps done (warm-up not counted).
    pub fn global_step(&self) -> u64 {
        self.st.global_step
    }
    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.st.phase
    }
    /// Current reward mode.
    pub fn mode(&self) -> RewardMode {
        self.st.mode
    }
    /// The last-100-episodes window.
    pub fn episodes(&self) -> &EpisodeWindow {
        &self.st.episodes
    }
    /// The network (for inspection and custom evaluation).
    pub fn agent(&self) -> &Agent {
        &self.agent
    }
    /// The reward hook.
    pub fn hook(&self) -> &dyn RewardHook {
        self.hook.as_ref()
    }
    /// Reward component names (CSV columns).
    pub fn component_names(&self) -> Vec<String> {
        self.hook.component_names()
    }

    /// Write a checkpoint every `checkpoint_every` updates and at the end of each
    /// [`train_until`](Self::train_until) into `dir` (replaced atomically each time).
    pub fn set_checkpoint_dir(&mut self, dir: Option<PathBuf>) {
        self.checkpoint_dir = dir;
    }

    /// Start a new phase (e.g. pre-training on intrinsic rewards, then fine-tuning on extrinsic
    /// ones): the learning rate anneals afresh over `steps`; counters and the agent carry on.
    pub fn set_phase(&mut self, phase: Phase, mode: RewardMode, steps: u64) {
        self.st.phase = phase;
        self.st.mode = mode;
        self.st.phase_start_update = self.st.update;
        self.st.phase_updates = updates_for(steps, self.cfg.batch_size());
    }
}
