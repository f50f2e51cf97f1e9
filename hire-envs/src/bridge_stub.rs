//! Registry entries of the Python-bridged envs: `procgen:<game>` (preset `procgen`),
//! `ale:<Game>` (preset `ale5`) and `gym:<gymnasium id>` (preset `classic`).
//!
//! They are registered in every build so `hire list envs` shows them; without the `python`
//! feature, building one is a one-line error saying how to enable it.

use hire_core::{EnvFamily, EnvOptions, Result, VecEnv};

/// The paper's eight Procgen games.
pub const PROCGEN_PAPER: [&str; 8] =
    ["caveflyer", "chaser", "dodgeball", "heist", "jumper", "maze", "miner", "plunder"];

/// Every Procgen game (the bridge runs all of them; the paper uses [`PROCGEN_PAPER`]).
pub const PROCGEN_GAMES: [&str; 16] = [
    "bigfish",
    "bossfight",
    "caveflyer",
    "chaser",
    "climber",
    "coinrun",
    "dodgeball",
    "fruitbot",
    "heist",
    "jumper",
    "leaper",
    "maze",
    "miner",
    "ninja",
    "plunder",
    "starpilot",
];

/// ALE-5 (Aitchison et al. 2023), as ale-py names the games in CamelCase.
pub const ALE5: [&str; 5] = ["BattleZone", "DoubleDunk", "NameThisGame", "Phoenix", "Qbert"];

/// Which Python package runs an id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    Procgen,
    Ale,
    Gym,
}

impl Backend {
    /// The id prefix (and the Python helper's backend name).
    pub fn prefix(self) -> &'static str {
        match self {
            Backend::Procgen => "procgen",
            Backend::Ale => "ale",
            Backend::Gym => "gym",
        }
    }
}

/// Splits `procgen:maze` / `ale:Phoenix` / `gym:CartPole-v1` into its backend and the name in the
/// spelling the package wants; the prefix is case-insensitive, Procgen and ALE-5 names too.
pub fn parse(id: &str) -> Option<(Backend, String)> {
    let (prefix, name) = id.split_once(':')?;
    let name = name.trim();
    if name.is_empty() {
        return None;
    }
    let backend =
        [Backend::Procgen, Backend::Ale, Backend::Gym].into_iter().find(|b| b.prefix().eq_ignore_ascii_case(prefix))?;
    match backend {
        Backend::Procgen => {
            let game = name.to_ascii_lowercase();
            PROCGEN_GAMES.contains(&game.as_str()).then_some((backend, game))
        }
        Backend::Ale => {
            let game = ALE5.iter().find(|g| g.eq_ignore_ascii_case(name)).map_or(name, |g| *g);
            Some((backend, game.to_owned()))
        }
        Backend::Gym => Some((backend, name.to_owned())),
    }
}

fn accepts(id: &str, backend: Backend) -> bool {
    parse(id).is_some_and(|(b, _)| b == backend)
}

#[cfg(feature = "python")]
fn build(id: &str, opts: &EnvOptions) -> Result<Box<dyn VecEnv>> {
    Ok(Box::new(crate::gym::PyVecEnv::new(id, opts)?))
}

#[cfg(not(feature = "python"))]
fn build(id: &str, _opts: &EnvOptions) -> Result<Box<dyn VecEnv>> {
    Err(hire_core::Error::Env(format!(
        "`{id}` runs through the Python bridge, which this build lacks: run `bash scripts/setup-python.sh`, \
         export what it prints, and rebuild with `--features hire-envs/python`"
    )))
}

hire_core::inventory::submit! {
    EnvFamily {
        name: "python/procgen",
        summary: "Procgen through procgen-mirror's gym3 env, 64x64x3, easy, 200 levels (procgen:{game}; feature `python`)",
        crate_name: env!("CARGO_PKG_NAME"),
        preset: "procgen",
        known_ids: || PROCGEN_PAPER.iter().map(|g| format!("procgen:{g}")).collect(),
        accepts: |id| accepts(id, Backend::Procgen),
        build,
    }
}

hire_core::inventory::submit! {
    EnvFamily {
        name: "python/ale",
        summary: "Atari through ale-py, 84x84x4 grey, skip 4, sticky 0.25, episodic life, clipped rewards (ale:{Game}; feature `python`)",
        crate_name: env!("CARGO_PKG_NAME"),
        preset: "ale5",
        known_ids: || ALE5.iter().map(|g| format!("ale:{g}")).collect(),
        accepts: |id| accepts(id, Backend::Ale),
        build,
    }
}

hire_core::inventory::submit! {
    EnvFamily {
        name: "python/gym",
        summary: "any Gymnasium id with Box observations and Discrete actions (gym:{id}; feature `python`)",
        crate_name: env!("CARGO_PKG_NAME"),
        preset: "classic",
        known_ids: || vec!["gym:CartPole-v1".into(), "gym:Acrobot-v1".into(), "gym:MountainCar-v0".into()],
        accepts: |id| accepts(id, Backend::Gym),
        build,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_bridge_ids() {
        assert_eq!(parse("procgen:Maze"), Some((Backend::Procgen, "maze".into())));
        assert_eq!(parse("ALE:qbert"), Some((Backend::Ale, "Qbert".into())));
        assert_eq!(parse("ale:Pong"), Some((Backend::Ale, "Pong".into())));
        assert_eq!(parse("gym:CartPole-v1"), Some((Backend::Gym, "CartPole-v1".into())));
        assert_eq!(parse("procgen:mazee"), None);
        assert_eq!(parse("gym:"), None);
        assert_eq!(parse("DoorKey-8x8"), None);
    }

    #[cfg(not(feature = "python"))]
    #[test]
    fn without_the_feature_the_error_says_how_to_enable_it() {
        let err = crate::make("procgen:maze", &EnvOptions::default()).err().unwrap().to_string();
        assert!(err.contains("--features hire-envs/python") && !err.contains('\n'), "{err}");
    }
}
