//! Farama's `envs/lavagap.py`: LavaGap.

use hire_core::Result;

use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object as obj;

impl MiniGridEnv {
    pub(super) fn gen_lavagap(&mut self) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.outer_walls();
        self.fixed_agent(1, 1, 0);
        self.set(w - 2, h - 2, obj::GOAL);
        let gx = self.rand_int(2, w - 2);
        let gy = self.rand_int(1, h - 1);
        self.vert_wall(gx, 1, h - 2, obj::LAVA);
        self.set(gx, gy, obj::EMPTY);
        self.set_mission(format_args!("avoid the lava and get to the green goal square"));
        Ok(())
    }
}
