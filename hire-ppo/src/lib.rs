//! hire-ppo: PPO as CleanRL's ppo.py does it, on candle, with HIRE's intrinsic-reward hook.
//!
//! The loop per update `u`: a rollout of `num_steps` over the vector env (one batched forward
//! per step, actions sampled from our seeded RNG), `hook.watch` after every step, then
//! `hook.compute(&rollout)`, the intrinsic stream `beta_u * f(I)` with
//! `beta_u = beta0 * (1 - kappa)^u` mixed in **before** GAE (the authors' library adds it after
//! GAE, which makes it inert), GAE, and `update_epochs` passes of shuffled minibatches with the
//! clipped surrogate, clipped value loss, entropy bonus, global grad-norm clipping and Adam
//! (eps 1e-5, linear learning-rate annealing).
//!
//! Mixing ([`Mixing`]): by default a second value head carries the intrinsic stream with its own
//! GAE, not cut at episode ends, and the policy follows `c_ext * A_ext + c_int * A_int`, as RND;
//! `mixing = "paper"` is the paper's eq. (2) literally, `r = ext_scale * E + beta_u * f(I)` in one
//! head. With one head and a non-negative bonus an episode's end cuts off the bonus stream, so on
//! sparse tasks the agent learns to avoid the goal (docs/study-log.md §1).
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
pub mod filter;
pub mod gae;
pub mod loss;
pub mod metrics;
pub mod policy;
pub mod rng;
pub mod tensorboard;
pub mod trainer;

pub use config::{IntNorm, Mixing, Network, Phase, PolicyInit, PpoConfig, RewardMode};
pub use hire_nn::keep_freed_memory;
pub use metrics::{ComponentMetric, CoverageMeans, EpisodeWindow, MetricsRecord, MetricsWriter, Timing};
pub use policy::{Policy, load_policy};
pub use tensorboard::EventWriter;
pub use trainer::Trainer;

/// Set candle's compute threads. candle's matmul (and hire-nn's tape) reads `RAYON_NUM_THREADS`
/// on every call to choose between one thread and rayon's global pool, and rayon sizes that pool
/// from it once, on first use (see hire-nn's crate docs); call this at the very start of `main`,
/// before any other thread exists (it writes the process environment). One thread is fastest on
/// the project's 2-core machines: candle's matmul pool spins, and the other core is busy.
#[allow(unsafe_code)]
pub fn set_threads(n: usize) {
    // SAFETY: documented precondition: called before other threads that could read the
    // environment concurrently are spawned.
    unsafe { std::env::set_var("RAYON_NUM_THREADS", n.max(1).to_string()) };
}
