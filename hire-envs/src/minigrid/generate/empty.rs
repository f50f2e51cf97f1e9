//! Farama's `envs/empty.py`: Empty and Empty-Random.

use hire_core::Result;

use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object as obj;

impl MiniGridEnv {
    pub(super) fn gen_empty(&mut self, random_start: bool) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.outer_walls();
        self.set(w - 2, h - 2, obj::GOAL);
        if random_start {
            self.place_agent_anywhere()?
        } else {
            self.fixed_agent(1, 1, 0)
        }
        self.set_mission(format_args!("get to the green goal square"));
        Ok(())
    }
}
