//! The Python bridge end to end (needs the venv of `scripts/setup-python.sh`): Procgen, ALE and
//! Gymnasium envs step through `VecEnv` with the right shapes, dtypes, episode statistics,
//! auto-reset and `final_obs` semantics.
#![cfg(feature = "python")]

use hire_core::space::ObsDtype;
use hire_core::{EnvOptions, ObsRef, ObsSpace, VecEnv};
use serde_json::json;

fn make(id: &str, num_envs: usize, extra: serde_json::Value) -> Box<dyn VecEnv> {
    let opts = EnvOptions { num_envs, extra, ..Default::default() };
    hire_envs::make(id, &opts).unwrap_or_else(|e| panic!("{e}"))
}

/// Deterministic pseudo-random actions.
fn actions(step: usize, n: usize, n_actions: usize) -> Vec<u32> {
    (0..n).map(|i| ((step * 7919 + i * 104_729) % n_actions) as u32).collect()
}

fn u8s(obs: ObsRef<'_>) -> &[u8] {
    match obs {
        ObsRef::U8(v) => v,
        ObsRef::F32(_) => panic!("expected u8 observations"),
    }
}

fn f32s(obs: ObsRef<'_>) -> &[f32] {
    match obs {
        ObsRef::F32(v) => v,
        ObsRef::U8(_) => panic!("expected f32 observations"),
    }
}

/// Steps `env` `steps` times, checking that every finished episode's return and length are
/// the sums of what the env reported (`rewards` must be raw for that), and returns them.
fn run_and_check_stats(env: &mut dyn VecEnv, steps: usize) -> Vec<hire_core::EpisodeStats> {
    let n = env.num_envs();
    let (mut ret, mut len) = (vec![0.0f64; n], vec![0u64; n]);
    let mut all = Vec::new();
    for t in 0..steps {
        env.step(&actions(t, n, env.action_space().n)).unwrap();
        for i in 0..n {
            ret[i] += f64::from(env.rewards()[i]);
            len[i] += 1;
        }
        for s in env.finished() {
            assert!(env.terminated()[s.env] || env.truncated()[s.env]);
            assert_eq!((s.ret, s.length), (ret[s.env], len[s.env]), "env {}", s.env);
            (ret[s.env], len[s.env]) = (0.0, 0);
        }
        all.extend_from_slice(env.finished());
    }
    all
}

#[test]
fn procgen_steps_with_64x64x3_frames_and_episode_stats() {
    let mut env = make("procgen:dodgeball", 4, serde_json::Value::Null);
    assert_eq!(env.obs_space(), ObsSpace::image(64, 64, 3, 255.0));
    assert_eq!(env.action_space().n, 15);
    env.reset(3).unwrap();
    let first = u8s(env.obs()).to_vec();
    assert_eq!(first.len(), 4 * 64 * 64 * 3);
    assert!(first.iter().any(|&p| p != first[0]), "a blank frame");

    let stats = run_and_check_stats(env.as_mut(), 200);
    assert!(!stats.is_empty(), "no dodgeball episode ended in 200 random steps");
    // Procgen resets inside the step: its terminal frame is not observable.
    assert_eq!(u8s(env.final_obs()), u8s(env.obs()));
    assert!(env.truncated().iter().all(|&t| !t));

    // Same seed, same levels.
    env.reset(3).unwrap();
    assert_eq!(u8s(env.obs()), first.as_slice());
    env.reset(4).unwrap();
    assert_ne!(u8s(env.obs()), first.as_slice());
}

#[test]
fn procgen_success_is_the_level_completed() {
    // Maze pays 10 at the goal and nothing else: success is exactly a positive return.
    let mut env = make("procgen:maze", 8, serde_json::Value::Null);
    env.reset(0).unwrap();
    let stats = run_and_check_stats(env.as_mut(), 300);
    assert!(stats.iter().any(|s| s.success), "no maze solved by chance in 300 steps: {stats:?}");
    assert!(stats.iter().all(|s| s.success == (s.ret > 0.0)), "{stats:?}");
}

#[test]
fn the_paper_procgen_games_build() {
    for game in ["caveflyer", "chaser", "dodgeball", "heist", "jumper", "maze", "miner", "plunder"] {
        let mut env = make(&format!("procgen:{game}"), 2, json!({"distribution_mode": "easy", "num_levels": 200}));
        assert_eq!((env.obs_space().shape, env.action_space().n), (vec![64, 64, 3], 15), "{game}");
        env.reset(0).unwrap();
        env.step(&[1, 2]).unwrap();
    }
}

#[test]
fn ale_training_clips_rewards_ends_lives_and_keeps_raw_scores() {
    let mut env = make("ale:Phoenix", 2, serde_json::Value::Null);
    assert_eq!(env.obs_space(), ObsSpace::image(84, 84, 4, 255.0));
    assert_eq!(env.obs_space().dtype, ObsDtype::U8);
    assert_eq!(env.action_space().n, 8);
    env.reset(0).unwrap();
    let len = 84 * 84 * 4;
    let (mut life_losses, mut games, mut raw_ended) = (0, Vec::new(), false);
    let mut prev = u8s(env.obs()).to_vec();
    for t in 0..1500 {
        env.step(&actions(t, 2, 8)).unwrap();
        assert!(env.rewards().iter().all(|r| [-1.0, 0.0, 1.0].contains(r)), "{:?}", env.rewards());
        let (obs, fin) = (u8s(env.obs()), u8s(env.final_obs()));
        for i in 0..2 {
            let ended = env.finished().iter().any(|s| s.env == i);
            let (o, f, p) = (&obs[i * len..(i + 1) * len], &fin[i * len..(i + 1) * len], &prev[i * len..(i + 1) * len]);
            if env.terminated()[i] && !ended {
                life_losses += 1;
            }
            if ended {
                // The true last frame stack, then the new game's first one.
                assert_ne!(f, o);
                raw_ended = true;
            } else {
                assert_eq!(f, o);
                // Channels-last stack: frame k of this step is frame k+1 of the previous one.
                for px in 0..84 * 84 {
                    assert_eq!(o[px * 4..px * 4 + 3], p[px * 4 + 1..px * 4 + 4], "env {i} step {t} pixel {px}");
                }
            }
        }
        games.extend_from_slice(env.finished());
        prev.copy_from_slice(obs);
        if games.len() >= 2 {
            break;
        }
    }
    assert!(raw_ended && !games.is_empty(), "no Phoenix game ended in 1500 steps");
    assert!(life_losses >= 4 * games.len(), "{life_losses} life losses for {} games", games.len());
    // Raw scores: Phoenix scores come in multiples of 20, far above the clipped sum.
    assert!(games.iter().all(|g| g.ret >= 20.0 && g.ret % 20.0 == 0.0 && g.length > 100), "{games:?}");
}

#[test]
fn ale_evaluation_mode_reports_raw_rewards_and_whole_games() {
    let mut env = make("ale:Qbert", 2, json!({"training": false}));
    env.reset(1).unwrap();
    let games = run_and_check_stats(env.as_mut(), 600);
    assert!(!games.is_empty(), "no Q*bert game ended in 600 steps");
    assert!(games.iter().all(|g| g.ret % 25.0 == 0.0), "{games:?}");
}

#[test]
fn cartpole_auto_resets_with_the_true_final_observation() {
    let mut env = make("gym:CartPole-v1", 4, json!({"max_episode_steps": 40}));
    assert_eq!(env.obs_space(), ObsSpace::vector(4));
    assert_eq!(env.action_space().n, 2);
    env.reset(7).unwrap();
    let (mut terminated, mut truncated) = (0, 0);
    for t in 0..200 {
        // Always pushing right topples the pole in ~10 steps; alternating lasts until the cap.
        let a: Vec<u32> = (0..4).map(|i| if i < 2 { 1 } else { (t % 2) as u32 }).collect();
        env.step(&a).unwrap();
        let (obs, fin) = (f32s(env.obs()), f32s(env.final_obs()));
        for s in env.finished() {
            let (o, f) = (&obs[s.env * 4..s.env * 4 + 4], &fin[s.env * 4..s.env * 4 + 4]);
            assert!(o.iter().all(|x| x.abs() <= 0.05), "reset state {o:?}");
            if env.terminated()[s.env] {
                terminated += 1;
                assert!(f[0].abs() > 2.4 || f[2].abs() > 0.2095, "terminal state {f:?}");
            } else {
                truncated += 1;
                assert_eq!(s.length, 40);
            }
            assert_eq!(s.ret, s.length as f64);
        }
        for i in (0..4).filter(|i| !env.finished().iter().any(|s| s.env == *i)) {
            assert_eq!(obs[i * 4..i * 4 + 4], fin[i * 4..i * 4 + 4]);
        }
    }
    assert!(terminated > 0 && truncated > 0, "{terminated} terminated, {truncated} truncated");

    // env i is seeded with seed + i: the same as a 1-env batch seeded seed + i.
    let mut one = make("gym:CartPole-v1", 1, serde_json::Value::Null);
    one.reset(9).unwrap();
    env.reset(7).unwrap();
    assert_eq!(f32s(one.obs()), &f32s(env.obs())[8..12]);
}

#[test]
fn python_errors_are_one_line_env_errors() {
    let opts = EnvOptions { num_envs: 2, ..Default::default() };
    let err = hire_envs::make("gym:NoSuchEnv-v9", &opts).err().unwrap();
    let text = err.to_string();
    assert!(matches!(err, hire_core::Error::Env(_)), "{err:?}");
    assert!(text.contains("gym:NoSuchEnv-v9") && text.contains("NoSuchEnv") && !text.contains('\n'), "{text}");

    let err =
        hire_envs::make("procgen:maze", &EnvOptions { extra: json!({"distribution_mode": "nope"}), ..opts.clone() })
            .err()
            .unwrap()
            .to_string();
    assert!(err.starts_with("env: `procgen:maze`:") && !err.contains('\n'), "{err}");

    let mut env = make("gym:CartPole-v1", 2, serde_json::Value::Null);
    env.reset(0).unwrap();
    assert!(env.step(&[0, 5]).is_err());
    assert!(env.step(&[0]).is_err());
    // Typos still get suggestions from the registry.
    let err = hire_envs::make("procgen:mazee", &opts).err().unwrap().to_string();
    assert!(err.contains("procgen:maze"), "{err}");
}
