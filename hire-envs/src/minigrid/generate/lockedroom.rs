//! Farama's `envs/lockedroom.py`: LockedRoom.

use hire_core::Result;

use super::common::{INF_TRIES, REDRAW_CAP, fail, take_at};
use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, SORTED_COLORS, state, ty};

impl MiniGridEnv {
    pub(super) fn gen_lockedroom(&mut self) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        for i in 0..w {
            self.set(i, 0, obj::WALL);
            self.set(i, h - 1, obj::WALL);
        }
        for j in 0..h {
            self.set(0, j, obj::WALL);
            self.set(w - 1, j, obj::WALL);
        }
        let (l, r) = (w / 2 - 2, w / 2 + 2);
        for j in 0..h {
            self.set(l, j, obj::WALL);
            self.set(r, j, obj::WALL);
        }
        // (top, size, door position) of the six rooms: left(0), right(0), left(1), ...
        let mut rooms = [((0, 0), (0, 0), (0, 0)); 6];
        for n in 0..3 {
            let j = n * (h / 3);
            for i in 0..l {
                self.set(i, j, obj::WALL);
            }
            for i in r..w {
                self.set(i, j, obj::WALL);
            }
            let size = (l + 1, h / 3 + 1);
            rooms[2 * n as usize] = ((0, j), size, (l, j + 3));
            rooms[2 * n as usize + 1] = ((r, j), size, (r, j + 3));
        }
        let locked = self.rng.below(6);
        let rand_pos = |env: &mut Self, k: usize| {
            let ((tx, ty), (sx, sy), _) = rooms[k];
            let x = env.rand_int(tx + 1, tx + sx - 1);
            let y = env.rand_int(ty + 1, ty + sy - 1);
            (x, y)
        };
        let (gx, gy) = rand_pos(self, locked);
        self.set(gx, gy, obj::GOAL);
        let mut colors = SORTED_COLORS;
        let mut room_colors = [0u8; 6];
        for (k, room) in rooms.iter().enumerate() {
            let c = take_at(&mut colors, 6 - k, self.rng.below(6 - k));
            room_colors[k] = c;
            let st = if k == locked { state::LOCKED } else { state::CLOSED };
            self.set(room.2.0, room.2.1, obj::door(c, st));
        }
        let mut key_room = None;
        for _ in 0..REDRAW_CAP {
            let k = self.rng.below(6);
            if k != locked {
                key_room = Some(k);
                break;
            }
        }
        let key_room = key_room.ok_or_else(|| fail("no key room found"))?;
        let (kx, ky) = rand_pos(self, key_room);
        self.set(kx, ky, obj::code(ty::KEY, room_colors[locked], 0));
        self.place_agent((l, 0), (r - l, h), INF_TRIES)?;
        let (lc, kc) =
            (obj::COLOR_NAMES[room_colors[locked] as usize], obj::COLOR_NAMES[room_colors[key_room] as usize]);
        self.set_mission(format_args!("get the {lc} key from the {kc} room, unlock the {lc} door and go to the goal"));
        Ok(())
    }
}
