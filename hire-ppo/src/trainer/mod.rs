//! The PPO loop, in the order of CleanRL's ppo.py: rollout, (intrinsic rewards), GAE, epochs of
//! shuffled minibatches, metrics; plus warm-up, phases and checkpoints.
//!
//! [`Trainer`] and its state are in `state`, the update loop in `update`, checkpoints and resume
//! in `checkpoint`: each child names the struct, none names this file.

mod checkpoint;
mod state;
mod update;

pub(crate) use checkpoint::{FORMAT, POLICY_FORMAT};
pub use state::Trainer;
