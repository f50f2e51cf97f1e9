//! The single MiniGrid environment: state, step rules and observations.

use std::fmt::Write as _;

use hire_core::{Error, Result};

use super::config::{EnvConfig, Family};
use super::object::{self as obj, ty};
use crate::rng::NpRng;

/// Border of walls around the stored grid: the 7 x 7 view reaches at most 6 cells from the
/// agent, so with this padding the view never needs a bounds check (out-of-grid cells read as
/// walls, exactly as MiniGrid's `Grid.slice` fills them).
pub(crate) const PAD: i32 = 6;
/// Side of the agent's view.
pub const VIEW: usize = 7;
/// Length of one partial observation (`7 * 7 * 3`).
pub const VIEW_LEN: usize = VIEW * VIEW * 3;

/// Action ids.
pub mod action {
    pub const LEFT: u32 = 0;
    pub const RIGHT: u32 = 1;
    pub const FORWARD: u32 = 2;
    pub const PICKUP: u32 = 3;
    pub const DROP: u32 = 4;
    pub const TOGGLE: u32 = 5;
    pub const DONE: u32 = 6;
}

/// Unit vectors of the four directions (0 right, 1 down, 2 left, 3 up).
pub const DIR_TO_VEC: [(i32, i32); 4] = [(1, 0), (0, 1), (-1, 0), (0, -1)];

/// Outcome of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// Where the task's target object is (MiniGrid compares it by identity).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) enum Target {
    #[default]
    None,
    At(i32, i32),
    Carried,
}

/// Per-episode bookkeeping the step rules of some families need.
#[derive(Debug, Clone, Default)]
pub(crate) struct Task {
    pub target: Target,
    /// Unlock's door; RedBlueDoors' red door.
    pub door_a: (i32, i32),
    /// RedBlueDoors' blue door.
    pub door_b: (i32, i32),
    /// GoToDoor's door, PutNear's target object, Memory's success cell.
    pub pos_a: (i32, i32),
    /// Memory's failure cell; PutNear's moved object.
    pub pos_b: (i32, i32),
    /// Fetch's target / PutNear's object to move: (type, color).
    pub want: (u8, u8),
    /// Dynamic-Obstacles' balls, in move order.
    pub obstacles: Vec<(i32, i32)>,
}

/// What the family rules before the base step record for the rules after it.
#[derive(Debug, Clone, Copy, Default)]
struct PreStep {
    /// RedBlueDoors: the red door was open before the step.
    red_before: bool,
    /// RedBlueDoors: the blue door was open before the step.
    blue_before: bool,
    /// PutNear: the agent carried something before the step.
    carrying_before: bool,
    /// Dynamic-Obstacles: the front cell held an object other than the goal (walls included)
    /// before the obstacles moved.
    not_clear: bool,
}

/// One MiniGrid environment (a port of `MiniGridEnv` and its subclasses).
#[derive(Debug, Clone)]
pub struct MiniGridEnv {
    pub(crate) cfg: EnvConfig,
    pub(crate) stride: usize,
    /// Padded grid of cell codes (see [`obj`]).
    pub(crate) cells: Vec<u8>,
    /// Box contents, same indexing as `cells` (0 = nothing).
    pub(crate) inner: Vec<u8>,
    pub(crate) ax: i32,
    pub(crate) ay: i32,
    pub(crate) dir: u8,
    pub(crate) carrying: u8,
    pub(crate) carrying_inner: u8,
    pub(crate) step_count: u32,
    pub(crate) rng: NpRng,
    pub(crate) mission: String,
    pub(crate) task: Task,
    pub(crate) fully_observable: bool,
    obs: Vec<u8>,
    /// Layout-mode replay of Dynamic-Obstacles: the recorded obstacle positions for the next
    /// step replace the random moves.
    pub(crate) forced_obstacles: Option<Vec<(i32, i32)>>,
    pub(crate) scratch: super::scratch::Scratch,
}

impl MiniGridEnv {
    /// Builds the env for an id (`MiniGrid-DoorKey-8x8-v0`, `DoorKey-8x8`, any case) and checks
    /// that a layout can be generated (seed 0), so impossible sizes fail here, not later.
    pub fn new(id: &str) -> Result<Self> {
        Self::from_config(super::config::parse(id)?)
    }

    /// Builds the env from a configuration (see [`new`](Self::new)).
    pub fn from_config(cfg: EnvConfig) -> Result<Self> {
        let mut env = Self::blank(cfg);
        env.reset(Some(0))?;
        Ok(env)
    }

    /// An env with an empty grid and no layout yet.
    pub(crate) fn blank(cfg: EnvConfig) -> Self {
        let stride = (cfg.width + 2 * PAD) as usize;
        let n = stride * (cfg.height + 2 * PAD) as usize;
        MiniGridEnv {
            stride,
            cells: vec![obj::WALL; n],
            inner: vec![0; n],
            ax: 1,
            ay: 1,
            dir: 0,
            carrying: obj::EMPTY,
            carrying_inner: obj::EMPTY,
            step_count: 0,
            rng: NpRng::new(0),
            mission: String::new(),
            task: Task::default(),
            fully_observable: false,
            obs: vec![0; VIEW_LEN],
            forced_obstacles: None,
            scratch: Default::default(),
            cfg,
        }
    }

    /// Switch between the 7 x 7 view and the full-grid encoding (MiniGrid's `FullyObsWrapper`).
    pub fn set_fully_observable(&mut self, on: bool) {
        self.fully_observable = on;
        self.obs = vec![0; self.obs_len()];
        self.refresh_obs();
    }

    /// The configuration (id, sizes, step limit).
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }
    pub fn width(&self) -> usize {
        self.cfg.width as usize
    }
    pub fn height(&self) -> usize {
        self.cfg.height as usize
    }
    pub fn max_steps(&self) -> u32 {
        self.cfg.max_steps
    }
    pub fn n_actions(&self) -> u32 {
        self.cfg.n_actions
    }
    pub fn step_count(&self) -> u32 {
        self.step_count
    }
    /// Agent position `(x, y)`.
    pub fn agent_pos(&self) -> (i32, i32) {
        (self.ax, self.ay)
    }
    /// Agent direction (0 right, 1 down, 2 left, 3 up); also the observation's `direction`.
    pub fn agent_dir(&self) -> u8 {
        self.dir
    }
    /// Encoding of the carried object, if any.
    pub fn carrying(&self) -> Option<[u8; 3]> {
        (self.carrying != obj::EMPTY).then(|| obj::ENC[self.carrying as usize])
    }
    pub fn mission(&self) -> &str {
        &self.mission
    }
    /// Length of one observation (147 for the view, `w * h * 3` when fully observable).
    pub fn obs_len(&self) -> usize {
        if self.fully_observable { self.width() * self.height() * 3 } else { VIEW_LEN }
    }
    /// The current observation: `image[vx][vy][c]` flattened (numpy's memory order of
    /// `obs["image"]`), or the full grid `[x][y][c]` when fully observable.
    pub fn obs(&self) -> &[u8] {
        &self.obs
    }
    /// MultiRoom: outer placement attempts the last generation needed (0 for other families).
    pub fn multiroom_attempts(&self) -> u64 {
        self.scratch.multiroom_attempts
    }
    /// The generator (for conformance checks).
    pub fn rng_mut(&mut self) -> &mut NpRng {
        &mut self.rng
    }

    #[inline]
    pub(crate) fn idx(&self, x: i32, y: i32) -> usize {
        (y + PAD) as usize * self.stride + (x + PAD) as usize
    }
    #[inline]
    pub(crate) fn in_grid(&self, x: i32, y: i32) -> bool {
        x >= 0 && y >= 0 && x < self.cfg.width && y < self.cfg.height
    }
    /// Cell code at `(x, y)`; outside the grid reads as a wall.
    #[inline]
    pub fn cell(&self, x: i32, y: i32) -> u8 {
        if self.in_grid(x, y) { self.cells[self.idx(x, y)] } else { obj::WALL }
    }
    /// `(type, color, state)` of a cell.
    pub fn cell_encoding(&self, x: i32, y: i32) -> [u8; 3] {
        obj::ENC[self.cell(x, y) as usize]
    }
    /// Box contents at `(x, y)` (0 = nothing).
    pub(crate) fn inner_at(&self, x: i32, y: i32) -> u8 {
        if self.in_grid(x, y) { self.inner[self.idx(x, y)] } else { 0 }
    }
    /// The full grid encoding `[x][y][c]` (MiniGrid's `grid.encode()`), without the agent.
    pub fn grid_encoding(&self) -> Vec<u8> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        let mut out = Vec::with_capacity((w * h * 3) as usize);
        for x in 0..w {
            for y in 0..h {
                out.extend_from_slice(&obj::ENC[self.cells[self.idx(x, y)] as usize]);
            }
        }
        out
    }

    /// A 64-bit key of the whole state: every cell and box content of the grid, the agent's cell
    /// and direction, and what it carries (the step count left out). What MiniGrid's fully
    /// observed grid shows, plus the carried object; equal states give equal keys, and two
    /// different states of one episode share one with probability about `n^2 / 2^65`.
    pub fn state_key(&self) -> u64 {
        // 8-byte words, each mixed in by xor, an odd multiply and a rotation (a bijection of the
        // running hash, so the rotation carries high bits back down), then a final avalanche.
        const K: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut mix = |w: u64| h = (h ^ w).wrapping_mul(K).rotate_left(31);
        mix(u64::from(self.ax as u32) | u64::from(self.ay as u32) << 32);
        mix(u64::from(self.dir) | u64::from(self.carrying) << 8 | u64::from(self.carrying_inner) << 16);
        for grid in [&self.cells, &self.inner] {
            let words = grid.chunks_exact(8);
            let rest = words.remainder();
            for w in words {
                mix(u64::from_le_bytes(w.try_into().unwrap_or([0; 8])));
            }
            let mut last = [0u8; 8];
            last[..rest.len()].copy_from_slice(rest);
            mix(u64::from_le_bytes(last) ^ (rest.len() as u64) << 56);
        }
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^ (h >> 33)
    }

    /// Success reward: `1 - 0.9 * (step_count / max_steps)` in f64, in that order.
    #[inline]
    fn success_reward(&self) -> f64 {
        1.0 - 0.9 * (self.step_count as f64 / self.cfg.max_steps as f64)
    }

    /// `reset(seed)`: a seed rebuilds the generator, `None` continues its stream (gymnasium's
    /// unseeded reset). Generates a new layout and the first observation.
    ///
    /// An env from [`new`](Self::new) has already been reset with seed 0, so an unseeded first
    /// reset continues that stream (gymnasium would seed from OS entropy instead).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        if let Some(s) = seed {
            let logging = self.rng.take_log_state();
            self.rng = NpRng::new(s);
            self.rng.restore_log_state(logging);
        }
        self.generate()?;
        self.carrying = obj::EMPTY;
        self.carrying_inner = obj::EMPTY;
        self.step_count = 0;
        self.refresh_obs();
        Ok(())
    }

    /// One step with the observation refreshed (see [`obs`](Self::obs)).
    pub fn step(&mut self, action: u32) -> Result<StepResult> {
        let r = self.step_core(action)?;
        self.refresh_obs();
        Ok(r)
    }

    pub(crate) fn refresh_obs(&mut self) {
        let mut obs = std::mem::take(&mut self.obs);
        if obs.len() != self.obs_len() {
            obs = vec![0; self.obs_len()];
        }
        self.write_obs(&mut obs);
        self.obs = obs;
    }

    /// Writes the current observation into `out` (`out.len() == obs_len()`).
    #[inline]
    pub fn write_obs(&self, out: &mut [u8]) {
        if self.fully_observable { self.write_full(out) } else { self.write_view(out) }
    }

    /// Advances the state by one action without building the observation.
    pub fn step_core(&mut self, action: u32) -> Result<StepResult> {
        let (a, pre) = self.rules_before_step(action);
        if a > action::DONE {
            return Err(Error::Env(format!(
                "invalid action {action} for {} (valid: 0..{})",
                self.cfg.id, self.cfg.n_actions
            )));
        }
        let (mut r, front) = self.base_step(a);
        self.rules_after_step(a, pre, front, &mut r);
        Ok(r)
    }

    /// Family rules that act before the base step: the action actually taken and what the
    /// rules after it need to know.
    fn rules_before_step(&mut self, action: u32) -> (u32, PreStep) {
        let mut a = action;
        let mut pre = PreStep::default();
        match self.cfg.family {
            Family::DynamicObstacles { .. } => {
                if a >= self.cfg.n_actions {
                    a = action::LEFT;
                }
                let (fx, fy) = self.front();
                let c = self.cell(fx, fy);
                // Decided before the obstacles move: any object but the goal (walls included).
                pre.not_clear = c != obj::EMPTY && obj::type_of(c) != ty::GOAL;
                self.move_obstacles();
            }
            Family::Memory { .. } if a == action::PICKUP => a = action::TOGGLE,
            Family::RedBlueDoors { .. } => {
                pre.red_before = self.door_open(self.task.door_a);
                pre.blue_before = self.door_open(self.task.door_b);
            }
            Family::PutNear { .. } => pre.carrying_before = self.carrying != obj::EMPTY,
            _ => {}
        }
        (a, pre)
    }

    /// Base step (MiniGridEnv.step): returns the result and the cell in front before the move.
    fn base_step(&mut self, a: u32) -> (StepResult, (i32, i32)) {
        self.step_count += 1;
        let mut reward = 0.0;
        let mut terminated = false;
        let (fx, fy) = self.front();
        let fi = self.idx(fx, fy);
        let c = self.cells[fi];
        match a {
            action::LEFT => self.dir = (self.dir + 3) % 4,
            action::RIGHT => self.dir = (self.dir + 1) % 4,
            action::FORWARD => {
                if obj::can_overlap(c) {
                    self.ax = fx;
                    self.ay = fy;
                }
                match obj::type_of(c) {
                    ty::GOAL => {
                        terminated = true;
                        reward = self.success_reward();
                    }
                    ty::LAVA => terminated = true,
                    _ => {}
                }
            }
            // Pickup needs empty hands; the box keeps its contents.
            action::PICKUP if obj::can_pickup(c) && self.carrying == obj::EMPTY => {
                self.carrying = c;
                self.carrying_inner = self.inner[fi];
                self.inner[fi] = 0;
                self.cells[fi] = obj::EMPTY;
                if self.task.target == Target::At(fx, fy) {
                    self.task.target = Target::Carried;
                }
            }
            // Drop needs a completely empty front cell.
            action::DROP if c == obj::EMPTY && self.carrying != obj::EMPTY => {
                self.cells[fi] = self.carrying;
                self.inner[fi] = self.carrying_inner;
                self.carrying = obj::EMPTY;
                self.carrying_inner = obj::EMPTY;
                if self.task.target == Target::Carried {
                    self.task.target = Target::At(fx, fy);
                }
            }
            action::TOGGLE => self.toggle(fi, c, (fx, fy)),
            _ => {}
        }
        let truncated = self.step_count >= self.cfg.max_steps;
        (StepResult { reward, terminated, truncated }, (fx, fy))
    }

    /// The toggle action on the front cell `c` at index `fi`.
    fn toggle(&mut self, fi: usize, c: u8, (fx, fy): (i32, i32)) {
        match obj::type_of(c) {
            ty::DOOR => {
                let col = obj::color_of(c);
                self.cells[fi] = match obj::state_of(c) {
                    obj::state::LOCKED => {
                        // Only a key of the same color unlocks, and it opens at once.
                        if self.carrying == obj::code(ty::KEY, col, 0) { obj::door(col, obj::state::OPEN) } else { c }
                    }
                    obj::state::OPEN => obj::door(col, obj::state::CLOSED),
                    _ => obj::door(col, obj::state::OPEN),
                };
            }
            ty::BOX => {
                // The box is replaced by its contents (nothing for an empty box).
                self.cells[fi] = self.inner[fi];
                self.inner[fi] = 0;
                if self.task.target == Target::At(fx, fy) {
                    self.task.target = Target::None;
                }
            }
            _ => {}
        }
    }

    /// Family rules after the base step (rewards and terminations of the subclasses' `step`).
    fn rules_after_step(&self, a: u32, pre: PreStep, (fx, fy): (i32, i32), r: &mut StepResult) {
        match self.cfg.family {
            Family::KeyCorridor { .. }
            | Family::UnlockPickup
            | Family::BlockedUnlockPickup
            | Family::ObstructedMaze1 { .. }
            | Family::ObstructedMazeFull { .. }
                if a == action::PICKUP && self.task.target == Target::Carried =>
            {
                r.reward = self.success_reward();
                r.terminated = true;
            }
            Family::Unlock if a == action::TOGGLE && self.door_open(self.task.door_a) => {
                r.reward = self.success_reward();
                r.terminated = true;
            }
            Family::RedBlueDoors { .. } => {
                if self.door_open(self.task.door_b) {
                    r.reward = if pre.red_before { self.success_reward() } else { 0.0 };
                    r.terminated = true;
                } else if self.door_open(self.task.door_a) && pre.blue_before {
                    r.reward = 0.0;
                    r.terminated = true;
                }
            }
            Family::Fetch { .. } if self.carrying != obj::EMPTY => {
                let ok = (obj::type_of(self.carrying), obj::color_of(self.carrying)) == self.task.want;
                r.reward = if ok { self.success_reward() } else { 0.0 };
                r.terminated = true;
            }
            Family::GoToDoor { .. } => {
                if a == action::TOGGLE {
                    r.terminated = true;
                }
                if a == action::DONE {
                    let (tx, ty) = self.task.pos_a;
                    if (self.ax == tx && (self.ay - ty).abs() == 1) || (self.ay == ty && (self.ax - tx).abs() == 1) {
                        r.reward = self.success_reward();
                    }
                    r.terminated = true;
                }
            }
            Family::PutNear { .. } => {
                if a == action::PICKUP
                    && self.carrying != obj::EMPTY
                    && (obj::type_of(self.carrying), obj::color_of(self.carrying)) != self.task.want
                {
                    r.terminated = true;
                }
                if a == action::DROP && pre.carrying_before {
                    // The drop worked iff the hands are now empty (the object is in front).
                    let (tx, ty) = self.task.pos_a;
                    if self.carrying == obj::EMPTY && (fx - tx).abs() <= 1 && (fy - ty).abs() <= 1 {
                        r.reward = self.success_reward();
                    }
                    r.terminated = true;
                }
            }
            Family::Memory { .. } => {
                if (self.ax, self.ay) == self.task.pos_a {
                    r.reward = self.success_reward();
                    r.terminated = true;
                }
                if (self.ax, self.ay) == self.task.pos_b {
                    r.reward = 0.0;
                    r.terminated = true;
                }
            }
            // -1 for walking into anything but the goal, even if the ball has moved away.
            Family::DynamicObstacles { .. } if a == action::FORWARD && pre.not_clear => {
                r.reward = -1.0;
                r.terminated = true;
            }
            _ => {}
        }
    }

    #[inline]
    pub(crate) fn front(&self) -> (i32, i32) {
        let (dx, dy) = DIR_TO_VEC[self.dir as usize & 3];
        (self.ax + dx, self.ay + dy)
    }

    fn door_open(&self, p: (i32, i32)) -> bool {
        let c = self.cell(p.0, p.1);
        obj::type_of(c) == ty::DOOR && obj::state_of(c) == obj::state::OPEN
    }

    /// Dynamic-Obstacles: every ball tries up to 101 random cells of its 3 x 3 neighbourhood
    /// (x then y per try), in list order; a ball that finds none stays.
    fn move_obstacles(&mut self) {
        let ball = obj::code(ty::BALL, obj::color::BLUE, 0);
        if let Some(forced) = self.forced_obstacles.take() {
            for (i, &new) in forced.iter().enumerate() {
                let Some(&old) = self.task.obstacles.get(i) else { break };
                if new != old && self.in_grid(new.0, new.1) {
                    let ni = self.idx(new.0, new.1);
                    let oi = self.idx(old.0, old.1);
                    self.cells[ni] = ball;
                    self.cells[oi] = obj::EMPTY;
                    self.task.obstacles[i] = new;
                }
            }
            return;
        }
        let (w, h) = (self.cfg.width as i64, self.cfg.height as i64);
        for i in 0..self.task.obstacles.len() {
            let (ox, oy) = self.task.obstacles[i];
            let (tx, ty) = ((ox as i64 - 1).max(0), (oy as i64 - 1).max(0));
            let (xh, yh) = ((tx + 3).min(w), (ty + 3).min(h));
            for _ in 0..=100 {
                let x = self.rng.integers(tx, xh) as i32;
                let y = self.rng.integers(ty, yh) as i32;
                if self.cell(x, y) != obj::EMPTY || (x, y) == (self.ax, self.ay) {
                    continue;
                }
                let ni = self.idx(x, y);
                let oi = self.idx(ox, oy);
                self.cells[ni] = ball;
                self.cells[oi] = obj::EMPTY;
                self.task.obstacles[i] = (x, y);
                break;
            }
        }
    }

    /// The 7 x 7 x 3 view, `out[(vx * 7 + vy) * 3 + c]`.
    ///
    /// View cell `(vx, vy)` shows world cell `agent + F * (6 - vy) + R * (vx - 3)` (F forward,
    /// R = (-F.y, F.x) to the agent's right); this equals MiniGrid's slice-and-rotate.
    pub fn write_view(&self, out: &mut [u8]) {
        let (v, vis) = self.view_cells();
        for vx in 0..VIEW {
            for vy in 0..VIEW {
                let o = (vx * VIEW + vy) * 3;
                let e = if vis[vx][vy] { obj::ENC[v[vx][vy] as usize] } else { [0, 0, 0] };
                out[o..o + 3].copy_from_slice(&e);
            }
        }
    }

    /// The view's cell codes `[vx][vy]` (agent cell = carried object) and its visibility mask.
    #[inline]
    pub(crate) fn view_cells(&self) -> ([[u8; VIEW]; VIEW], [[bool; VIEW]; VIEW]) {
        let (fx, fy) = DIR_TO_VEC[self.dir as usize & 3];
        let s = self.stride as isize;
        let df = fx as isize + fy as isize * s;
        let dr = -fy as isize + fx as isize * s;
        let base = self.idx(self.ax, self.ay) as isize;
        let mut v = [[0u8; VIEW]; VIEW];
        for (vx, col) in v.iter_mut().enumerate() {
            let row0 = base + (vx as isize - 3) * dr + 6 * df;
            for (vy, cell) in col.iter_mut().enumerate() {
                *cell = self.cells[(row0 - vy as isize * df) as usize];
            }
        }
        let vis = if self.cfg.see_through_walls { [[true; VIEW]; VIEW] } else { process_vis(&v) };
        // The agent's own cell shows what it carries, never what it stands on.
        v[3][6] = self.carrying;
        (v, vis)
    }

    /// Full-grid encoding `[x][y][c]` with the agent cell written as `(10, 0, dir)`.
    pub fn write_full(&self, out: &mut [u8]) {
        let (w, h) = (self.cfg.width, self.cfg.height);
        let mut o = 0;
        for x in 0..w {
            let mut i = self.idx(x, 0);
            for _ in 0..h {
                out[o..o + 3].copy_from_slice(&obj::ENC[self.cells[i] as usize]);
                o += 3;
                i += self.stride;
            }
        }
        let a = ((self.ax * h + self.ay) * 3) as usize;
        if a + 3 <= out.len() {
            out[a..a + 3].copy_from_slice(&[ty::AGENT, 0, self.dir]);
        }
    }

    /// Mission text rebuilt in place (no allocation once the buffer has grown).
    pub(crate) fn set_mission(&mut self, args: std::fmt::Arguments<'_>) {
        self.mission.clear();
        let _ = self.mission.write_fmt(args);
    }
}

/// MiniGrid's `Grid.process_vis` on the rotated view (agent at (3, 6) looking to vy = 0): rows
/// from the agent outwards, a left-to-right then a right-to-left pass, each spreading sight
/// from visible see-through cells to the side and diagonally away from the agent.
#[inline]
fn process_vis(v: &[[u8; VIEW]; VIEW]) -> [[bool; VIEW]; VIEW] {
    let mut m = [[false; VIEW]; VIEW];
    m[3][6] = true;
    for j in (0..VIEW).rev() {
        for i in 0..VIEW - 1 {
            if !m[i][j] || !obj::see_through(v[i][j]) {
                continue;
            }
            m[i + 1][j] = true;
            if j > 0 {
                m[i + 1][j - 1] = true;
                m[i][j - 1] = true;
            }
        }
        for i in (1..VIEW).rev() {
            if !m[i][j] || !obj::see_through(v[i][j]) {
                continue;
            }
            m[i - 1][j] = true;
            if j > 0 {
                m[i - 1][j - 1] = true;
                m[i][j - 1] = true;
            }
        }
    }
    m
}
