//! Layout generators, one per family, ported draw for draw from MiniGrid 3.2.
//!
//! Every random choice goes through [`NpRng`](crate::rng::NpRng) in the library's order, so a
//! seed gives the Python layout. Python's unbounded retry loops get generous caps here and end
//! in an error instead of hanging; the caps are far beyond anything a valid size reaches.
//!
//! One file per family (or small group of related families), as Farama's `envs/`; `common.rs`
//! holds the shared drawing and sampling helpers, `roomgrid.rs` the RoomGrid base.

mod common;
mod crossing;
mod distshift;
mod doorkey;
mod dynamicobstacles;
mod empty;
mod fetch;
mod fourrooms;
mod gotodoor;
mod keycorridor;
mod lavagap;
mod lockedroom;
mod memory;
mod multiroom;
mod obstructedmaze;
mod putnear;
mod redbluedoors;
mod roomgrid;
mod unlock;

use hire_core::Result;

use common::fail;

use super::config::Family;
use super::env::{MiniGridEnv, Target};
use super::object as obj;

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
}
