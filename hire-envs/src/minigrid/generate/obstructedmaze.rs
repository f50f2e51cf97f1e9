//! Farama's `envs/obstructedmaze.py` and `obstructedmaze_v1.py`: ObstructedMaze.

use hire_core::Result;

use super::common::take_at;
use crate::minigrid::env::{DIR_TO_VEC, MiniGridEnv, Target};
use crate::minigrid::object::{self as obj, SORTED_COLORS, color, ty};

impl MiniGridEnv {
    /// ObstructedMazeEnv's base: RoomGrid plus a random order of all six colors.
    fn obstructed_base(&mut self, rows: i32, cols: i32) -> [u8; 6] {
        self.roomgrid(6, rows, cols);
        let mut lst = SORTED_COLORS;
        let mut out = [0u8; 6];
        for (k, o) in out.iter_mut().enumerate() {
            *o = take_at(&mut lst, 6 - k, self.rng.below(6 - k));
        }
        self.set_mission(format_args!("pick up the blue ball"));
        out
    }

    /// ObstructedMaze's `add_door`: a door, a green ball blocking it from the room side, and
    /// for a locked door its key (in a grey box when `key_in_box`) somewhere in the room.
    fn om_add_door(
        &mut self,
        i: i32,
        j: i32,
        slot: usize,
        col: u8,
        locked: bool,
        key_in_box: bool,
        blocked: bool,
    ) -> Result<()> {
        let (_, pos) = self.add_door(i, j, Some(slot), Some(col), Some(locked))?;
        if blocked {
            self.om_block(pos, slot);
        }
        if locked {
            self.om_add_key(i, j, col, key_in_box)?;
        }
        Ok(())
    }

    fn om_block(&mut self, pos: (i32, i32), slot: usize) {
        let (dx, dy) = DIR_TO_VEC[slot];
        self.set(pos.0 - dx, pos.1 - dy, obj::code(ty::BALL, color::GREEN, 0));
    }

    fn om_add_key(&mut self, i: i32, j: i32, col: u8, key_in_box: bool) -> Result<()> {
        let key = obj::code(ty::KEY, col, 0);
        if key_in_box {
            self.place_in_room(i, j, obj::code(ty::BOX, color::GREY, 0), key)?;
        } else {
            self.place_in_room(i, j, key, 0)?;
        }
        Ok(())
    }

    pub(super) fn gen_obstructed1(&mut self, key_in_box: bool, blocked: bool) -> Result<()> {
        let colors = self.obstructed_base(1, 2);
        self.om_add_door(0, 0, 0, colors[0], true, key_in_box, blocked)?;
        let (_, pos) = self.add_object(1, 0, Some(ty::BALL), Some(color::BLUE))?;
        self.task.target = Target::At(pos.0, pos.1);
        self.place_agent_in_room(Some(0), Some(0))
    }

    pub(super) fn gen_obstructed_full(
        &mut self,
        agent_room: (i32, i32),
        key_in_box: bool,
        blocked: bool,
        quarters: i32,
        v1: bool,
    ) -> Result<()> {
        let colors = self.obstructed_base(3, 3);
        let sides = [(2, 1), (1, 2), (0, 1), (1, 0)];
        for (i, &(si, sj)) in sides.iter().enumerate().take(quarters as usize) {
            self.om_add_door(1, 1, i, colors[i], false, false, false)?;
            let slots = [(i + 3) % 4, (i + 1) % 4];
            let cols = [colors[(i + 5) % 6], colors[(i + 1) % 6]];
            if v1 {
                // v1: both locked doors (and blocking balls) first, then both keys.
                for (&s, &c) in slots.iter().zip(&cols) {
                    let (_, pos) = self.add_door(si, sj, Some(s), Some(c), Some(true))?;
                    if blocked {
                        self.om_block(pos, s);
                    }
                }
                for &c in &cols {
                    self.om_add_key(si, sj, c, key_in_box)?;
                }
            } else {
                for (&s, &c) in slots.iter().zip(&cols) {
                    self.om_add_door(si, sj, s, c, true, key_in_box, blocked)?;
                }
            }
        }
        let corners = [(2, 0), (2, 2), (0, 2), (0, 0)];
        let (ci, cj) = corners[self.rng.below(quarters as usize)];
        let (_, pos) = self.add_object(ci, cj, Some(ty::BALL), Some(color::BLUE))?;
        self.task.target = Target::At(pos.0, pos.1);
        self.place_agent_in_room(Some(agent_room.0), Some(agent_room.1))
    }
}
