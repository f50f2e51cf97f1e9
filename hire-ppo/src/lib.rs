//! hire-ppo: PPO as CleanRL's ppo.py does it, on candle, with HIRE's intrinsic-reward hook.
//!
//! The loop per update `u`: a rollout of `num_steps` over the vector env (one batched forward
//! per step, actions sampled from our seeded RNG), `hook.watch` after every step, then
//! `hook.compute(&rollout)`, the rewards `r = ext_scale * E + beta_u * f(I)` with
//! `beta_u = beta0 * (1 - kappa)^u` **before** GAE (the authors' library adds them after GAE,
//! which makes them inert), GAE, and `update_epochs` passes of shuffled minibatches with the
//! clipped surrogate, clipped value loss, entropy bonus, global grad-norm clipping and Adam
//! (eps 1e-5, linear learning-rate annealing).
//!
//! Differences from CleanRL, each deliberate:
//! - truncated episodes bootstrap from `V(final obs)` (CleanRL treats them as terminations;
//!   `bootstrap_truncated = false` restores that);
//! - the logged losses are means over all minibatches (CleanRL logs the last minibatch's).
//!
//! # Use
//! ```no_run
//! # fn demo(env: Box<dyn hire_core::VecEnv>, hook: Box<dyn hire_core::RewardHook>) -> hire_core::Result<()> {
//! use std::ops::ControlFlow;
//! let mut cfg = hire_ppo::PpoConfig::preset("minigrid")?;
//! cfg.num_envs = env.num_envs();
//! let mut trainer = hire_ppo::Trainer::new(cfg, env, hook)?;
//! trainer.set_checkpoint_dir(Some("run/checkpoints/last".into()));
//! trainer.train_until(100_000, &mut |rec| {
//!     println!("{} {:?}", rec.global_step, rec.return_mean);
//!     ControlFlow::Continue(())
//! })?;
//! # Ok(()) }
//! ```

pub mod agent;
pub mod config;
pub mod gae;
pub mod loss;
pub mod metrics;
pub mod rng;
pub mod trainer;

pub use config::{Phase, PpoConfig, RewardMode};
pub use hire_nn::keep_freed_memory;
pub use metrics::{ComponentMetric, EpisodeWindow, MetricsRecord, MetricsWriter, Timing};
pub use trainer::Trainer;

/// Set candle's compute threads. candle reads `RAYON_NUM_THREADS` on every matmul; call this
/// at the very start of `main`, before any other thread exists (it writes the process
/// environment). One thread is fastest on the 2-core machines (see rust-notes).
#[allow(unsafe_code)]
pub fn set_threads(n: usize) {
    // SAFETY: documented precondition: called before other threads that could read the
    // environment concurrently are spawned.
    unsafe { std::env::set_var("RAYON_NUM_THREADS", n.max(1).to_string()) };
}
