//! Farama's `envs/distshift.py`: DistShift1 and DistShift2.

use hire_core::Result;

use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object as obj;

impl MiniGridEnv {
    pub(super) fn gen_distshift(&mut self, strip2_row: i32) -> Result<()> {
        let w = self.cfg.width;
        self.outer_walls();
        self.set(w - 2, 1, obj::GOAL);
        for i in 0..w - 6 {
            self.set(3 + i, 1, obj::LAVA);
            self.set(3 + i, strip2_row, obj::LAVA);
        }
        self.fixed_agent(1, 1, 0);
        self.set_mission(format_args!("get to the green goal square"));
        Ok(())
    }
}
