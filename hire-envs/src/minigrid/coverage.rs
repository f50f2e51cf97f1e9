//! Per-episode exploration counts for the native envs: distinct agent cells, and distinct
//! (cell, carried object, door states) combinations. They say whether a bonus explores at all,
//! independently of the task's goal.

use std::collections::HashSet;

use hire_core::Coverage;

use super::env::MiniGridEnv;
use super::object::{self as obj};

/// The visits of one env's current episode.
#[derive(Debug, Clone, Default)]
pub struct Visits {
    cells: HashSet<u32>,
    states: HashSet<u64>,
    /// Grid indices of the doors of this episode's layout (found at reset; doors never move).
    doors: Vec<(i32, i32)>,
}

impl Visits {
    /// Start counting a new episode at `env`'s reset state.
    pub fn start(&mut self, env: &MiniGridEnv) {
        self.cells.clear();
        self.states.clear();
        self.doors.clear();
        for y in 0..env.height() as i32 {
            for x in 0..env.width() as i32 {
                if env.cell_encoding(x, y)[0] == obj::ty::DOOR {
                    self.doors.push((x, y));
                }
            }
        }
        self.record(env);
    }

    /// Count the state `env` is in now.
    pub fn record(&mut self, env: &MiniGridEnv) {
        let (x, y) = env.agent_pos();
        let cell = y as u32 * env.width() as u32 + x as u32;
        self.cells.insert(cell);
        // FNV-1a over the cell, the carried object and every door's cell code (its state).
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut mix = |b: u64| {
            h ^= b;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        };
        mix(u64::from(cell));
        let carried = env.carrying().map_or(0, |e| u64::from(e[0]) << 16 | u64::from(e[1]) << 8 | u64::from(e[2]));
        mix(carried);
        for &(dx, dy) in &self.doors {
            mix(u64::from(env.cell(dx, dy)));
        }
        self.states.insert(h);
    }

    /// The counts so far.
    pub fn coverage(&self) -> Coverage {
        Coverage { cells: self.cells.len() as u32, states: self.states.len() as u32 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::minigrid::action;

    /// Empty-5x5 has a 3x3 interior: turning in place covers one cell, walking the first row
    /// three; DoorKey counts picking the key up and opening the door as new states in place.
    #[test]
    fn counts_cells_and_states_by_hand() {
        let mut env = MiniGridEnv::new("Empty-5x5").unwrap();
        env.reset(Some(0)).unwrap();
        let mut v = Visits::default();
        v.start(&env);
        for _ in 0..4 {
            env.step(action::LEFT).unwrap();
            v.record(&env);
        }
        assert_eq!(v.coverage(), Coverage { cells: 1, states: 1 });
        // The agent starts at (1, 1) facing right: two steps forward reach (3, 1).
        for _ in 0..3 {
            env.step(action::FORWARD).unwrap();
            v.record(&env);
        }
        assert_eq!(env.agent_pos(), (3, 1));
        assert_eq!(v.coverage(), Coverage { cells: 3, states: 3 });
        v.start(&env);
        assert_eq!(v.coverage(), Coverage { cells: 1, states: 1 });
    }

    /// Picking the key up happens in place, so (cell, nothing) and (cell, key) are two states
    /// of one cell: after a pickup, states exceed cells. States never fall below cells.
    #[test]
    fn carrying_counts_as_a_new_state() {
        let mut env = MiniGridEnv::new("DoorKey-5x5").unwrap();
        let mut v = Visits::default();
        let mut rng = 12345u64;
        let mut picked = false;
        'episodes: for seed in 0..500 {
            env.reset(Some(seed)).unwrap();
            v.start(&env);
            assert_eq!(v.doors.len(), 1, "DoorKey has one door");
            loop {
                rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let a = ((rng >> 33) % 6) as u32;
                let before = env.carrying().is_some();
                let r = env.step(a).unwrap();
                if r.terminated || r.truncated {
                    break;
                }
                v.record(&env);
                let c = v.coverage();
                assert!(c.states >= c.cells, "{c:?}");
                if !before && env.carrying().is_some() {
                    assert!(c.states > c.cells, "the pickup cell is one cell, two states: {c:?}");
                    picked = true;
                    break 'episodes;
                }
            }
        }
        assert!(picked, "a random policy picks the key up within 500 episodes");
    }
}
