//! Farama's `envs/crossing.py`: SimpleCrossing and LavaCrossing.

use hire_core::Result;

use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object as obj;

impl MiniGridEnv {
    pub(super) fn gen_crossing(&mut self, crossings: i32, lava: bool) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.outer_walls();
        self.fixed_agent(1, 1, 0);
        self.set(w - 2, h - 2, obj::GOAL);
        // Candidate rivers: verticals (x positions) first, then horizontals (y positions).
        let mut rivers: Vec<(bool, i32)> = (2..h - 2).step_by(2).map(|i| (true, i)).collect();
        rivers.extend((2..w - 2).step_by(2).map(|j| (false, j)));
        self.rng.shuffle(&mut rivers);
        rivers.truncate(crossings.max(0) as usize);
        let mut rv: Vec<i32> = rivers.iter().filter(|r| r.0).map(|r| r.1).collect();
        let mut rh: Vec<i32> = rivers.iter().filter(|r| !r.0).map(|r| r.1).collect();
        rv.sort_unstable();
        rh.sort_unstable();
        let o = if lava { obj::LAVA } else { obj::WALL };
        for i in 1..w - 1 {
            for &j in &rh {
                self.set(i, j, o);
            }
        }
        for &i in &rv {
            for j in 1..h - 1 {
                self.set(i, j, o);
            }
        }
        // `true` = cross a vertical river (move right), `false` = a horizontal one (move down).
        let mut path: Vec<bool> =
            std::iter::repeat_n(true, rv.len()).chain(std::iter::repeat_n(false, rh.len())).collect();
        self.rng.shuffle(&mut path);
        let limits_v: Vec<i32> = std::iter::once(0).chain(rv.iter().copied()).chain(std::iter::once(h - 1)).collect();
        let limits_h: Vec<i32> = std::iter::once(0).chain(rh.iter().copied()).chain(std::iter::once(w - 1)).collect();
        let (mut ri, mut rj) = (0usize, 0usize);
        for across in path {
            let (i, j) = if across {
                let i = limits_v[ri + 1];
                let j = self.rng.choice_range((limits_h[rj] + 1) as i64, limits_h[rj + 1] as i64) as i32;
                ri += 1;
                (i, j)
            } else {
                let i = self.rng.choice_range((limits_v[ri] + 1) as i64, limits_v[ri + 1] as i64) as i32;
                let j = limits_h[rj + 1];
                rj += 1;
                (i, j)
            };
            self.set(i, j, obj::EMPTY);
        }
        if lava {
            self.set_mission(format_args!("avoid the lava and get to the green goal square"));
        } else {
            self.set_mission(format_args!("find the opening and get to the green goal square"));
        }
        Ok(())
    }
}
