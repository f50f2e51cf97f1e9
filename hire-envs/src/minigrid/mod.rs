//! A native, seed-exact port of Farama MiniGrid 3.2.
//!
//! * [`MiniGridEnv`]: one environment (`reset(seed)`, `step(action)`, observations);
//! * [`MiniGridVec`]: `N` of them behind [`hire_core::VecEnv`], with auto-reset;
//! * [`verify::verify_trace`]: replays a reference trace in layout and seed mode;
//! * [`config::parse`]: ids such as `MiniGrid-KeyCorridorS10R7-v0` or `multiroom-n12-s10`.
//!
//! Observations are MiniGrid's `obs["image"]` in numpy memory order: `image[vx][vy][c]`
//! flattened (7 x 7 x 3 u8), or the full grid `[x][y][c]` with the agent as `(10, 0, dir)` when
//! fully observable.

pub mod config;
mod coverage;
mod env;
pub(crate) mod generate;
pub mod object;
pub mod render;
mod scratch;
pub mod trace;
mod vec;
pub mod verify;

pub use config::{EnvConfig, Family};
pub use env::{DIR_TO_VEC, MiniGridEnv, StepResult, VIEW, VIEW_LEN, action};
pub use vec::MiniGridVec;
