//! Farama's `envs/gotodoor.py`: GoToDoor.

use hire_core::Result;

use super::common::{INF_TRIES, REDRAW_CAP, fail};
use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, SORTED_COLORS, state};

impl MiniGridEnv {
    pub(super) fn gen_gotodoor(&mut self) -> Result<()> {
        let (w, h) = (self.rand_int(5, self.cfg.width + 1), self.rand_int(5, self.cfg.height + 1));
        self.wall_rect(0, 0, w, h);
        let pos = [
            (self.rand_int(2, w - 2), 0),
            (self.rand_int(2, w - 2), h - 1),
            (0, self.rand_int(2, h - 2)),
            (w - 1, self.rand_int(2, h - 2)),
        ];
        let mut colors = [0u8; 4];
        let mut n = 0;
        let mut tries = 0;
        while n < 4 {
            tries += 1;
            if tries > REDRAW_CAP {
                return Err(fail("could not draw four door colors"));
            }
            let c = SORTED_COLORS[self.rng.below(6)];
            if colors[..n].contains(&c) {
                continue;
            }
            colors[n] = c;
            n += 1;
        }
        for (p, &c) in pos.iter().zip(&colors) {
            self.set(p.0, p.1, obj::door(c, state::CLOSED));
        }
        self.place_agent((0, 0), (w, h), INF_TRIES)?;
        let k = self.rng.below(4);
        self.task.pos_a = pos[k];
        self.set_mission(format_args!("go to the {} door", obj::COLOR_NAMES[colors[k] as usize]));
        Ok(())
    }
}
