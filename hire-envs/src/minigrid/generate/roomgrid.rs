//! Farama's `core/roomgrid.py`: the RoomGrid base of KeyCorridor, Unlock* and ObstructedMaze.

use hire_core::Result;

use super::common::{REDRAW_CAP, Reject, fail};
use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, SORTED_COLORS, state, ty};
use crate::minigrid::scratch::Room;

impl MiniGridEnv {
    /// RoomGrid's base `_gen_grid`: walls of every room, door positions, default agent.
    pub(super) fn roomgrid(&mut self, size: i32, rows: i32, cols: i32) {
        self.scratch.rg = (size, rows, cols);
        let mut rooms = std::mem::take(&mut self.scratch.rooms);
        rooms.clear();
        for j in 0..rows {
            for i in 0..cols {
                let top = (i * (size - 1), j * (size - 1));
                rooms.push(Room { top, size: (size, size), ..Default::default() });
                self.wall_rect(top.0, top.1, size, size);
            }
        }
        for j in 0..rows {
            for i in 0..cols {
                let k = (j * cols + i) as usize;
                let top = rooms[k].top;
                let (xl, yl, xm, ym) = (top.0 + 1, top.1 + 1, top.0 + size - 1, top.1 + size - 1);
                if i < cols - 1 {
                    rooms[k].neighbor[0] = Some(k + 1);
                    rooms[k].door_pos[0] = (xm, self.rand_int(yl, ym));
                }
                if j < rows - 1 {
                    rooms[k].neighbor[1] = Some(k + cols as usize);
                    rooms[k].door_pos[1] = (self.rand_int(xl, xm), ym);
                }
                if i > 0 {
                    rooms[k].neighbor[2] = Some(k - 1);
                    rooms[k].door_pos[2] = rooms[k - 1].door_pos[0];
                }
                if j > 0 {
                    rooms[k].neighbor[3] = Some(k - cols as usize);
                    rooms[k].door_pos[3] = rooms[k - cols as usize].door_pos[1];
                }
            }
        }
        self.scratch.rooms = rooms;
        self.fixed_agent((cols / 2) * (size - 1) + size / 2, (rows / 2) * (size - 1) + size / 2, 0);
    }

    fn room_index(&self, i: i32, j: i32) -> Result<usize> {
        let (_, rows, cols) = self.scratch.rg;
        if i < 0 || j < 0 || i >= cols || j >= rows {
            return Err(fail(format!("room ({i}, {j}) outside the {cols} x {rows} room grid")));
        }
        Ok((j * cols + i) as usize)
    }

    /// RoomGrid's `add_door`; draws (slot, color, locked) only for arguments not given.
    /// Returns the door's color and position.
    pub(super) fn add_door(
        &mut self,
        i: i32,
        j: i32,
        slot: Option<usize>,
        col: Option<u8>,
        locked: Option<bool>,
    ) -> Result<(u8, (i32, i32))> {
        let k = self.room_index(i, j)?;
        let slot = match slot {
            Some(s) => s,
            None => {
                let mut found = None;
                for _ in 0..REDRAW_CAP {
                    let s = self.rng.below(4);
                    let r = &self.scratch.rooms[k];
                    if r.neighbor[s].is_some() && !r.doors[s] {
                        found = Some(s);
                        break;
                    }
                }
                found.ok_or_else(|| fail("add_door: no free door slot"))?
            }
        };
        let col = match col {
            Some(c) => c,
            None => self.rand_color(),
        };
        let locked = match locked {
            Some(l) => l,
            None => self.rand_bool(),
        };
        let room = self.scratch.rooms[k];
        let Some(nb) = room.neighbor[slot] else {
            return Err(fail("add_door: no neighbour on that side"));
        };
        if room.doors[slot] {
            return Err(fail("add_door: door already exists"));
        }
        let pos = room.door_pos[slot];
        self.scratch.rooms[k].locked = locked;
        self.set(pos.0, pos.1, obj::door(col, if locked { state::LOCKED } else { state::CLOSED }));
        self.scratch.rooms[k].doors[slot] = true;
        self.scratch.rooms[nb].doors[(slot + 2) % 4] = true;
        Ok((col, pos))
    }

    /// RoomGrid's `remove_wall`: clears the wall line between two rooms (not its ends).
    pub(super) fn remove_wall(&mut self, i: i32, j: i32, slot: usize) -> Result<()> {
        let k = self.room_index(i, j)?;
        let room = self.scratch.rooms[k];
        let Some(nb) = room.neighbor[slot] else {
            return Err(fail("remove_wall: invalid wall"));
        };
        let ((tx, ty), (w, h)) = (room.top, room.size);
        match slot {
            0 => (1..h - 1).for_each(|d| self.set(tx + w - 1, ty + d, obj::EMPTY)),
            1 => (1..w - 1).for_each(|d| self.set(tx + d, ty + h - 1, obj::EMPTY)),
            2 => (1..h - 1).for_each(|d| self.set(tx, ty + d, obj::EMPTY)),
            _ => (1..w - 1).for_each(|d| self.set(tx + d, ty, obj::EMPTY)),
        }
        self.scratch.rooms[k].doors[slot] = true;
        self.scratch.rooms[nb].doors[(slot + 2) % 4] = true;
        Ok(())
    }

    /// RoomGrid's `place_in_room`: anywhere in the room's rectangle, not next to the agent.
    pub(super) fn place_in_room(&mut self, i: i32, j: i32, c: u8, inner: u8) -> Result<(i32, i32)> {
        let k = self.room_index(i, j)?;
        let r = self.scratch.rooms[k];
        self.place_obj_in(c, inner, r.top, r.size, Reject::NextToAgent, 1000)
    }

    /// RoomGrid's `add_object` (kind, then color, drawn only when not given).
    pub(super) fn add_object(&mut self, i: i32, j: i32, kind: Option<u8>, col: Option<u8>) -> Result<(u8, (i32, i32))> {
        let kind = match kind {
            Some(k) => k,
            None => [ty::KEY, ty::BALL, ty::BOX][self.rng.below(3)],
        };
        let col = match col {
            Some(c) => c,
            None => self.rand_color(),
        };
        let c = obj::code(kind, col, 0);
        Ok((c, self.place_in_room(i, j, c, 0)?))
    }

    /// RoomGrid's `place_agent`: a room (drawn if not given), then base placements until the
    /// cell in front is empty or a wall.
    pub(super) fn place_agent_in_room(&mut self, i: Option<i32>, j: Option<i32>) -> Result<()> {
        let (_, rows, cols) = self.scratch.rg;
        let i = match i {
            Some(i) => i,
            None => self.rand_int(0, cols),
        };
        let j = match j {
            Some(j) => j,
            None => self.rand_int(0, rows),
        };
        let r = self.scratch.rooms[self.room_index(i, j)?];
        for _ in 0..REDRAW_CAP {
            self.place_agent(r.top, r.size, 1000)?;
            let (fx, fy) = self.front();
            let f = self.cell(fx, fy);
            if f == obj::EMPTY || obj::type_of(f) == ty::WALL {
                return Ok(());
            }
        }
        Err(fail("place_agent: no start cell facing an empty cell or a wall"))
    }

    /// RoomGrid's `connect_all`: adds unlocked doors until every room is reachable from the
    /// agent's room (doors, locked doors and removed walls all connect).
    pub(super) fn connect_all(&mut self) -> Result<()> {
        let (size, rows, cols) = self.scratch.rg;
        let n = (rows * cols) as usize;
        let start = self.room_index(self.ax / (size - 1), self.ay / (size - 1))?;
        let mut seen = std::mem::take(&mut self.scratch.seen);
        let mut stack = std::mem::take(&mut self.scratch.stack);
        seen.resize(n, false);
        let res = self.connect_loop(start, &mut seen, &mut stack);
        self.scratch.seen = seen;
        self.scratch.stack = stack;
        res
    }

    fn connect_loop(&mut self, start: usize, seen: &mut [bool], stack: &mut Vec<usize>) -> Result<()> {
        let (_, rows, cols) = self.scratch.rg;
        let n = seen.len();
        let mut itrs = 0;
        loop {
            if itrs > 5000 {
                return Err(fail("connect_all failed"));
            }
            itrs += 1;
            seen.iter_mut().for_each(|s| *s = false);
            stack.clear();
            stack.push(start);
            let mut count = 0;
            while let Some(k) = stack.pop() {
                if seen[k] {
                    continue;
                }
                seen[k] = true;
                count += 1;
                let r = &self.scratch.rooms[k];
                for s in 0..4 {
                    if r.doors[s]
                        && let Some(nb) = r.neighbor[s]
                    {
                        stack.push(nb);
                    }
                }
            }
            if count == n {
                return Ok(());
            }
            let i = self.rand_int(0, cols);
            let j = self.rand_int(0, rows);
            let s = self.rng.below(4);
            let k = (j * cols + i) as usize;
            let r = self.scratch.rooms[k];
            let Some(nb) = r.neighbor[s] else { continue };
            if r.doors[s] || r.locked || self.scratch.rooms[nb].locked {
                continue;
            }
            let c = SORTED_COLORS[self.rng.below(6)];
            self.add_door(i, j, Some(s), Some(c), Some(false))?;
        }
    }
}
