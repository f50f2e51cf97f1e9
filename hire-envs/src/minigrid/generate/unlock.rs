//! Farama's `envs/unlock.py`, `unlockpickup.py` and `blockedunlockpickup.py`.

use hire_core::Result;

use crate::minigrid::env::{MiniGridEnv, Target};
use crate::minigrid::object::{self as obj, ty};

impl MiniGridEnv {
    pub(super) fn gen_unlock(&mut self) -> Result<()> {
        self.roomgrid(6, 1, 2);
        let (c, pos) = self.add_door(0, 0, Some(0), None, Some(true))?;
        self.add_object(0, 0, Some(ty::KEY), Some(c))?;
        self.place_agent_in_room(Some(0), Some(0))?;
        self.task.door_a = pos;
        self.set_mission(format_args!("open the door"));
        Ok(())
    }

    pub(super) fn gen_unlockpickup(&mut self, blocked: bool) -> Result<()> {
        self.roomgrid(6, 1, 2);
        let (target, tpos) = self.add_object(1, 0, Some(ty::BOX), None)?;
        self.task.target = Target::At(tpos.0, tpos.1);
        let (c, pos) = self.add_door(0, 0, Some(0), None, Some(true))?;
        if blocked {
            let bc = self.rand_color();
            self.set(pos.0 - 1, pos.1, obj::code(ty::BALL, bc, 0));
        }
        self.add_object(0, 0, Some(ty::KEY), Some(c))?;
        self.place_agent_in_room(Some(0), Some(0))?;
        self.set_mission(format_args!("pick up the {} box", obj::COLOR_NAMES[obj::color_of(target) as usize]));
        Ok(())
    }
}
