//! Helpers every generator shares: MiniGrid's `Grid` drawing methods, the `_rand_*` draws,
//! `place_obj` / `place_agent` rejection sampling, the retry caps and the error constructor.

use hire_core::{Error, Result};

use crate::minigrid::env::MiniGridEnv;
use crate::minigrid::object::{self as obj, SORTED_COLORS};

/// Cap for Python's `max_tries=math.inf` placements.
pub(super) const INF_TRIES: u64 = 1_000_000;
/// Cap for the small `while True` loops that redraw until a condition holds.
pub(super) const REDRAW_CAP: u32 = 100_000;

/// Extra rejection rules of `place_obj`.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Reject {
    None,
    /// RoomGrid's `reject_next_to`: Manhattan distance < 2 from the agent.
    NextToAgent,
    /// PutNear: Chebyshev distance <= 1 from an object placed before (`scratch.placed`).
    NearPlaced,
}

/// Removes and returns `list[k]` from the first `len` entries, keeping their order
/// (Python's `list.remove` on a sorted list).
pub(super) fn take_at(list: &mut [u8; 6], len: usize, k: usize) -> u8 {
    let v = list[k];
    list.copy_within(k + 1..len, k);
    v
}

pub(super) fn fail(msg: impl Into<String>) -> Error {
    Error::Env(msg.into())
}

impl MiniGridEnv {
    // ---- grid helpers (MiniGrid's Grid methods) ----

    /// `grid.set`; writing replaces whatever was there, box contents included.
    pub(super) fn set(&mut self, x: i32, y: i32, c: u8) {
        if self.in_grid(x, y) {
            let i = self.idx(x, y);
            self.cells[i] = c;
            self.inner[i] = 0;
        }
    }

    pub(super) fn horz_wall(&mut self, x: i32, y: i32, len: i32, c: u8) {
        for i in 0..len {
            self.set(x + i, y, c);
        }
    }

    pub(super) fn vert_wall(&mut self, x: i32, y: i32, len: i32, c: u8) {
        for j in 0..len {
            self.set(x, y + j, c);
        }
    }

    pub(super) fn wall_rect(&mut self, x: i32, y: i32, w: i32, h: i32) {
        self.horz_wall(x, y, w, obj::WALL);
        self.horz_wall(x, y + h - 1, w, obj::WALL);
        self.vert_wall(x, y, h, obj::WALL);
        self.vert_wall(x + w - 1, y, h, obj::WALL);
    }

    /// The four outer walls, as `horz_wall`/`vert_wall` with default lengths draw them.
    pub(super) fn outer_walls(&mut self) {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.wall_rect(0, 0, w, h);
    }

    // ---- random helpers (MiniGridEnv._rand_*) ----

    pub(super) fn rand_int(&mut self, lo: i32, hi: i32) -> i32 {
        self.rng.integers(lo as i64, hi as i64) as i32
    }

    pub(super) fn rand_bool(&mut self) -> bool {
        self.rng.integers(0, 2) == 0
    }

    pub(super) fn rand_color(&mut self) -> u8 {
        SORTED_COLORS[self.rng.below(6)]
    }

    /// `place_obj`: rejection sampling in a rectangle, two draws (x, y) per try, up to
    /// `max_tries + 1` tries. Writes `c` (with box contents `inner`) at the chosen cell.
    pub(super) fn place_obj_in(
        &mut self,
        c: u8,
        inner: u8,
        top: (i32, i32),
        size: (i32, i32),
        reject: Reject,
        max_tries: u64,
    ) -> Result<(i32, i32)> {
        let top = (top.0.max(0) as i64, top.1.max(0) as i64);
        let xh = (top.0 + size.0 as i64).min(self.cfg.width as i64);
        let yh = (top.1 + size.1 as i64).min(self.cfg.height as i64);
        if xh <= top.0 || yh <= top.1 {
            return Err(fail("place_obj: empty placement rectangle"));
        }
        for _ in 0..=max_tries {
            let x = self.rng.integers(top.0, xh) as i32;
            let y = self.rng.integers(top.1, yh) as i32;
            if self.cell(x, y) != obj::EMPTY || (x, y) == (self.ax, self.ay) {
                continue;
            }
            let rejected = match reject {
                Reject::None => false,
                Reject::NextToAgent => (self.ax - x).abs() + (self.ay - y).abs() < 2,
                Reject::NearPlaced => {
                    self.scratch.placed.iter().any(|&(px, py)| (x - px).abs() <= 1 && (y - py).abs() <= 1)
                }
            };
            if rejected {
                continue;
            }
            if c != obj::EMPTY {
                self.set(x, y, c);
                let i = self.idx(x, y);
                self.inner[i] = inner;
            }
            return Ok((x, y));
        }
        Err(fail(format!("place_obj: no free cell found in {} tries", max_tries + 1)))
    }

    pub(super) fn place_obj(&mut self, c: u8, top: (i32, i32), size: (i32, i32)) -> Result<(i32, i32)> {
        self.place_obj_in(c, 0, top, size, Reject::None, INF_TRIES)
    }

    pub(super) fn whole(&self) -> ((i32, i32), (i32, i32)) {
        ((0, 0), (self.cfg.width, self.cfg.height))
    }

    /// Base `place_agent`: forgets the old position, samples a free cell, then a direction.
    pub(super) fn place_agent(&mut self, top: (i32, i32), size: (i32, i32), max_tries: u64) -> Result<()> {
        self.ax = -1;
        self.ay = -1;
        let (x, y) = self.place_obj_in(obj::EMPTY, 0, top, size, Reject::None, max_tries)?;
        self.ax = x;
        self.ay = y;
        self.dir = self.rand_int(0, 4) as u8;
        Ok(())
    }

    pub(super) fn place_agent_anywhere(&mut self) -> Result<()> {
        let (t, s) = self.whole();
        self.place_agent(t, s, INF_TRIES)
    }

    pub(super) fn fixed_agent(&mut self, x: i32, y: i32, dir: u8) {
        self.ax = x;
        self.ay = y;
        self.dir = dir;
    }
}
