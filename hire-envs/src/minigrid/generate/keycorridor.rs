//! Farama's `envs/keycorridor.py`: KeyCorridor.

use hire_core::Result;

use crate::minigrid::env::{MiniGridEnv, Target};
use crate::minigrid::object::{self as obj, ty};

impl MiniGridEnv {
    pub(super) fn gen_keycorridor(&mut self, size: i32, rows: i32) -> Result<()> {
        self.roomgrid(size, rows, 3);
        for j in 1..rows {
            self.remove_wall(1, j, 3)?;
        }
        let room = self.rand_int(0, rows);
        let (door_color, _) = self.add_door(2, room, Some(2), None, Some(true))?;
        let (target, pos) = self.add_object(2, room, Some(ty::BALL), None)?;
        self.task.target = Target::At(pos.0, pos.1);
        let key_row = self.rand_int(0, rows);
        self.add_object(0, key_row, Some(ty::KEY), Some(door_color))?;
        self.place_agent_in_room(Some(1), Some(rows / 2))?;
        self.connect_all()?;
        self.set_mission(format_args!("pick up the {} ball", obj::COLOR_NAMES[obj::color_of(target) as usize]));
        Ok(())
    }
}
