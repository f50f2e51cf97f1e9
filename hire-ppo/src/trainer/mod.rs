//! The PPO loop, in the order of CleanRL's ppo.py: rollout, (intrinsic rewards), GAE, epochs of
//! shuffled minibatches, metrics; plus warm-up, phases and checkpoints.
//!
//! [`Trainer`] and its state are in `state`, the update in `update` (one function, section by
//! section), what the epochs borrow and how they share the workers with the reward modules in
//! `learner`, checkpoints and resume in `checkpoint`: each child names the struct, none names
//! this file.

mod checkpoint;
mod learner;
mod state;
mod update;

pub(crate) use checkpoint::{FORMAT, POLICY_FORMAT};
pub use state::Trainer;
