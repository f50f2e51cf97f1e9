//! Farama's `envs/dynamicobstacles.py`: Dynamic-Obstacles (the balls move in `env.rs`'s step).

use hire_core::Result;

use super::common::Reject;
use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, color, ty};

impl MiniGridEnv {
    pub(super) fn gen_dynamic_obstacles(&mut self, n: i32, random_start: bool) -> Result<()> {
        // Farama's room, goal, agent and mission are Empty's, the balls are placed after them.
        self.gen_empty(random_start)?;
        let ball = obj::code(ty::BALL, color::BLUE, 0);
        let (t, s) = self.whole();
        for _ in 0..n {
            let p = self.place_obj_in(ball, 0, t, s, Reject::None, 100)?;
            self.task.obstacles.push(p);
        }
        Ok(())
    }
}
