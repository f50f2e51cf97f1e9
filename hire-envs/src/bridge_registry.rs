//! Registry entries of the Python-bridged envs: `procgen:<game>` (preset `procgen`),
//! `ale:<Game>` (preset `ale5`) and `gym:<gymnasium id>` (preset `classic`).
//!
//! They are registered in every build, so `hire list envs` shows them and `make` knows their ids
//! ([`crate::bridge_ids::parse`]); with the `python` feature `crate::gym` builds them, without it
//! building one is a one-line error saying how to enable it.

use hire_core::{EnvFamily, EnvOptions, Result, VecEnv};

use crate::bridge_ids::{ALE5, Backend, PROCGEN_PAPER, parse};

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

#[cfg(all(test, not(feature = "python")))]
mod tests {
    use hire_core::EnvOptions;

    #[test]
    fn without_the_feature_the_error_says_how_to_enable_it() {
        let err = crate::make("procgen:maze", &EnvOptions::default()).err().unwrap().to_string();
        assert!(err.contains("--features hire-envs/python") && !err.contains('\n'), "{err}");
    }
}
