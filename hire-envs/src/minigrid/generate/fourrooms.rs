//! Farama's `envs/fourrooms.py`: FourRooms.

use hire_core::Result;

use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object as obj;

impl MiniGridEnv {
    pub(super) fn gen_fourrooms(&mut self) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.outer_walls();
        let (rw, rh) = (w / 2, h / 2);
        for j in 0..2 {
            for i in 0..2 {
                let (xl, yt) = (i * rw, j * rh);
                let (xr, yb) = (xl + rw, yt + rh);
                if i + 1 < 2 {
                    self.vert_wall(xr, yt, rh, obj::WALL);
                    let y = self.rand_int(yt + 1, yb);
                    self.set(xr, y, obj::EMPTY);
                }
                if j + 1 < 2 {
                    self.horz_wall(xl, yb, rw, obj::WALL);
                    let x = self.rand_int(xl + 1, xr);
                    self.set(x, yb, obj::EMPTY);
                }
            }
        }
        self.place_agent_anywhere()?;
        let (t, s) = self.whole();
        self.place_obj(obj::GOAL, t, s)?;
        self.set_mission(format_args!("reach the goal"));
        Ok(())
    }
}
