//! Farama's `envs/redbluedoors.py`: RedBlueDoors.

use hire_core::Result;

use super::common::INF_TRIES;
use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, color, state};

impl MiniGridEnv {
    pub(super) fn gen_redbluedoors(&mut self, size: i32) -> Result<()> {
        self.wall_rect(0, 0, 2 * size, size);
        self.wall_rect(size / 2, 0, size, size);
        self.place_agent((size / 2, 0), (size, size), INF_TRIES)?;
        let y = self.rand_int(1, size - 1);
        self.set(size / 2, y, obj::door(color::RED, state::CLOSED));
        self.task.door_a = (size / 2, y);
        let y = self.rand_int(1, size - 1);
        self.set(size / 2 + size - 1, y, obj::door(color::BLUE, state::CLOSED));
        self.task.door_b = (size / 2 + size - 1, y);
        self.set_mission(format_args!("open the red door then the blue door"));
        Ok(())
    }
}
