//! Every known id builds, generates on many seeds and steps with random actions while the
//! engine's invariants hold; ids are accepted in all their spellings.

use hire_envs::minigrid::config::{all_known_ids, parse};
use hire_envs::minigrid::{MiniGridEnv, VIEW_LEN};

#[test]
fn every_family_generates_and_steps() {
    let ids = all_known_ids();
    assert!(ids.len() >= 70);
    let mut lcg = 12345u64;
    for id in &ids {
        let mut env = MiniGridEnv::new(id).unwrap_or_else(|e| panic!("{id}: {e}"));
        for seed in 0..4 {
            env.reset(Some(seed)).unwrap_or_else(|e| panic!("{id} seed {seed}: {e}"));
            assert!(!env.mission().is_empty());
            for _ in 0..60 {
                lcg = lcg.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let a = ((lcg >> 33) % env.n_actions() as u64) as u32;
                let r = env.step(a).unwrap();
                let obs = env.obs();
                assert_eq!(obs.len(), VIEW_LEN);
                // The agent's cell shows the carried object or empty.
                let me = &obs[(3 * 7 + 6) * 3..(3 * 7 + 6) * 3 + 3];
                assert_eq!(me, env.carrying().unwrap_or([1, 0, 0]), "{id}");
                assert_eq!(
                    obs[(3 * 7 + 5) * 3..(3 * 7 + 5) * 3 + 3],
                    {
                        let (dx, dy) = hire_envs::minigrid::DIR_TO_VEC[env.agent_dir() as usize];
                        let (x, y) = env.agent_pos();
                        env.cell_encoding(x + dx, y + dy)
                    },
                    "{id}: the cell in front is always visible"
                );
                assert!(r.reward >= -1.0 && r.reward < 1.0);
                assert!(env.step_count() <= env.max_steps());
                if r.terminated || r.truncated {
                    env.reset(None).unwrap();
                }
            }
        }
    }
}

#[test]
fn ids_in_every_spelling() {
    for (a, b) in [
        ("MiniGrid-KeyCorridorS9R6-v0", "keycorridors9r6"),
        ("MiniGrid-MultiRoom-N10-S10-v0", "MULTIROOM-N10-S10"),
        ("MiniGrid-Dynamic-Obstacles-16x16-v0", "dynamic-obstacles-16x16"),
        ("MiniGrid-LockedRoom-v0", "LockedRoom"),
    ] {
        assert_eq!(parse(a).unwrap(), parse(b).unwrap());
    }
    let c = parse("KeyCorridorS7R4").unwrap();
    assert_eq!((c.width, c.height, c.max_steps), (19, 25, 30 * 49));
}

#[test]
fn multiroom_retries_match_the_python_counts() {
    // Farama MiniGrid 3.2's counts: seed 0 needs 775 attempts and seed 1 2 920 for
    // MultiRoom-N12-S10.
    let mut env = MiniGridEnv::new("MultiRoom-N12-S10").unwrap();
    env.reset(Some(0)).unwrap();
    assert_eq!(env.multiroom_attempts(), 775);
    env.reset(Some(1)).unwrap();
    assert_eq!(env.multiroom_attempts(), 2920);
}
