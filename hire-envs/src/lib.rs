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
pub mod render;
pub mod rng;

mod bridge_stub;
#[cfg(feature = "python")]
pub mod gym;

use hire_core::{EnvOptions, Error, Result, VecEnv};

/// Builds any registered vector env by id (MiniGrid ids in any of their spellings:
/// `MiniGrid-X-v0`, `X`, any case); an unknown id is an error naming the closest known ids.
pub fn make(id: &str, opts: &EnvOptions) -> Result<Box<dyn VecEnv>> {
    if let Some(f) = hire_core::registry::find_env_family(id) {
        return (f.build)(id, opts);
    }
    let ids: Vec<String> = hire_core::registry::env_families().iter().flat_map(|f| (f.known_ids)()).collect();
    let near = closest_ids(id, &ids, 3);
    Err(Error::Unknown(if near.is_empty() {
        format!("unknown env `{id}` (no env families are registered in this binary)")
    } else {
        format!(
            "unknown env `{id}`; closest known ids: {} (`hire list envs` shows all)",
            hire_core::registry::quote(&near)
        )
    }))
}

/// The id without its decorations (`MiniGrid-`, `-v0`, `backend:`), lower-cased, so that
/// suggestions compare what the user actually typed differently.
fn id_core(id: &str) -> String {
    let s = id.trim().to_ascii_lowercase();
    let s = s.strip_prefix("minigrid-").unwrap_or(&s);
    let s = s.rsplit_once(':').map_or(s, |(_, rest)| rest);
    match s.rfind("-v") {
        Some(p) if s[p + 2..].chars().all(|c| c.is_ascii_digit()) && p + 2 < s.len() => s[..p].to_string(),
        _ => s.to_string(),
    }
}

/// Up to `k` known ids closest to `query` by edit distance of their cores.
pub fn closest_ids<'a>(query: &str, ids: &'a [String], k: usize) -> Vec<&'a str> {
    let q = id_core(query);
    let mut v: Vec<(usize, &str)> =
        ids.iter().map(|c| (hire_core::registry::edit_distance(&q, &id_core(c)), c.as_str())).collect();
    v.sort();
    v.dedup_by(|a, b| a.1 == b.1);
    v.into_iter().take(k).map(|(_, c)| c).collect()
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
