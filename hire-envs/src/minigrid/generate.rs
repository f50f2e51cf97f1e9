//! Layout generators, one per family, ported draw for draw from MiniGrid 3.2.
//!
//! Every random choice goes through [`NpRng`](crate::rng::NpRng) in the library's order, so a
//! seed gives the Python layout. Python's unbounded retry loops get generous caps here and end
//! in an error instead of hanging; the caps are far beyond anything a valid size reaches.

use hire_core::{Error, Result};

use super::config::Family;
use super::env::{DIR_TO_VEC, MiniGridEnv, Target};
use super::object::{self as obj, SORTED_COLORS, color, state, ty};

/// Cap for Python's `max_tries=math.inf` placements.
const INF_TRIES: u64 = 1_000_000;
/// Cap for MultiRoom's unbounded outer loop (N12-S10 needs about 1 100 on average, 9 616 at
/// most over 2 000 seeds).
const MULTIROOM_ATTEMPTS: u64 = 1_000_000;
/// Cap for the small `while True` loops that redraw until a condition holds.
const REDRAW_CAP: u32 = 100_000;

/// A room of the RoomGrid families.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Room {
    top: (i32, i32),
    size: (i32, i32),
    door_pos: [(i32, i32); 4],
    neighbor: [Option<usize>; 4],
    /// A door (or a removed wall) on each side: both count as connections.
    doors: [bool; 4],
    locked: bool,
}

/// A room of MultiRoom's chain.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ChainRoom {
    pub top: (i32, i32),
    pub size: (i32, i32),
    pub entry: (i32, i32),
}

/// Buffers reused across resets, so generating a layout does not allocate once warm.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch {
    rooms: Vec<Room>,
    rg: (i32, i32, i32),
    chain_best: Vec<ChainRoom>,
    chain_cur: Vec<ChainRoom>,
    placed: Vec<(i32, i32)>,
    kinds: Vec<(u8, u8)>,
    seen: Vec<bool>,
    stack: Vec<usize>,
    /// Outer attempts of the last MultiRoom generation.
    pub multiroom_attempts: u64,
}

/// Extra rejection rules of `place_obj`.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Reject {
    None,
    /// RoomGrid's `reject_next_to`: Manhattan distance < 2 from the agent.
    NextToAgent,
    /// PutNear: Chebyshev distance <= 1 from an object placed before (`scratch.placed`).
    NearPlaced,
}

/// Removes and returns `list[k]` from the first `len` entries, keeping their order
/// (Python's `list.remove` on a sorted list).
fn take_at(list: &mut [u8; 6], len: usize, k: usize) -> u8 {
    let v = list[k];
    list.copy_within(k + 1..len, k);
    v
}

fn fail(msg: impl Into<String>) -> Error {
    Error::Env(msg.into())
}

impl MiniGridEnv {
    /// Runs the family's generator on a cleared grid (MiniGrid's `_gen_grid`).
    pub(crate) fn generate(&mut self) -> Result<()> {
        let _ = self.rng.take_bad_range();
        self.cells.fill(obj::WALL);
        for y in 0..self.cfg.height {
            let i = self.idx(0, y);
            self.cells[i..i + self.cfg.width as usize].fill(obj::EMPTY);
        }
        self.inner.fill(0);
        self.ax = -1;
        self.ay = -1;
        self.dir = 0;
        self.task.target = Target::None;
        self.task.obstacles.clear();
        let res = match self.cfg.family.clone() {
            Family::Empty { random_start, .. } => self.gen_empty(random_start),
            Family::DoorKey { .. } => self.gen_doorkey(),
            Family::KeyCorridor { room_size, rows } => self.gen_keycorridor(room_size, rows),
            Family::MultiRoom { min_rooms, max_rooms, max_room_size } => {
                self.gen_multiroom(min_rooms, max_rooms, max_room_size)
            }
            Family::FourRooms => self.gen_fourrooms(),
            Family::LockedRoom { .. } => self.gen_lockedroom(),
            Family::DynamicObstacles { n_obstacles, random_start, .. } => {
                self.gen_dynamic_obstacles(n_obstacles, random_start)
            }
            Family::Unlock => self.gen_unlock(),
            Family::UnlockPickup => self.gen_unlockpickup(false),
            Family::BlockedUnlockPickup => self.gen_unlockpickup(true),
            Family::ObstructedMaze1 { key_in_box, blocked } => self.gen_obstructed1(key_in_box, blocked),
            Family::ObstructedMazeFull { agent_room, key_in_box, blocked, quarters, v1, .. } => {
                self.gen_obstructed_full(agent_room, key_in_box, blocked, quarters, v1)
            }
            Family::DistShift { strip2_row } => self.gen_distshift(strip2_row),
            Family::LavaGap { .. } => self.gen_lavagap(),
            Family::Crossing { crossings, lava, .. } => self.gen_crossing(crossings, lava),
            Family::RedBlueDoors { size } => self.gen_redbluedoors(size),
            Family::Fetch { objs, .. } => self.gen_fetch(objs),
            Family::GoToDoor { .. } => self.gen_gotodoor(),
            Family::PutNear { objs, .. } => self.gen_putnear(objs),
            Family::Memory { random_length, .. } => self.gen_memory(random_length),
        };
        if let Some((lo, hi)) = self.rng.take_bad_range() {
            return Err(fail(format!("{}: generation drew from the empty range [{lo}, {hi})", self.cfg.id)));
        }
        res.map_err(|e| fail(format!("{}: {}", self.cfg.id, e.to_string().trim_start_matches("env: "))))?;
        if !self.in_grid(self.ax, self.ay) || !obj::can_overlap(self.cell(self.ax, self.ay)) {
            return Err(fail(format!("{}: generation left the agent on an invalid cell", self.cfg.id)));
        }
        Ok(())
    }

    // ---- grid helpers (MiniGrid's Grid methods) ----

    /// `grid.set`; writing replaces whatever was there, box contents included.
    fn set(&mut self, x: i32, y: i32, c: u8) {
        if self.in_grid(x, y) {
            let i = self.idx(x, y);
            self.cells[i] = c;
            self.inner[i] = 0;
        }
    }
    fn horz_wall(&mut self, x: i32, y: i32, len: i32, c: u8) {
        for i in 0..len {
            self.set(x + i, y, c);
        }
    }
    fn vert_wall(&mut self, x: i32, y: i32, len: i32, c: u8) {
        for j in 0..len {
            self.set(x, y + j, c);
        }
    }
    fn wall_rect(&mut self, x: i32, y: i32, w: i32, h: i32) {
        self.horz_wall(x, y, w, obj::WALL);
        self.horz_wall(x, y + h - 1, w, obj::WALL);
        self.vert_wall(x, y, h, obj::WALL);
        self.vert_wall(x + w - 1, y, h, obj::WALL);
    }
    /// The four outer walls, as `horz_wall`/`vert_wall` with default lengths draw them.
    fn outer_walls(&mut self) {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.wall_rect(0, 0, w, h);
    }

    // ---- random helpers (MiniGridEnv._rand_*) ----

    fn rand_int(&mut self, lo: i32, hi: i32) -> i32 {
        self.rng.integers(lo as i64, hi as i64) as i32
    }
    fn rand_bool(&mut self) -> bool {
        self.rng.integers(0, 2) == 0
    }
    fn rand_color(&mut self) -> u8 {
        SORTED_COLORS[self.rng.below(6)]
    }

    /// `place_obj`: rejection sampling in a rectangle, two draws (x, y) per try, up to
    /// `max_tries + 1` tries. Writes `c` (with box contents `inner`) at the chosen cell.
    fn place_obj_in(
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

    fn place_obj(&mut self, c: u8, top: (i32, i32), size: (i32, i32)) -> Result<(i32, i32)> {
        self.place_obj_in(c, 0, top, size, Reject::None, INF_TRIES)
    }

    fn whole(&self) -> ((i32, i32), (i32, i32)) {
        ((0, 0), (self.cfg.width, self.cfg.height))
    }

    /// Base `place_agent`: forgets the old position, samples a free cell, then a direction.
    fn place_agent(&mut self, top: (i32, i32), size: (i32, i32), max_tries: u64) -> Result<()> {
        self.ax = -1;
        self.ay = -1;
        let (x, y) = self.place_obj_in(obj::EMPTY, 0, top, size, Reject::None, max_tries)?;
        self.ax = x;
        self.ay = y;
        self.dir = self.rand_int(0, 4) as u8;
        Ok(())
    }

    fn place_agent_anywhere(&mut self) -> Result<()> {
        let (t, s) = self.whole();
        self.place_agent(t, s, INF_TRIES)
    }

    fn fixed_agent(&mut self, x: i32, y: i32, dir: u8) {
        self.ax = x;
        self.ay = y;
        self.dir = dir;
    }

    // ---- simple families ----

    fn gen_empty(&mut self, random_start: bool) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.outer_walls();
        self.set(w - 2, h - 2, obj::GOAL);
        if random_start {
            self.place_agent_anywhere()?
        } else {
            self.fixed_agent(1, 1, 0)
        }
        self.set_mission(format_args!("get to the green goal square"));
        Ok(())
    }

    fn gen_doorkey(&mut self) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.outer_walls();
        self.set(w - 2, h - 2, obj::GOAL);
        let split = self.rand_int(2, w - 2);
        self.vert_wall(split, 0, h, obj::WALL);
        self.place_agent((0, 0), (split, h), INF_TRIES)?;
        let door_y = self.rand_int(1, h - 2);
        self.set(split, door_y, obj::door(color::YELLOW, state::LOCKED));
        self.place_obj(obj::code(ty::KEY, color::YELLOW, 0), (0, 0), (split, h))?;
        self.set_mission(format_args!("use the key to open the door and then get to the goal"));
        Ok(())
    }

    fn gen_fourrooms(&mut self) -> Result<()> {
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

    fn gen_dynamic_obstacles(&mut self, n: i32, random_start: bool) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.outer_walls();
        self.set(w - 2, h - 2, obj::GOAL);
        if random_start {
            self.place_agent_anywhere()?
        } else {
            self.fixed_agent(1, 1, 0)
        }
        let ball = obj::code(ty::BALL, color::BLUE, 0);
        let (t, s) = self.whole();
        for _ in 0..n {
            let p = self.place_obj_in(ball, 0, t, s, Reject::None, 100)?;
            self.task.obstacles.push(p);
        }
        self.set_mission(format_args!("get to the green goal square"));
        Ok(())
    }

    fn gen_lockedroom(&mut self) -> Result<()> {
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

    fn gen_distshift(&mut self, strip2_row: i32) -> Result<()> {
        let w = self.cfg.width;
        self.outer_walls();
        self.set(w - 2, 1, obj::GOAL);
        for i in 0..w - 6 {
            self.set(3 + i, 1, obj::LAVA);
            self.set(3 + i, strip2_row, obj::LAVA);
        }
        self.fixed_agent(1, 1, 0);
        self.set_mission(format_args!("get to the green goal square"));
        Ok(())
    }

    fn gen_lavagap(&mut self) -> Result<()> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        self.outer_walls();
        self.fixed_agent(1, 1, 0);
        self.set(w - 2, h - 2, obj::GOAL);
        let gx = self.rand_int(2, w - 2);
        let gy = self.rand_int(1, h - 1);
        self.vert_wall(gx, 1, h - 2, obj::LAVA);
        self.set(gx, gy, obj::EMPTY);
        self.set_mission(format_args!("avoid the lava and get to the green goal square"));
        Ok(())
    }

    fn gen_crossing(&mut self, crossings: i32, lava: bool) -> Result<()> {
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

    fn gen_redbluedoors(&mut self, size: i32) -> Result<()> {
        self.wall_rect(0, 0, 2 * size, size);
        self.wall_rect(size / 2, 0, size, size);
        self.place_agent((size / 2, 0), (size, size), INF_TRIES)?;
        let y = self.rand_int(1, size - 1);
        self.set(size / 2, y, obj::door(color::RED, state::CLOSED));
        self.task.door_a = (size / 2, y);
        let y = self.rand_int(1, size - 1);
        self.set(size / 2 + size - 1, y, obj::door(color::BLUE, state::CLOSED));
        self.task.door_b = (size / 2 + size - 1, y);
        self.set_mission(format_args!("open the red door then the blue door"));
        Ok(())
    }

    fn gen_fetch(&mut self, n: i32) -> Result<()> {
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

    fn gen_gotodoor(&mut self) -> Result<()> {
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

    fn gen_putnear(&mut self, n: i32) -> Result<()> {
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

    fn gen_memory(&mut self, random_length: bool) -> Result<()> {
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

    // ---- MultiRoom ----

    fn gen_multiroom(&mut self, min_rooms: i32, max_rooms: i32, max_size: i32) -> Result<()> {
        let num = self.rand_int(min_rooms, max_rooms + 1) as usize;
        let mut best = std::mem::take(&mut self.scratch.chain_best);
        best.clear();
        let mut attempts = 0u64;
        let w = self.cfg.width;
        while best.len() < num {
            attempts += 1;
            if attempts > MULTIROOM_ATTEMPTS {
                let got = best.len();
                self.scratch.chain_best = best;
                return Err(fail(format!(
                    "MultiRoom generation gave up after {MULTIROOM_ATTEMPTS} attempts (at most {got} of {num} rooms fitted); use fewer or smaller rooms"
                )));
            }
            self.scratch.chain_cur.clear();
            let entry = (self.rand_int(0, w - 2), self.rand_int(0, w - 2));
            self.place_room(num, 4, max_size, 2, entry);
            if self.scratch.chain_cur.len() > best.len() {
                std::mem::swap(&mut self.scratch.chain_cur, &mut best);
            }
        }
        self.scratch.multiroom_attempts = attempts;
        let mut prev_color: Option<u8> = None;
        for (k, room) in best.iter().enumerate() {
            let ((tx, ty), (sx, sy)) = (room.top, room.size);
            for i in 0..sx {
                self.set(tx + i, ty, obj::WALL);
                self.set(tx + i, ty + sy - 1, obj::WALL);
            }
            for j in 0..sy {
                self.set(tx, ty + j, obj::WALL);
                self.set(tx + sx - 1, ty + j, obj::WALL);
            }
            if k > 0 {
                // sorted(all colors - {previous door color})
                let mut choices = [0u8; 6];
                let mut n = 0;
                for &c in &SORTED_COLORS {
                    if Some(c) != prev_color {
                        choices[n] = c;
                        n += 1;
                    }
                }
                let c = choices[self.rng.below(n)];
                self.set(room.entry.0, room.entry.1, obj::door(c, state::CLOSED));
                prev_color = Some(c);
            }
        }
        let (first, last) = (best[0], best[best.len() - 1]);
        self.scratch.chain_best = best;
        self.place_agent(first.top, first.size, INF_TRIES)?;
        self.place_obj(obj::GOAL, last.top, last.size)?;
        self.set_mission(format_args!("traverse the rooms to get to the goal"));
        Ok(())
    }

    /// MultiRoom's `_placeRoom`: appends to `scratch.chain_cur`; returns false only when this
    /// room itself does not fit.
    fn place_room(&mut self, num_left: usize, min_sz: i32, max_sz: i32, entry_wall: i32, entry: (i32, i32)) -> bool {
        let sx = self.rand_int(min_sz, max_sz + 1);
        let sy = self.rand_int(min_sz, max_sz + 1);
        let (tx, ty) = if self.scratch.chain_cur.is_empty() {
            entry
        } else {
            match entry_wall {
                0 => (entry.0 - sx + 1, self.rand_int(entry.1 - sy + 2, entry.1)),
                1 => (self.rand_int(entry.0 - sx + 2, entry.0), entry.1 - sy + 1),
                2 => (entry.0, self.rand_int(entry.1 - sy + 2, entry.1)),
                _ => (self.rand_int(entry.0 - sx + 2, entry.0), entry.1),
            }
        };
        if tx < 0 || ty < 0 || tx + sx > self.cfg.width || ty + sy >= self.cfg.height {
            return false;
        }
        let list = &self.scratch.chain_cur;
        // The room it is attached to (the last one) may share a wall; no other may overlap.
        for r in &list[..list.len().saturating_sub(1)] {
            let apart = tx + sx < r.top.0 || r.top.0 + r.size.0 <= tx || ty + sy < r.top.1 || r.top.1 + r.size.1 <= ty;
            if !apart {
                return false;
            }
        }
        self.scratch.chain_cur.push(ChainRoom { top: (tx, ty), size: (sx, sy), entry });
        if num_left == 1 {
            return true;
        }
        for _ in 0..8 {
            let mut walls = [0i32; 3];
            let mut n = 0;
            for wall in 0..4 {
                if wall != entry_wall {
                    walls[n] = wall;
                    n += 1;
                }
            }
            let exit = walls[self.rng.below(3)];
            let exit_pos = match exit {
                0 => (tx + sx - 1, ty + self.rand_int(1, sy - 1)),
                1 => (tx + self.rand_int(1, sx - 1), ty + sy - 1),
                2 => (tx, ty + self.rand_int(1, sy - 1)),
                _ => (tx + self.rand_int(1, sx - 1), ty),
            };
            if self.place_room(num_left - 1, min_sz, max_sz, (exit + 2) % 4, exit_pos) {
                break;
            }
        }
        true
    }

    // ---- RoomGrid ----

    /// RoomGrid's base `_gen_grid`: walls of every room, door positions, default agent.
    fn roomgrid(&mut self, size: i32, rows: i32, cols: i32) {
        self.scratch.rg = (size, rows, cols);
        let mut rooms = std::mem::take(&mut self.scratch.rooms);
        rooms.clear();
        for j in 0..rows {
            for i in 0..cols {
                let top = (i * (size - 1), j * (size - 1));
                rooms.push(Room { top, size: (size, size), ..Default::default() });
                self.wall_rect(top.0, top.1, size, size);
            }
        }
        for j in 0..rows {
            for i in 0..cols {
                let k = (j * cols + i) as usize;
                let top = rooms[k].top;
                let (xl, yl, xm, ym) = (top.0 + 1, top.1 + 1, top.0 + size - 1, top.1 + size - 1);
                if i < cols - 1 {
                    rooms[k].neighbor[0] = Some(k + 1);
                    rooms[k].door_pos[0] = (xm, self.rand_int(yl, ym));
                }
                if j < rows - 1 {
                    rooms[k].neighbor[1] = Some(k + cols as usize);
                    rooms[k].door_pos[1] = (self.rand_int(xl, xm), ym);
                }
                if i > 0 {
                    rooms[k].neighbor[2] = Some(k - 1);
                    rooms[k].door_pos[2] = rooms[k - 1].door_pos[0];
                }
                if j > 0 {
                    rooms[k].neighbor[3] = Some(k - cols as usize);
                    rooms[k].door_pos[3] = rooms[k - cols as usize].door_pos[1];
                }
            }
        }
        self.scratch.rooms = rooms;
        self.fixed_agent((cols / 2) * (size - 1) + size / 2, (rows / 2) * (size - 1) + size / 2, 0);
    }

    fn room_index(&self, i: i32, j: i32) -> Result<usize> {
        let (_, rows, cols) = self.scratch.rg;
        if i < 0 || j < 0 || i >= cols || j >= rows {
            return Err(fail(format!("room ({i}, {j}) outside the {cols} x {rows} room grid")));
        }
        Ok((j * cols + i) as usize)
    }

    /// RoomGrid's `add_door`; draws (slot, color, locked) only for arguments not given.
    /// Returns the door's color and position.
    fn add_door(
        &mut self,
        i: i32,
        j: i32,
        slot: Option<usize>,
        col: Option<u8>,
        locked: Option<bool>,
    ) -> Result<(u8, (i32, i32))> {
        let k = self.room_index(i, j)?;
        let slot = match slot {
            Some(s) => s,
            None => {
                let mut found = None;
                for _ in 0..REDRAW_CAP {
                    let s = self.rng.below(4);
                    let r = &self.scratch.rooms[k];
                    if r.neighbor[s].is_some() && !r.doors[s] {
                        found = Some(s);
                        break;
                    }
                }
                found.ok_or_else(|| fail("add_door: no free door slot"))?
            }
        };
        let col = match col {
            Some(c) => c,
            None => self.rand_color(),
        };
        let locked = match locked {
            Some(l) => l,
            None => self.rand_bool(),
        };
        let room = self.scratch.rooms[k];
        let Some(nb) = room.neighbor[slot] else {
            return Err(fail("add_door: no neighbour on that side"));
        };
        if room.doors[slot] {
            return Err(fail("add_door: door already exists"));
        }
        let pos = room.door_pos[slot];
        self.scratch.rooms[k].locked = locked;
        self.set(pos.0, pos.1, obj::door(col, if locked { state::LOCKED } else { state::CLOSED }));
        self.scratch.rooms[k].doors[slot] = true;
        self.scratch.rooms[nb].doors[(slot + 2) % 4] = true;
        Ok((col, pos))
    }

    /// RoomGrid's `remove_wall`: clears the wall line between two rooms (not its ends).
    fn remove_wall(&mut self, i: i32, j: i32, slot: usize) -> Result<()> {
        let k = self.room_index(i, j)?;
        let room = self.scratch.rooms[k];
        let Some(nb) = room.neighbor[slot] else {
            return Err(fail("remove_wall: invalid wall"));
        };
        let ((tx, ty), (w, h)) = (room.top, room.size);
        match slot {
            0 => (1..h - 1).for_each(|d| self.set(tx + w - 1, ty + d, obj::EMPTY)),
            1 => (1..w - 1).for_each(|d| self.set(tx + d, ty + h - 1, obj::EMPTY)),
            2 => (1..h - 1).for_each(|d| self.set(tx, ty + d, obj::EMPTY)),
            _ => (1..w - 1).for_each(|d| self.set(tx + d, ty, obj::EMPTY)),
        }
        self.scratch.rooms[k].doors[slot] = true;
        self.scratch.rooms[nb].doors[(slot + 2) % 4] = true;
        Ok(())
    }

    /// RoomGrid's `place_in_room`: anywhere in the room's rectangle, not next to the agent.
    fn place_in_room(&mut self, i: i32, j: i32, c: u8, inner: u8) -> Result<(i32, i32)> {
        let k = self.room_index(i, j)?;
        let r = self.scratch.rooms[k];
        self.place_obj_in(c, inner, r.top, r.size, Reject::NextToAgent, 1000)
    }

    /// RoomGrid's `add_object` (kind, then color, drawn only when not given).
    fn add_object(&mut self, i: i32, j: i32, kind: Option<u8>, col: Option<u8>) -> Result<(u8, (i32, i32))> {
        let kind = match kind {
            Some(k) => k,
            None => [ty::KEY, ty::BALL, ty::BOX][self.rng.below(3)],
        };
        let col = match col {
            Some(c) => c,
            None => self.rand_color(),
        };
        let c = obj::code(kind, col, 0);
        Ok((c, self.place_in_room(i, j, c, 0)?))
    }

    /// RoomGrid's `place_agent`: a room (drawn if not given), then base placements until the
    /// cell in front is empty or a wall.
    fn place_agent_in_room(&mut self, i: Option<i32>, j: Option<i32>) -> Result<()> {
        let (_, rows, cols) = self.scratch.rg;
        let i = match i {
            Some(i) => i,
            None => self.rand_int(0, cols),
        };
        let j = match j {
            Some(j) => j,
            None => self.rand_int(0, rows),
        };
        let r = self.scratch.rooms[self.room_index(i, j)?];
        for _ in 0..REDRAW_CAP {
            self.place_agent(r.top, r.size, 1000)?;
            let (fx, fy) = self.front();
            let f = self.cell(fx, fy);
            if f == obj::EMPTY || obj::type_of(f) == ty::WALL {
                return Ok(());
            }
        }
        Err(fail("place_agent: no start cell facing an empty cell or a wall"))
    }

    /// RoomGrid's `connect_all`: adds unlocked doors until every room is reachable from the
    /// agent's room (doors, locked doors and removed walls all connect).
    fn connect_all(&mut self) -> Result<()> {
        let (size, rows, cols) = self.scratch.rg;
        let n = (rows * cols) as usize;
        let start = self.room_index(self.ax / (size - 1), self.ay / (size - 1))?;
        let mut seen = std::mem::take(&mut self.scratch.seen);
        let mut stack = std::mem::take(&mut self.scratch.stack);
        seen.resize(n, false);
        let res = self.connect_loop(start, &mut seen, &mut stack);
        self.scratch.seen = seen;
        self.scratch.stack = stack;
        res
    }

    fn connect_loop(&mut self, start: usize, seen: &mut [bool], stack: &mut Vec<usize>) -> Result<()> {
        let (_, rows, cols) = self.scratch.rg;
        let n = seen.len();
        let mut itrs = 0;
        loop {
            if itrs > 5000 {
                return Err(fail("connect_all failed"));
            }
            itrs += 1;
            seen.iter_mut().for_each(|s| *s = false);
            stack.clear();
            stack.push(start);
            let mut count = 0;
            while let Some(k) = stack.pop() {
                if seen[k] {
                    continue;
                }
                seen[k] = true;
                count += 1;
                let r = &self.scratch.rooms[k];
                for s in 0..4 {
                    if r.doors[s]
                        && let Some(nb) = r.neighbor[s]
                    {
                        stack.push(nb);
                    }
                }
            }
            if count == n {
                return Ok(());
            }
            let i = self.rand_int(0, cols);
            let j = self.rand_int(0, rows);
            let s = self.rng.below(4);
            let k = (j * cols + i) as usize;
            let r = self.scratch.rooms[k];
            let Some(nb) = r.neighbor[s] else { continue };
            if r.doors[s] || r.locked || self.scratch.rooms[nb].locked {
                continue;
            }
            let c = SORTED_COLORS[self.rng.below(6)];
            self.add_door(i, j, Some(s), Some(c), Some(false))?;
        }
    }

    fn gen_keycorridor(&mut self, size: i32, rows: i32) -> Result<()> {
        self.roomgrid(size, rows, 3);
        for j in 1..rows {
            self.remove_wall(1, j, 3)?;
        }
        let room = self.rand_int(0, rows);
        let (door_color, _) = self.add_door(2, room, Some(2), None, Some(true))?;
        let (target, pos) = self.add_object(2, room, Some(ty::BALL), None)?;
        self.task.target = Target::At(pos.0, pos.1);
        let key_row = self.rand_int(0, rows);
        self.add_object(0, key_row, Some(ty::KEY), Some(door_color))?;
        self.place_agent_in_room(Some(1), Some(rows / 2))?;
        self.connect_all()?;
        self.set_mission(format_args!("pick up the {} ball", obj::COLOR_NAMES[obj::color_of(target) as usize]));
        Ok(())
    }

    fn gen_unlock(&mut self) -> Result<()> {
        self.roomgrid(6, 1, 2);
        let (c, pos) = self.add_door(0, 0, Some(0), None, Some(true))?;
        self.add_object(0, 0, Some(ty::KEY), Some(c))?;
        self.place_agent_in_room(Some(0), Some(0))?;
        self.task.door_a = pos;
        self.set_mission(format_args!("open the door"));
        Ok(())
    }

    fn gen_unlockpickup(&mut self, blocked: bool) -> Result<()> {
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

    /// ObstructedMazeEnv's base: RoomGrid plus a random order of all six colors.
    fn obstructed_base(&mut self, rows: i32, cols: i32) -> [u8; 6] {
        self.roomgrid(6, rows, cols);
        let mut lst = SORTED_COLORS;
        let mut out = [0u8; 6];
        for (k, o) in out.iter_mut().enumerate() {
            *o = take_at(&mut lst, 6 - k, self.rng.below(6 - k));
        }
        self.set_mission(format_args!("pick up the blue ball"));
        out
    }

    /// ObstructedMaze's `add_door`: a door, a green ball blocking it from the room side, and
    /// for a locked door its key (in a grey box when `key_in_box`) somewhere in the room.
    fn om_add_door(
        &mut self,
        i: i32,
        j: i32,
        slot: usize,
        col: u8,
        locked: bool,
        key_in_box: bool,
        blocked: bool,
    ) -> Result<()> {
        let (_, pos) = self.add_door(i, j, Some(slot), Some(col), Some(locked))?;
        if blocked {
            self.om_block(pos, slot);
        }
        if locked {
            self.om_add_key(i, j, col, key_in_box)?;
        }
        Ok(())
    }

    fn om_block(&mut self, pos: (i32, i32), slot: usize) {
        let (dx, dy) = DIR_TO_VEC[slot];
        self.set(pos.0 - dx, pos.1 - dy, obj::code(ty::BALL, color::GREEN, 0));
    }

    fn om_add_key(&mut self, i: i32, j: i32, col: u8, key_in_box: bool) -> Result<()> {
        let key = obj::code(ty::KEY, col, 0);
        if key_in_box {
            self.place_in_room(i, j, obj::code(ty::BOX, color::GREY, 0), key)?;
        } else {
            self.place_in_room(i, j, key, 0)?;
        }
        Ok(())
    }

    fn gen_obstructed1(&mut self, key_in_box: bool, blocked: bool) -> Result<()> {
        let colors = self.obstructed_base(1, 2);
        self.om_add_door(0, 0, 0, colors[0], true, key_in_box, blocked)?;
        let (_, pos) = self.add_object(1, 0, Some(ty::BALL), Some(color::BLUE))?;
        self.task.target = Target::At(pos.0, pos.1);
        self.place_agent_in_room(Some(0), Some(0))
    }

    fn gen_obstructed_full(
        &mut self,
        agent_room: (i32, i32),
        key_in_box: bool,
        blocked: bool,
        quarters: i32,
        v1: bool,
    ) -> Result<()> {
        let colors = self.obstructed_base(3, 3);
        let sides = [(2, 1), (1, 2), (0, 1), (1, 0)];
        for (i, &(si, sj)) in sides.iter().enumerate().take(quarters as usize) {
            self.om_add_door(1, 1, i, colors[i], false, false, false)?;
            let slots = [(i + 3) % 4, (i + 1) % 4];
            let cols = [colors[(i + 5) % 6], colors[(i + 1) % 6]];
            if v1 {
                // v1: both locked doors (and blocking balls) first, then both keys.
                for (&s, &c) in slots.iter().zip(&cols) {
                    let (_, pos) = self.add_door(si, sj, Some(s), Some(c), Some(true))?;
                    if blocked {
                        self.om_block(pos, s);
                    }
                }
                for &c in &cols {
                    self.om_add_key(si, sj, c, key_in_box)?;
                }
            } else {
                for (&s, &c) in slots.iter().zip(&cols) {
                    self.om_add_door(si, sj, s, c, true, key_in_box, blocked)?;
                }
            }
        }
        let corners = [(2, 0), (2, 2), (0, 2), (0, 0)];
        let (ci, cj) = corners[self.rng.below(quarters as usize)];
        let (_, pos) = self.add_object(ci, cj, Some(ty::BALL), Some(color::BLUE))?;
        self.task.target = Target::At(pos.0, pos.1);
        self.place_agent_in_room(Some(agent_room.0), Some(agent_room.1))
    }
}
