//! Reference traces (JSON Lines, optionally gzip-compressed) and layout mode: building an env
//! from a recorded grid plus the task fields, with no use of the generator.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use hire_core::{Error, Result};
use serde::Deserialize;

use super::config;
use super::env::{MiniGridEnv, Target};
use super::object::{self as obj};

/// A `reset` record (see the conformance kit's README for every field).
#[derive(Debug, Clone, Deserialize)]
pub struct TraceReset {
    pub env_id: String,
    pub seed: Option<u64>,
    #[serde(default)]
    pub episode: usize,
    pub width: i32,
    pub height: i32,
    pub max_steps: u32,
    pub see_through_walls: bool,
    pub n_actions: u32,
    pub mission: String,
    pub agent_pos: [i32; 2],
    pub agent_dir: u8,
    /// `grid[x][y] = [type, color, state]`.
    pub grid: Vec<Vec<[u8; 3]>>,
    #[serde(default)]
    pub box_contents: Vec<[i64; 5]>,
    #[serde(default)]
    pub task: serde_json::Value,
    pub obs_image: Vec<Vec<[u8; 3]>>,
    pub obs_direction: u8,
    #[serde(default)]
    pub rng_calls: Vec<Vec<i64>>,
}

/// A `step` record.
#[derive(Debug, Clone, Deserialize)]
pub struct TraceStep {
    pub t: usize,
    pub action: u32,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub agent_pos: [i32; 2],
    pub agent_dir: u8,
    pub step_count: u32,
    pub carrying: Option<[u8; 3]>,
    pub obs_direction: u8,
    pub obs_image: Vec<Vec<[u8; 3]>>,
    #[serde(default)]
    pub grid_diff: Vec<[i64; 5]>,
    /// Dynamic-Obstacles only: the full grid after the step.
    #[serde(default)]
    pub grid: Option<Vec<Vec<[u8; 3]>>>,
    /// Dynamic-Obstacles only: obstacle positions after the step, in move order.
    #[serde(default)]
    pub obstacles: Option<Vec<[i32; 2]>>,
    #[serde(default)]
    pub rng_calls: Vec<Vec<i64>>,
}

/// One line of a trace.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Record {
    Reset(Box<TraceReset>),
    Step(Box<TraceStep>),
}

/// An episode: its reset record and its steps.
#[derive(Debug, Clone)]
pub struct Episode {
    pub reset: TraceReset,
    pub steps: Vec<TraceStep>,
}

/// Reads a `.jsonl` or gzip-compressed `.jsonl.gz` trace (detected by its magic bytes).
pub fn load(path: &Path) -> Result<Vec<Episode>> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = BufReader::new(file);
    let gz = reader.fill_buf().map_err(|e| Error::io(path, e))?.starts_with(&[0x1f, 0x8b]);
    let mut text = String::new();
    let read = if gz {
        flate2::read::GzDecoder::new(reader).read_to_string(&mut text)
    } else {
        reader.read_to_string(&mut text)
    };
    read.map_err(|e| Error::io(path, e))?;
    parse(&text).map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))
}

/// Parses trace text into episodes.
pub fn parse(text: &str) -> std::result::Result<Vec<Episode>, String> {
    let mut eps: Vec<Episode> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let rec: Record = serde_json::from_str(line).map_err(|e| format!("line {}: {e}", n + 1))?;
        match rec {
            Record::Reset(r) => eps.push(Episode { reset: *r, steps: Vec::new() }),
            Record::Step(s) => match eps.last_mut() {
                Some(ep) => ep.steps.push(*s),
                None => return Err(format!("line {}: step before any reset", n + 1)),
            },
        }
    }
    if eps.is_empty() {
        return Err("no records".into());
    }
    Ok(eps)
}

fn task_pos(task: &serde_json::Value, key: &str) -> Option<(i32, i32)> {
    let v = task.get(key)?.as_array()?;
    Some((v.first()?.as_i64()? as i32, v.get(1)?.as_i64()? as i32))
}

fn task_kind(task: &serde_json::Value, type_key: &str, color_key: &str) -> Option<(u8, u8)> {
    let t = obj::type_from_name(task.get(type_key)?.as_str()?)?;
    let c = obj::color_from_name(task.get(color_key)?.as_str()?)?;
    Some((t, c))
}

/// Flattens a `[x][y][3]` nested list into `[x][y][c]` order.
pub fn flatten(grid: &[Vec<[u8; 3]>]) -> Vec<u8> {
    grid.iter().flat_map(|col| col.iter().flatten().copied()).collect()
}

impl MiniGridEnv {
    /// Layout mode: an env whose state is the recorded layout of a reset record (grid, box
    /// contents, agent pose, mission, task fields); no generator call is involved. Stepping it
    /// follows the family's rules (the family comes from `env_id`).
    pub fn from_layout(rec: &TraceReset) -> Result<Self> {
        let mut cfg = config::parse(&rec.env_id)?;
        if rec.grid.len() != rec.width as usize || rec.grid.iter().any(|c| c.len() != rec.height as usize) {
            return Err(Error::Invalid(format!("layout grid is not {} x {}", rec.width, rec.height)));
        }
        if rec.width < 3 || rec.height < 3 || rec.width > config::MAX_SIDE || rec.height > config::MAX_SIDE {
            return Err(Error::Invalid(format!("layout size {} x {} out of range", rec.width, rec.height)));
        }
        cfg.width = rec.width;
        cfg.height = rec.height;
        cfg.max_steps = rec.max_steps.max(1);
        cfg.see_through_walls = rec.see_through_walls;
        cfg.n_actions = rec.n_actions;
        let mut env = MiniGridEnv::blank(cfg);
        for (x, col) in rec.grid.iter().enumerate() {
            for (y, &[t, c, s]) in col.iter().enumerate() {
                let code = obj::decode(t, c, s)
                    .ok_or_else(|| Error::Invalid(format!("bad cell {:?} at ({x}, {y})", [t, c, s])))?;
                let i = env.idx(x as i32, y as i32);
                env.cells[i] = code;
            }
        }
        for &[x, y, t, c, s] in &rec.box_contents {
            let (x, y) = (x as i32, y as i32);
            let code = obj::decode(t as u8, c as u8, s as u8).filter(|_| env.in_grid(x, y));
            let code = code.ok_or_else(|| Error::Invalid(format!("bad box contents at ({x}, {y})")))?;
            let i = env.idx(x, y);
            env.inner[i] = code;
        }
        let [ax, ay] = rec.agent_pos;
        if !env.in_grid(ax, ay) || rec.agent_dir > 3 {
            return Err(Error::Invalid(format!("agent pose ({ax}, {ay}) dir {} is outside the grid", rec.agent_dir)));
        }
        env.ax = ax;
        env.ay = ay;
        env.dir = rec.agent_dir;
        env.mission = rec.mission.clone();
        let task = &rec.task;
        if let Some(p) = task.get("target_obj").and_then(|t| task_pos(t, "pos")) {
            env.task.target = Target::At(p.0, p.1);
        }
        if let Some(p) = task_pos(task, "door_pos").or_else(|| task_pos(task, "red_door_pos")) {
            env.task.door_a = p;
        }
        if let Some(p) = task_pos(task, "blue_door_pos") {
            env.task.door_b = p;
        }
        if let Some(p) = task_pos(task, "target_pos").or_else(|| task_pos(task, "success_pos")) {
            env.task.pos_a = p;
        }
        if let Some(p) = task_pos(task, "failure_pos").or_else(|| task_pos(task, "move_pos")) {
            env.task.pos_b = p;
        }
        if let Some(k) =
            task_kind(task, "targetType", "targetColor").or_else(|| task_kind(task, "move_type", "moveColor"))
        {
            env.task.want = k;
        }
        if let Some(obs) = task.get("obstacles").and_then(|o| o.as_array()) {
            env.task.obstacles =
                obs.iter().filter_map(|p| Some((p.get(0)?.as_i64()? as i32, p.get(1)?.as_i64()? as i32))).collect();
            // The obstacles' cells are written by `step`, so each must lie inside the grid.
            if let Some(&(x, y)) = env.task.obstacles.iter().find(|&&(x, y)| !env.in_grid(x, y)) {
                return Err(Error::Invalid(format!(
                    "obstacle ({x}, {y}) is outside the {} x {} grid",
                    rec.width, rec.height
                )));
            }
        }
        env.step_count = 0;
        env.refresh_obs();
        Ok(env)
    }
}
