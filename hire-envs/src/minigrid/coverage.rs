//! Per-episode exploration counts for the native envs: distinct agent cells, distinct
//! (cell, carried object, door states) combinations, and distinct rooms. They say whether a bonus
//! explores at all, independently of the task's goal.
//!
//! A room is a connected area of the layout's cells that are neither walls nor doors (4-connected;
//! objects, lava and the goal belong to the area they lie in), found once at reset: doors separate
//! rooms, openings in a wall do not. On MultiRoom, whose rooms form a chain joined by doors, the
//! rooms entered are how far along the chain the agent got (the start room is 1).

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
    /// Each cell's room (`y * width + x`), [`NO_ROOM`] on walls and doors (found at reset).
    room_of: Vec<u16>,
    /// Whether each room has been entered this episode.
    entered: Vec<bool>,
    rooms: u32,
    /// Flood-fill buffers, kept so that a reset does not allocate once warm.
    stack: Vec<(i32, i32)>,
    seeds: Vec<(i32, i32)>,
}

/// Walls and doors belong to no room.
const NO_ROOM: u16 = u16::MAX;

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
        self.find_rooms(env);
        self.record(env);
    }

    /// Label the rooms the agent can reach from its start, through doors, by flood fill (see the
    /// module's doc). Areas it can never reach (MultiRoom's floor outside its rooms) are none.
    fn find_rooms(&mut self, env: &MiniGridEnv) {
        let (w, h) = (env.width() as i32, env.height() as i32);
        let kind = |x: i32, y: i32| env.cell_encoding(x, y)[0];
        let open = |x: i32, y: i32| !matches!(kind(x, y), obj::ty::WALL | obj::ty::DOOR);
        let neighbours = |x: i32, y: i32| {
            [(x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)]
                .into_iter()
                .filter(move |&(nx, ny)| nx >= 0 && ny >= 0 && nx < w && ny < h)
        };
        self.room_of.clear();
        self.room_of.resize((w * h) as usize, NO_ROOM);
        let mut rooms: u16 = 0;
        // Seeds of rooms yet to fill: the start cell, then the far sides of the doors met.
        self.seeds.clear();
        self.seeds.push(env.agent_pos());
        while let Some((x0, y0)) = self.seeds.pop() {
            if self.room_of[(y0 * w + x0) as usize] != NO_ROOM || !open(x0, y0) {
                continue;
            }
            self.room_of[(y0 * w + x0) as usize] = rooms;
            self.stack.push((x0, y0));
            while let Some((x, y)) = self.stack.pop() {
                for (nx, ny) in neighbours(x, y) {
                    let k = (ny * w + nx) as usize;
                    if self.room_of[k] != NO_ROOM {
                        continue;
                    }
                    if open(nx, ny) {
                        self.room_of[k] = rooms;
                        self.stack.push((nx, ny));
                    } else if kind(nx, ny) == obj::ty::DOOR {
                        self.seeds.extend(neighbours(nx, ny));
                    }
                }
            }
            // A grid of at most 65 535 cells has fewer rooms than that.
            rooms += 1;
        }
        self.entered.clear();
        self.entered.resize(usize::from(rooms), false);
        self.rooms = 0;
    }

    /// Count the state `env` is in now.
    pub fn record(&mut self, env: &MiniGridEnv) {
        let (x, y) = env.agent_pos();
        let cell = y as u32 * env.width() as u32 + x as u32;
        self.cells.insert(cell);
        // The agent stands in no room while on a door's cell.
        let room = self.room_of.get(cell as usize).copied().unwrap_or(NO_ROOM);
        if room != NO_ROOM && !self.entered[usize::from(room)] {
            self.entered[usize::from(room)] = true;
            self.rooms += 1;
        }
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
        Coverage { cells: self.cells.len() as u32, states: self.states.len() as u32, rooms: Some(self.rooms) }
    }

    /// Rooms of this episode's layout.
    #[cfg(test)]
    fn layout_rooms(&self) -> u32 {
        self.entered.len() as u32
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
        assert_eq!(v.coverage(), Coverage { cells: 1, states: 1, rooms: Some(1) });
        // The agent starts at (1, 1) facing right: two steps forward reach (3, 1).
        for _ in 0..3 {
            env.step(action::FORWARD).unwrap();
            v.record(&env);
        }
        assert_eq!(env.agent_pos(), (3, 1));
        assert_eq!(v.coverage(), Coverage { cells: 3, states: 3, rooms: Some(1) });
        v.start(&env);
        assert_eq!(v.coverage(), Coverage { cells: 1, states: 1, rooms: Some(1) });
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

    /// A uniform-random walk from a fixed LCG, calling `each` after every step until the episode
    /// ends or `steps` run out.
    fn random_walk(
        env: &mut MiniGridEnv,
        v: &mut Visits,
        rng: &mut u64,
        steps: usize,
        mut each: impl FnMut(&MiniGridEnv, &Visits),
    ) {
        for _ in 0..steps {
            *rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let r = env.step(((*rng >> 33) % 6) as u32).unwrap();
            if r.terminated || r.truncated {
                return;
            }
            v.record(env);
            each(env, v);
        }
    }

    /// The flood fill against the generator's own rooms: on MultiRoom every chain room's interior
    /// is one room of its own and there are no others, and the rooms entered are how far along the
    /// chain the agent got (the highest chain index whose interior it stood in, plus one).
    #[test]
    fn multiroom_rooms_are_the_generators_chain() {
        let mut env = MiniGridEnv::new("MultiRoom-N4-S5").unwrap();
        let mut v = Visits::default();
        let mut rng = 7u64;
        let mut furthest_seen = 0;
        for seed in 0..300 {
            env.reset(Some(seed)).unwrap();
            v.start(&env);
            let chain = env.scratch.chain_best.clone();
            assert_eq!(v.layout_rooms() as usize, chain.len(), "seed {seed}");
            let w = env.width() as i32;
            let interior = |r: &crate::minigrid::scratch::ChainRoom| {
                let ((tx, ty), (sx, sy)) = (r.top, r.size);
                (ty + 1..ty + sy - 1).flat_map(move |y| (tx + 1..tx + sx - 1).map(move |x| (x, y)))
            };
            let mut labels = Vec::new();
            for room in &chain {
                let mut l: Vec<u16> = interior(room).map(|(x, y)| v.room_of[(y * w + x) as usize]).collect();
                l.dedup();
                assert_eq!(l.len(), 1, "seed {seed}: a chain room's interior is one room: {l:?}");
                assert_ne!(l[0], NO_ROOM);
                labels.push(l[0]);
            }
            labels.sort_unstable();
            labels.dedup();
            assert_eq!(labels.len(), chain.len(), "seed {seed}: chain rooms are distinct rooms");
            assert_eq!(v.coverage().rooms, Some(1), "the agent starts in the first room");
            let mut furthest = 0usize;
            random_walk(&mut env, &mut v, &mut rng, 2000, |env, v| {
                let (x, y) = env.agent_pos();
                if let Some(k) = chain.iter().position(|r| interior(r).any(|c| c == (x, y))) {
                    furthest = furthest.max(k);
                }
                assert_eq!(v.coverage().rooms, Some(furthest as u32 + 1), "seed {seed}");
            });
            furthest_seen = furthest_seen.max(furthest);
        }
        assert!(furthest_seen >= 2, "random walks get past a door or two in 300 episodes");
    }

    /// Layouts whose rooms are known by construction: one open area, FourRooms' gaps (not
    /// doors), DoorKey's two rooms, LockedRoom's six rooms and hallway, and KeyCorridorS3R3's
    /// six side rooms and its corridor (the middle column with its walls removed).
    #[test]
    fn rooms_of_known_layouts() {
        for (id, rooms) in
            [("Empty-8x8", 1), ("FourRooms", 1), ("DoorKey-8x8", 2), ("LockedRoom", 7), ("KeyCorridorS3R3", 7)]
        {
            let mut env = MiniGridEnv::new(id).unwrap();
            let mut v = Visits::default();
            for seed in 0..50 {
                env.reset(Some(seed)).unwrap();
                v.start(&env);
                assert_eq!(v.layout_rooms(), rooms, "{id} seed {seed}");
            }
        }
    }

    /// Counting stays bounded by the layout, restarts at reset, and never counts a door's cell:
    /// DoorKey's agent needs the door to enter the second room.
    #[test]
    fn doorkey_enters_the_second_room_only_through_the_door() {
        let mut env = MiniGridEnv::new("DoorKey-5x5").unwrap();
        let mut v = Visits::default();
        let mut rng = 99u64;
        let mut entered_both = false;
        for seed in 0..2000 {
            env.reset(Some(seed)).unwrap();
            v.start(&env);
            let mut before = 1;
            random_walk(&mut env, &mut v, &mut rng, 500, |env, v| {
                let rooms = v.coverage().rooms.unwrap();
                assert!((1..=2).contains(&rooms));
                // The step that enters the second room: the door behind the agent is open.
                if rooms == 2 && before == 1 {
                    entered_both = true;
                    let door = v.doors[0];
                    assert_eq!(env.cell_encoding(door.0, door.1)[2], crate::minigrid::object::state::OPEN);
                }
                before = rooms;
            });
            if entered_both {
                break;
            }
        }
        assert!(entered_both, "a random walk opens DoorKey-5x5's door and walks through within 2000 episodes");
    }
}
