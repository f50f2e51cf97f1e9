//! hire-envs: environments for hire.
//!
//! The main one is a native, seed-exact port of Farama MiniGrid 3.2 ([`minigrid`]), registered
//! with hire-core's env registry (preset `minigrid`), plus RGB rendering ([`render`]).
//!
//! ```
//! use hire_core::{EnvOptions, VecEnv};
//! let mut env = hire_envs::make("MiniGrid-DoorKey-8x8-v0", &EnvOptions { num_envs: 4, ..Default::default() }).unwrap();
//! env.reset(0).unwrap();
//! env.step(&[2, 2, 1, 0]).unwrap();
//! assert_eq!(env.obs().len(), 4 * 7 * 7 * 3);
//! ```

pub mod minigrid;
pub mod render;
pub mod rng;

use hire_core::{EnvOptions, Result, VecEnv};

/// Builds any registered vector env by id (MiniGrid ids in any of their spellings); an unknown
/// id is an error naming the closest known ids.
pub fn make(id: &str, opts: &EnvOptions) -> Result<Box<dyn VecEnv>> {
    hire_core::registry::make_env(id, opts)
}
