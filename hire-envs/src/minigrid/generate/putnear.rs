//! Farama's `envs/putnear.py`: PutNear.

use hire_core::Result;

use super::common::{INF_TRIES, REDRAW_CAP, Reject, fail};
use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, SORTED_COLORS, ty};

impl MiniGridEnv {
    pub(super) fn gen_putnear(&mut self, n: i32) -> Result<()> {
        self.outer_walls();
        let mut kinds = std::mem::take(&mut self.scratch.kinds);
        kinds.clear();
        self.scratch.placed.clear();
        let (t, s) = self.whole();
        let mut tries = 0;
        while kinds.len() < n as usize {
            tries += 1;
            if tries > REDRAW_CAP {
                self.scratch.kinds = kinds;
                return Err(fail("could not draw distinct objects"));
            }
            let k = [ty::KEY, ty::BALL, ty::BOX][self.rng.below(3)];
            let c = SORTED_COLORS[self.rng.below(6)];
            if kinds.contains(&(k, c)) {
                continue;
            }
            let p = match self.place_obj_in(obj::code(k, c, 0), 0, t, s, Reject::NearPlaced, INF_TRIES) {
                Ok(p) => p,
                Err(e) => {
                    self.scratch.kinds = kinds;
                    return Err(e);
                }
            };
            kinds.push((k, c));
            self.scratch.placed.push(p);
        }
        self.scratch.kinds = kinds;
        self.place_agent_anywhere()?;
        let m = self.rng.below(n as usize);
        let mut target = None;
        for _ in 0..REDRAW_CAP {
            let k = self.rng.below(n as usize);
            if k != m {
                target = Some(k);
                break;
            }
        }
        let tgt = target.ok_or_else(|| fail("PutNear needs at least two objects"))?;
        let (mv, tg) = (self.scratch.kinds[m], self.scratch.kinds[tgt]);
        self.task.want = mv;
        self.task.pos_b = self.scratch.placed[m];
        self.task.pos_a = self.scratch.placed[tgt];
        let name = |k: (u8, u8)| (obj::COLOR_NAMES[k.1 as usize], obj::TYPE_NAMES[k.0 as usize]);
        let ((mc, mt), (tc, tt)) = (name(mv), name(tg));
        self.set_mission(format_args!("put the {mc} {mt} near the {tc} {tt}"));
        Ok(())
    }
}
