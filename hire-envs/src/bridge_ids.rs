//! Ids of the Python-bridged envs, `procgen:<game>`, `ale:<Game>` and `gym:<gymnasium id>`: the
//! game lists and [`parse`]. In every build: [`crate::bridge_registry`] registers the ids, and
//! with the `python` feature `crate::gym` runs them; both import this module, not each other.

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
}
