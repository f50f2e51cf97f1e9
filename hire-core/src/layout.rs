//! Where a run lives on disk: the one place that knows it.
//!
//! `hire run --out OUT` writes `OUT/<env dir>/<spec dir>/seed<S>/` and `hire sweep` (local plan,
//! manifest and Slurm task list) looks for runs there; both call [`run_dir`], so a sweep always
//! finds the directory that `hire run` wrote, whichever spelling of the env id was typed.

use std::path::{Path, PathBuf};

use crate::spec::Spec;

/// A path-safe env directory name, the same for every consumer: `MiniGrid-DoorKey-8x8-v0` ->
/// `DoorKey-8x8` (the `MiniGrid-` prefix in any case and a `-v0` suffix dropped), `DoorKey-8x8`
/// unchanged, bridged ids keep their backend tag with `:` (and `/`, spaces) made `_`:
/// `procgen:maze` -> `procgen_maze`, `ale:Pong` -> `ale_Pong`. Works on any string (no byte
/// slicing inside a character).
pub fn env_dir_name(id: &str) -> String {
    let mut s = id.trim();
    if let Some(prefix) = s.get(..9)
        && s.len() > 9
        && prefix.eq_ignore_ascii_case("minigrid-")
    {
        s = &s[9..];
    }
    let s = s.strip_suffix("-v0").unwrap_or(s);
    s.replace([':', '/', ' '], "_")
}

/// The directory of one run: `out/<env_dir_name(env)>/<spec_dir>/seed<seed>`, where `spec_dir` is
/// [`Spec::dir_name`] of the canonical spec.
pub fn run_dir(out: &Path, env: &str, spec_dir: &str, seed: u64) -> PathBuf {
    out.join(env_dir_name(env)).join(spec_dir).join(format!("seed{seed}"))
}

/// [`run_dir`] for a parsed spec.
pub fn spec_run_dir(out: &Path, env: &str, spec: &Spec, seed: u64) -> PathBuf {
    run_dir(out, env, &spec.dir_name(), seed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn env_dir_names() {
        assert_eq!(env_dir_name("MiniGrid-Empty-5x5-v0"), "Empty-5x5");
        assert_eq!(env_dir_name("minigrid-empty-5x5-v0"), "empty-5x5");
        assert_eq!(env_dir_name("Empty-5x5"), "Empty-5x5");
        assert_eq!(env_dir_name("procgen:maze"), "procgen_maze");
        assert_eq!(env_dir_name("ale:Pong"), "ale_Pong");
        assert_eq!(env_dir_name("gym:CartPole-v1"), "gym_CartPole-v1");
        // Multi-byte characters around the prefix boundary do not panic.
        assert_eq!(env_dir_name("abcdefghé-x"), "abcdefghé-x");
        assert_eq!(env_dir_name("ééééé"), "ééééé");
        assert_eq!(
            run_dir(Path::new("S"), "MiniGrid-Empty-5x5-v0", "extrinsic", 0),
            Path::new("S/Empty-5x5/extrinsic/seed0")
        );
    }
}
