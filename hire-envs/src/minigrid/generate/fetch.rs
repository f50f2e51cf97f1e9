//! Farama's `envs/fetch.py`: Fetch.

use hire_core::Result;

use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, SORTED_COLORS, ty};

impl MiniGridEnv {
    pub(super) fn gen_fetch(&mut self, n: i32) -> Result<()> {
        self.outer_walls();
        let mut kinds = std::mem::take(&mut self.scratch.kinds);
        kinds.clear();
        let (t, s) = self.whole();
        while kinds.len() < n as usize {
            let k = [ty::KEY, ty::BALL][self.rng.below(2)];
            let c = SORTED_COLORS[self.rng.below(6)];
            self.place_obj(obj::code(k, c, 0), t, s)?;
            kinds.push((k, c));
        }
        self.place_agent_anywhere()?;
        let want = kinds[self.rng.below(kinds.len())];
        self.scratch.kinds = kinds;
        self.task.want = want;
        let syntax = ["get a", "go get a", "fetch a", "go fetch a", "you must fetch a"][self.rng.below(5)];
        let (tn, cn) = (obj::TYPE_NAMES[want.0 as usize], obj::COLOR_NAMES[want.1 as usize]);
        self.set_mission(format_args!("{syntax} {cn} {tn}"));
        Ok(())
    }
}
