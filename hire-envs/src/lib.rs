//! hire-envs: environments for hire.
//!
//! The main one is a native, seed-exact port of Farama MiniGrid 3.2 ([`minigrid`]): every
//! family of the spec (Empty, DoorKey, KeyCorridor, MultiRoom, FourRooms, LockedRoom,
//! Dynamic-Obstacles, Unlock, UnlockPickup, BlockedUnlockPickup, ObstructedMaze, DistShift,
//! LavaGap, Simple/LavaCrossing, RedBlueDoors, Fetch, GoToDoor, PutNear, Memory), sizes parsed
//! from the id, the numpy generator reproduced bit for bit ([`rng`]) so `reset(seed)` builds
//! the Python layout, and an RGB renderer matching MiniGrid's pixels ([`render`]).
//!
//! Entry points (used by the CLI):
//! * [`make`]`(id, &EnvOptions) -> Result<Box<dyn VecEnv>>`: any registered env by id;
//! * [`minigrid::MiniGridVec::new`]`(id, num_envs, fully_observable)` and
//!   [`minigrid::MiniGridEnv::new`]`(id)` for the concrete types;
//! * [`minigrid::verify::verify_trace`]`(path) -> Result<VerifyReport>` (`hire env verify`;
//!   the report's `Display` is the one-line OK / FAIL summary, `is_ok()` the verdict);
//! * [`render::render_env_png`]`(id, seed, tile, path)` (`hire env render`),
//!   [`render::render_rgb`], [`render::render_view`], [`render::write_png`] and
//!   [`render::GifWriter`] (`create(path, w, h, delay_cs)`, `add_frame(&img)`, `finish()`).
//!
//! ```
//! use hire_core::{EnvOptions, VecEnv};
//! let opts = EnvOptions { num_envs: 4, ..Default::default() };
//! let mut env = hire_envs::make("MiniGrid-DoorKey-8x8-v0", &opts).unwrap();
//! env.reset(0).unwrap();
//! env.step(&[2, 2, 1, 0]).unwrap();
//! assert_eq!(env.obs().len(), 4 * 7 * 7 * 3);
//! assert!(hire_envs::make("DoorKye-8x8", &opts).is_err());
//! ```

pub mod minigrid;
pub mod rng;

mod bridge_ids;
mod bridge_registry;
#[cfg(feature = "python")]
pub mod gym;

/// MiniGrid's renderer at its short path (the module is [`minigrid::render`]).
pub use minigrid::render;

use hire_core::{EnvOptions, Result, VecEnv};

/// Builds any registered vector env by id (MiniGrid ids in any of their spellings:
/// `MiniGrid-X-v0`, `X`, any case); an unknown id is an error naming the closest known ids.
pub fn make(id: &str, opts: &EnvOptions) -> Result<Box<dyn VecEnv>> {
    hire_core::registry::make_env(id, opts)
}

/// Up to `k` known ids closest to `query` by edit distance of their bare names
/// ([`hire_core::registry::closest_env_ids`]: one env-id normaliser for the workspace).
pub fn closest_ids<'a>(query: &str, ids: &'a [String], k: usize) -> Vec<&'a str> {
    hire_core::registry::closest_env_ids(query, ids, k)
}

#[cfg(test)]
mod tests {
    #[test]
    fn suggestions_ignore_prefixes_and_versions() {
        let ids: Vec<String> =
            ["MiniGrid-KeyCorridorS8R5-v0", "gym:CartPole-v1", "procgen:miner", "MiniGrid-DoorKey-8x8-v0"]
                .map(String::from)
                .to_vec();
        assert_eq!(super::closest_ids("KeyCoridorS8R5", &ids, 1), ["MiniGrid-KeyCorridorS8R5-v0"]);
        assert_eq!(super::closest_ids("MiniGrid-DoorKye-8x8-v0", &ids, 1), ["MiniGrid-DoorKey-8x8-v0"]);
        assert_eq!(super::closest_ids("cartpole", &ids, 1), ["gym:CartPole-v1"]);
    }
}
