//! Farama's `envs/multiroom.py`: MultiRoom's chain of rooms.

use hire_core::Result;

use super::common::{INF_TRIES, fail};
use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, SORTED_COLORS, state};
use crate::minigrid::scratch::ChainRoom;

/// Cap for MultiRoom's unbounded outer loop (N12-S10 needs about 1 100 on average, 9 616 at
/// most over 2 000 seeds).
const MULTIROOM_ATTEMPTS: u64 = 1_000_000;

impl MiniGridEnv {
    pub(super) fn gen_multiroom(&mut self, min_rooms: i32, max_rooms: i32, max_size: i32) -> Result<()> {
        let num = self.rand_int(min_rooms, max_rooms + 1) as usize;
        let mut best = std::mem::take(&mut self.scratch.chain_best);
        best.clear();
        let mut attempts = 0u64;
        let w = self.cfg.width;
        while best.len() < num {
            attempts += 1;
            if attempts > MULTIROOM_ATTEMPTS {
                let got = best.len();
                self.scratch.chain_best = best;
                return Err(fail(format!(
                    "MultiRoom generation gave up after {MULTIROOM_ATTEMPTS} attempts (at most {got} of {num} rooms fitted); use fewer or smaller rooms"
                )));
            }
            self.scratch.chain_cur.clear();
            let entry = (self.rand_int(0, w - 2), self.rand_int(0, w - 2));
            self.place_room(num, 4, max_size, 2, entry);
            if self.scratch.chain_cur.len() > best.len() {
                std::mem::swap(&mut self.scratch.chain_cur, &mut best);
            }
        }
        self.scratch.multiroom_attempts = attempts;
        let mut prev_color: Option<u8> = None;
        for (k, room) in best.iter().enumerate() {
            let ((tx, ty), (sx, sy)) = (room.top, room.size);
            for i in 0..sx {
                self.set(tx + i, ty, obj::WALL);
                self.set(tx + i, ty + sy - 1, obj::WALL);
            }
            for j in 0..sy {
                self.set(tx, ty + j, obj::WALL);
                self.set(tx + sx - 1, ty + j, obj::WALL);
            }
            if k > 0 {
                // sorted(all colors - {previous door color})
                let mut choices = [0u8; 6];
                let mut n = 0;
                for &c in &SORTED_COLORS {
                    if Some(c) != prev_color {
                        choices[n] = c;
                        n += 1;
                    }
                }
                let c = choices[self.rng.below(n)];
                self.set(room.entry.0, room.entry.1, obj::door(c, state::CLOSED));
                prev_color = Some(c);
            }
        }
        let (first, last) = (best[0], best[best.len() - 1]);
        self.scratch.chain_best = best;
        self.place_agent(first.top, first.size, INF_TRIES)?;
        self.place_obj(obj::GOAL, last.top, last.size)?;
        self.set_mission(format_args!("traverse the rooms to get to the goal"));
        Ok(())
    }

    /// MultiRoom's `_placeRoom`: appends to `scratch.chain_cur`; returns false only when this
    /// room itself does not fit.
    fn place_room(&mut self, num_left: usize, min_sz: i32, max_sz: i32, entry_wall: i32, entry: (i32, i32)) -> bool {
        let sx = self.rand_int(min_sz, max_sz + 1);
        let sy = self.rand_int(min_sz, max_sz + 1);
        let (tx, ty) = if self.scratch.chain_cur.is_empty() {
            entry
        } else {
            match entry_wall {
                0 => (entry.0 - sx + 1, self.rand_int(entry.1 - sy + 2, entry.1)),
                1 => (self.rand_int(entry.0 - sx + 2, entry.0), entry.1 - sy + 1),
                2 => (entry.0, self.rand_int(entry.1 - sy + 2, entry.1)),
                _ => (self.rand_int(entry.0 - sx + 2, entry.0), entry.1),
            }
        };
        if tx < 0 || ty < 0 || tx + sx > self.cfg.width || ty + sy >= self.cfg.height {
            return false;
        }
        let list = &self.scratch.chain_cur;
        // The room it is attached to (the last one) may share a wall; no other may overlap.
        for r in &list[..list.len().saturating_sub(1)] {
            let apart = tx + sx < r.top.0 || r.top.0 + r.size.0 <= tx || ty + sy < r.top.1 || r.top.1 + r.size.1 <= ty;
            if !apart {
                return false;
            }
        }
        self.scratch.chain_cur.push(ChainRoom { top: (tx, ty), size: (sx, sy), entry });
        if num_left == 1 {
            return true;
        }
        for _ in 0..8 {
            let mut walls = [0i32; 3];
            let mut n = 0;
            for wall in 0..4 {
                if wall != entry_wall {
                    walls[n] = wall;
                    n += 1;
                }
            }
            let exit = walls[self.rng.below(3)];
            let exit_pos = match exit {
                0 => (tx + sx - 1, ty + self.rand_int(1, sy - 1)),
                1 => (tx + self.rand_int(1, sx - 1), ty + sy - 1),
                2 => (tx, ty + self.rand_int(1, sy - 1)),
                _ => (tx + self.rand_int(1, sx - 1), ty),
            };
            if self.place_room(num_left - 1, min_sz, max_sz, (exit + 2) % 4, exit_pos) {
                break;
            }
        }
        true
    }
}
