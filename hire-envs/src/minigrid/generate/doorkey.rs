//! Farama's `envs/doorkey.py`: DoorKey.

use hire_core::Result;

use super::common::INF_TRIES;
use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, color, state, ty};

impl MiniGridEnv {
    pub(super) fn gen_doorkey(&mut self) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.outer_walls();
        self.set(w - 2, h - 2, obj::GOAL);
        let split = self.rand_int(2, w - 2);
        self.vert_wall(split, 0, h, obj::WALL);
        self.place_agent((0, 0), (split, h), INF_TRIES)?;
        let door_y = self.rand_int(1, h - 2);
        self.set(split, door_y, obj::door(color::YELLOW, state::LOCKED));
        self.place_obj(obj::code(ty::KEY, color::YELLOW, 0), (0, 0), (split, h))?;
        self.set_mission(format_args!("use the key to open the door and then get to the goal"));
        Ok(())
    }
}
