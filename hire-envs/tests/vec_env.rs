//! The vector env against the reference traces and the single env: seeding, auto-reset with
//! the generator stream continuing, final observations, episode statistics, errors.

use std::path::PathBuf;

use hire_core::{EnvOptions, ObsRef, VecEnv};
use hire_envs::minigrid::trace::{self, flatten};
use hire_envs::minigrid::{MiniGridEnv, MiniGridVec};

fn u8s(o: ObsRef<'_>) -> Vec<u8> {
    match o {
        ObsRef::U8(v) => v.to_vec(),
        ObsRef::F32(_) => panic!("MiniGrid observations are u8"),
    }
}

fn trace_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/minigrid").join(name)
}

/// A 1-env vector replays a multi-episode trace: every step's final observation, reward and
/// flags match, and after each episode end the auto-reset (unseeded) yields the next
/// episode's recorded first observation.
fn replay_with_vec(name: &str) {
    let eps = trace::load(&trace_path(name)).unwrap();
    assert!(eps.len() > 1, "{name} should hold several episodes");
    let mut v = MiniGridVec::new(&eps[0].reset.env_id, 1, false).unwrap();
    v.reset(eps[0].reset.seed.unwrap()).unwrap();
    assert_eq!(u8s(v.obs()), flatten(&eps[0].reset.obs_image));
    for (k, ep) in eps.iter().enumerate() {
        let (mut ret, mut len) = (0.0, 0);
        for s in &ep.steps {
            v.step(&[s.action]).unwrap();
            ret += s.reward;
            len += 1;
            assert_eq!(u8s(v.final_obs()), flatten(&s.obs_image), "{name} ep{k} t={}", s.t);
            assert_eq!(v.rewards()[0], s.reward as f32);
            assert_eq!((v.terminated()[0], v.truncated()[0]), (s.terminated, s.truncated));
            if s.terminated || s.truncated {
                let f = v.finished();
                assert_eq!(f.len(), 1);
                assert_eq!((f[0].env, f[0].length), (0, len));
                assert_eq!(f[0].ret.to_bits(), ret.to_bits());
                assert_eq!(f[0].success, s.terminated && s.reward > 0.0);
                if let Some(next) = eps.get(k + 1) {
                    assert_eq!(
                        u8s(v.obs()),
                        flatten(&next.reset.obs_image),
                        "{name}: auto-reset into episode {}",
                        k + 1
                    );
                }
            } else {
                assert!(v.finished().is_empty());
                assert_eq!(u8s(v.obs()), u8s(v.final_obs()));
            }
        }
    }
}

#[test]
fn auto_reset_continues_the_generator_stream_like_gymnasium() {
    // Random layouts per episode (Empty-Random, LavaGap) and obstacle draws (Dynamic-Obstacles)
    // only match if the unseeded reset continues the stream.
    replay_with_vec("Empty-Random-6x6__seed4__random.jsonl.gz");
    replay_with_vec("LavaGapS5__seed1__random.jsonl.gz");
    replay_with_vec("Dynamic-Obstacles-16x16__seed1__random3.jsonl.gz");
    replay_with_vec("MultiRoom-N2-S4__seed0__random.jsonl.gz");
    replay_with_vec("KeyCorridorS3R1__seed0__scripted.jsonl.gz");
}

#[test]
fn env_i_is_seeded_with_seed_plus_i() {
    let mut v = MiniGridVec::new("DoorKey-8x8", 4, false).unwrap();
    v.reset(100).unwrap();
    let obs = u8s(v.obs());
    for i in 0..4 {
        let mut e = MiniGridEnv::new("DoorKey-8x8").unwrap();
        e.reset(Some(100 + i as u64)).unwrap();
        assert_eq!(&obs[i * 147..(i + 1) * 147], e.obs());
        assert_eq!(v.envs()[i].agent_pos(), e.agent_pos());
    }
    assert_eq!(v.obs_space().shape, vec![7, 7, 3]);
    assert_eq!(v.action_space().n, 7);
}

#[test]
fn success_stats_and_reward_on_reaching_the_goal() {
    // Empty-5x5: start (1, 1) facing right, goal (3, 3).
    let mut v = MiniGridVec::new("MiniGrid-Empty-5x5-v0", 2, false).unwrap();
    v.reset(0).unwrap();
    let start = u8s(v.obs());
    for a in [2, 2, 1, 2] {
        v.step(&[a, 0]).unwrap();
        assert!(v.finished().is_empty());
    }
    v.step(&[2, 0]).unwrap();
    let f = v.finished();
    assert_eq!(f.len(), 1);
    assert!(f[0].success);
    assert_eq!(f[0].length, 5);
    assert_eq!(f[0].ret, 1.0 - 0.9 * (5.0 / 100.0));
    assert_eq!(v.rewards()[0], (1.0f64 - 0.9 * (5.0 / 100.0)) as f32);
    assert!(v.terminated()[0] && !v.truncated()[0]);
    // Env 0 restarted; env 1 kept turning.
    assert_eq!(u8s(v.obs())[..147], start[..147]);
    assert_ne!(u8s(v.final_obs())[..147], start[..147]);
}

#[test]
fn truncation_is_reported_without_success() {
    let mut v = MiniGridVec::new("DoorKey-5x5", 1, false).unwrap();
    v.reset(3).unwrap();
    for _ in 0..249 {
        v.step(&[0]).unwrap();
        assert!(v.finished().is_empty());
    }
    v.step(&[0]).unwrap();
    assert!(v.truncated()[0] && !v.terminated()[0]);
    assert_eq!(v.finished()[0].length, 250);
    assert!(!v.finished()[0].success);
    // The new layout is the single env's second, unseeded, episode.
    let mut e = MiniGridEnv::new("DoorKey-5x5").unwrap();
    e.reset(Some(3)).unwrap();
    e.reset(None).unwrap();
    assert_eq!(u8s(v.obs()), e.obs());
}

#[test]
fn fully_observable_encoding() {
    let v = MiniGridVec::new("DoorKey-8x8", 1, true).unwrap();
    assert_eq!(v.obs_space().shape, vec![8, 8, 3]);
    let o = u8s(v.obs());
    let e = &v.envs()[0];
    let (x, y) = e.agent_pos();
    let a = ((x * 8 + y) * 3) as usize;
    assert_eq!(o[a..a + 3], [10, 0, e.agent_dir()]);
    let mut grid = e.grid_encoding();
    grid[a..a + 3].copy_from_slice(&[10, 0, e.agent_dir()]);
    assert_eq!(o, grid);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let mut v = MiniGridVec::new("DoorKey-8x8", 2, false).unwrap();
    assert!(v.step(&[0]).is_err());
    assert!(v.step(&[0, 7]).unwrap_err().to_string().contains("invalid action"));
    // Dynamic-Obstacles maps any id >= 3 to "left", as MiniGrid does.
    let mut d = MiniGridVec::new("Dynamic-Obstacles-8x8", 1, false).unwrap();
    d.step(&[9]).unwrap();
    assert!(MiniGridVec::new("DoorKey-8x8", 0, false).is_err());
}

#[test]
fn make_uses_the_registry_and_suggests_ids() {
    let opts = EnvOptions { num_envs: 3, ..Default::default() };
    let mut env = hire_envs::make("minigrid-keycorridors8r5-v0", &opts).unwrap();
    assert_eq!(env.num_envs(), 3);
    env.reset(1).unwrap();
    env.step(&[2, 1, 0]).unwrap();
    let e = hire_envs::make("KeyCoridorS8R5", &opts).err().unwrap().to_string();
    assert!(e.contains("MiniGrid-KeyCorridorS8R5-v0"), "{e}");
    let fams = hire_core::registry::env_families();
    let mg: Vec<_> = fams.iter().filter(|f| f.preset == "minigrid").collect();
    assert_eq!(mg.len(), 19);
    assert!(mg.iter().all(|f| f.crate_name == "hire-envs" && !(f.known_ids)().is_empty()));
    // Sizes come from the id, also ones nobody registered.
    let v = hire_envs::make("MultiRoom-N3-S6", &opts).unwrap();
    assert_eq!(v.action_space().n, 7);
    let d = hire_envs::make("Dynamic-Obstacles-12x12", &opts).unwrap();
    assert_eq!(d.action_space().n, 3);
}

#[test]
fn impossible_sizes_fail_at_construction() {
    let t = std::time::Instant::now();
    let e = MiniGridEnv::new("MultiRoom-N40-S4").unwrap_err().to_string();
    assert!(e.contains("gave up"), "{e}");
    assert!(t.elapsed().as_secs() < 60);
    assert!(MiniGridEnv::new("MultiRoom-N70-S10").unwrap_err().to_string().contains("cannot fit"));
    assert!(MiniGridEnv::new("Fetch-4x4-N9").is_err());
    assert!(MiniGridEnv::new("KeyCorridorS2R3").is_err());
}
