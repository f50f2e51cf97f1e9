//! Farama's `envs/memory.py`: Memory.

use hire_core::Result;

use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, color, ty};

impl MiniGridEnv {
    pub(super) fn gen_memory(&mut self, random_length: bool) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.outer_walls();
        let (upper, lower) = (h / 2 - 2, h / 2 + 2);
        let end = if random_length { self.rand_int(4, w - 2) } else { w - 3 };
        for i in 1..5 {
            self.set(i, upper, obj::WALL);
            self.set(i, lower, obj::WALL);
        }
        self.set(4, upper + 1, obj::WALL);
        self.set(4, lower - 1, obj::WALL);
        for i in 5..end {
            self.set(i, upper + 1, obj::WALL);
            self.set(i, lower - 1, obj::WALL);
        }
        for j in 0..h {
            if j != h / 2 {
                self.set(end, j, obj::WALL);
            }
            self.set(end + 2, j, obj::WALL);
        }
        let ax = self.rand_int(1, end + 1);
        self.fixed_agent(ax, h / 2, 0);
        let start = [ty::KEY, ty::BALL][self.rng.below(2)];
        self.set(1, h / 2 - 1, obj::code(start, color::GREEN, 0));
        let others = [[ty::BALL, ty::KEY], [ty::KEY, ty::BALL]][self.rng.below(2)];
        let (p0, p1) = ((end + 1, h / 2 - 2), (end + 1, h / 2 + 2));
        self.set(p0.0, p0.1, obj::code(others[0], color::GREEN, 0));
        self.set(p1.0, p1.1, obj::code(others[1], color::GREEN, 0));
        if start == others[0] {
            self.task.pos_a = (p0.0, p0.1 + 1);
            self.task.pos_b = (p1.0, p1.1 - 1);
        } else {
            self.task.pos_a = (p1.0, p1.1 - 1);
            self.task.pos_b = (p0.0, p0.1 + 1);
        }
        self.set_mission(format_args!("go to the matching object at the end of the hallway"));
        Ok(())
    }
}
