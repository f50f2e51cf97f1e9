//! Replays reference traces and compares every recorded value (what `hire env verify` runs).
//!
//! Each file is replayed twice:
//! * **layout mode**: each episode starts from its recorded grid and task fields (no generator);
//!   Dynamic-Obstacles moves come from the recorded obstacle positions;
//! * **seed mode**: `reset(seed)` on the first episode, `reset()` (continuing the stream) on
//!   later ones; the layout itself, and every generator call, is compared too.

use std::fmt;
use std::path::{Path, PathBuf};

use hire_core::Result;

use super::env::MiniGridEnv;
use super::object as obj;
use super::trace::{self, Episode, TraceReset, TraceStep, flatten};

/// The first difference found in one replay mode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mismatch {
    /// 0-based episode within the file.
    pub episode: usize,
    /// Step index `t` (1-based); 0 means the reset.
    pub step: usize,
    pub field: String,
    pub detail: String,
}

/// Result of one replay mode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ModeOutcome {
    Ok,
    Mismatch(Mismatch),
    /// The env could not be built or stepped (the message says why).
    Error(String),
}

impl ModeOutcome {
    pub fn is_ok(&self) -> bool {
        matches!(self, ModeOutcome::Ok)
    }
}

/// What [`verify_trace`] found for one file.
#[derive(Debug, Clone)]
pub struct VerifyReport {
    pub path: PathBuf,
    pub env_id: String,
    pub episodes: usize,
    pub steps: usize,
    pub layout: ModeOutcome,
    pub seed: ModeOutcome,
}

impl VerifyReport {
    /// Both modes replayed identically.
    pub fn is_ok(&self) -> bool {
        self.layout.is_ok() && self.seed.is_ok()
    }
}

impl fmt::Display for VerifyReport {
    /// One line: `OK <file> (...)` or `FAIL <file>: <mode> mode, episode E, step T: <field> ...`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = self.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if self.is_ok() {
            return write!(f, "OK   {name} ({} episodes, {} steps; layout and seed mode)", self.episodes, self.steps);
        }
        write!(f, "FAIL {name}:")?;
        for (mode, out) in [("layout", &self.layout), ("seed", &self.seed)] {
            match out {
                ModeOutcome::Ok => {}
                ModeOutcome::Mismatch(m) => {
                    let at = if m.step == 0 { "reset".to_string() } else { format!("step {}", m.step) };
                    write!(f, " {mode} mode, episode {}, {at}: {} {};", m.episode, m.field, m.detail)?;
                }
                ModeOutcome::Error(e) => write!(f, " {mode} mode: {e};")?,
            }
        }
        Ok(())
    }
}

/// Replays a `.jsonl` / `.jsonl.gz` trace in layout mode and in seed mode.
/// `Err` only when the file cannot be read or parsed; differences are in the report.
pub fn verify_trace(path: &Path) -> Result<VerifyReport> {
    let eps = trace::load(path)?;
    Ok(verify_episodes(path, &eps))
}

/// [`verify_trace`] on already loaded episodes.
pub fn verify_episodes(path: &Path, eps: &[Episode]) -> VerifyReport {
    VerifyReport {
        path: path.to_path_buf(),
        env_id: eps.first().map(|e| e.reset.env_id.clone()).unwrap_or_default(),
        episodes: eps.len(),
        steps: eps.iter().map(|e| e.steps.len()).sum(),
        layout: layout_mode(eps),
        seed: seed_mode(eps),
    }
}

type Check = std::result::Result<(), Mismatch>;

struct Ctx {
    episode: usize,
    step: usize,
}

impl Ctx {
    fn eq<T: PartialEq + fmt::Debug>(&self, field: &str, got: T, want: T) -> Check {
        if got == want {
            return Ok(());
        }
        Err(Mismatch {
            episode: self.episode,
            step: self.step,
            field: field.into(),
            detail: format!("got {got:?}, want {want:?}"),
        })
    }

    fn image(&self, field: &str, got: &[u8], want: &[u8], side: usize) -> Check {
        if got == want {
            return Ok(());
        }
        let k = got.iter().zip(want).position(|(a, b)| a != b).unwrap_or(0) / 3;
        let cell = |v: &[u8]| v.get(k * 3..k * 3 + 3).map(|c| c.to_vec()).unwrap_or_default();
        Err(Mismatch {
            episode: self.episode,
            step: self.step,
            field: field.into(),
            detail: format!(
                "first difference at [{}][{}]: got {:?}, want {:?}",
                k / side,
                k % side,
                cell(got),
                cell(want)
            ),
        })
    }

    fn rng(&self, got: &[Vec<i64>], want: &[Vec<i64>]) -> Check {
        if got == want {
            return Ok(());
        }
        let k = got.iter().zip(want).position(|(a, b)| a != b).unwrap_or(got.len().min(want.len()));
        Err(Mismatch {
            episode: self.episode,
            step: self.step,
            field: "rng_calls".into(),
            detail: format!(
                "call {k} of {}: got {:?}, want {:?} ({} calls made)",
                want.len(),
                got.get(k),
                want.get(k),
                got.len()
            ),
        })
    }
}

fn check_reset(cx: &Ctx, env: &MiniGridEnv, r: &TraceReset, layout_too: bool) -> Check {
    if layout_too {
        cx.eq("grid size", (env.width(), env.height()), (r.width as usize, r.height as usize))?;
        cx.image("grid", &env.grid_encoding(), &flatten(&r.grid), env.height().max(1))?;
        cx.eq("agent_pos", env.agent_pos(), (r.agent_pos[0], r.agent_pos[1]))?;
        cx.eq("agent_dir", env.agent_dir(), r.agent_dir)?;
        cx.eq("mission", env.mission(), r.mission.as_str())?;
        cx.eq("max_steps", env.max_steps(), r.max_steps)?;
        let boxes: Vec<[i64; 5]> = (0..env.width() as i32)
            .flat_map(|x| (0..env.height() as i32).map(move |y| (x, y)))
            .filter_map(|(x, y)| {
                let c = env.inner_at(x, y);
                (c != obj::EMPTY).then(|| {
                    let [t, cc, s] = obj::ENC[c as usize];
                    [x as i64, y as i64, t as i64, cc as i64, s as i64]
                })
            })
            .collect();
        cx.eq("box_contents", boxes, r.box_contents.clone())?;
    }
    cx.eq("obs_direction", env.agent_dir(), r.obs_direction)?;
    cx.image("obs_image", env.obs(), &flatten(&r.obs_image), 7)
}

fn check_step(
    cx: &Ctx,
    env: &MiniGridEnv,
    res: super::StepResult,
    s: &TraceStep,
    before: &[u8],
    after: &[u8],
) -> Check {
    cx.eq("reward", res.reward.to_bits(), s.reward.to_bits())
        .map_err(|m| Mismatch { detail: format!("got {}, want {}", res.reward, s.reward), ..m })?;
    cx.eq("terminated", res.terminated, s.terminated)?;
    cx.eq("truncated", res.truncated, s.truncated)?;
    cx.eq("agent_pos", env.agent_pos(), (s.agent_pos[0], s.agent_pos[1]))?;
    cx.eq("agent_dir", env.agent_dir(), s.agent_dir)?;
    cx.eq("step_count", env.step_count(), s.step_count)?;
    cx.eq("carrying", env.carrying(), s.carrying)?;
    cx.eq("obs_direction", env.agent_dir(), s.obs_direction)?;
    cx.image("obs_image", env.obs(), &flatten(&s.obs_image), 7)?;
    let h = env.height();
    let diff: Vec<[i64; 5]> = (0..before.len() / 3)
        .filter(|&k| before[k * 3..k * 3 + 3] != after[k * 3..k * 3 + 3])
        .map(|k| {
            [(k / h) as i64, (k % h) as i64, after[k * 3] as i64, after[k * 3 + 1] as i64, after[k * 3 + 2] as i64]
        })
        .collect();
    cx.eq("grid_diff", diff, s.grid_diff.clone())?;
    if let Some(g) = &s.grid {
        cx.image("grid", after, &flatten(g), h.max(1))?;
    }
    if let Some(o) = &s.obstacles {
        let want: Vec<(i32, i32)> = o.iter().map(|p| (p[0], p[1])).collect();
        cx.eq("obstacles", env.task.obstacles.clone(), want)?;
    }
    Ok(())
}

fn replay_steps(
    env: &mut MiniGridEnv,
    ep: usize,
    steps: &[TraceStep],
    forced: bool,
    rng: bool,
) -> std::result::Result<(), ModeOutcome> {
    let mut before = env.grid_encoding();
    for s in steps {
        let cx = Ctx { episode: ep, step: s.t };
        if forced && let Some(o) = &s.obstacles {
            env.forced_obstacles = Some(o.iter().map(|p| (p[0], p[1])).collect());
        }
        let res = env.step(s.action).map_err(|e| ModeOutcome::Error(format!("episode {ep}, step {}: {e}", s.t)))?;
        let after = env.grid_encoding();
        if rng {
            let calls = env.rng_mut().take_log();
            cx.rng(&calls, &s.rng_calls).map_err(ModeOutcome::Mismatch)?;
        }
        check_step(&cx, env, res, s, &before, &after).map_err(ModeOutcome::Mismatch)?;
        before = after;
    }
    Ok(())
}

fn layout_mode(eps: &[Episode]) -> ModeOutcome {
    let run = || -> std::result::Result<(), ModeOutcome> {
        for (k, ep) in eps.iter().enumerate() {
            let mut env =
                MiniGridEnv::from_layout(&ep.reset).map_err(|e| ModeOutcome::Error(format!("episode {k}: {e}")))?;
            check_reset(&Ctx { episode: k, step: 0 }, &env, &ep.reset, true).map_err(ModeOutcome::Mismatch)?;
            replay_steps(&mut env, k, &ep.steps, true, false)?;
        }
        Ok(())
    };
    run().err().unwrap_or(ModeOutcome::Ok)
}

fn seed_mode(eps: &[Episode]) -> ModeOutcome {
    let run = || -> std::result::Result<(), ModeOutcome> {
        let first = eps.first().ok_or_else(|| ModeOutcome::Error("empty trace".into()))?;
        let seed = first.reset.seed.ok_or_else(|| ModeOutcome::Error("first episode has no seed".into()))?;
        let cfg = super::config::parse(&first.reset.env_id).map_err(|e| ModeOutcome::Error(e.to_string()))?;
        let mut env = MiniGridEnv::blank(cfg);
        env.rng_mut().set_logging(true);
        for (k, ep) in eps.iter().enumerate() {
            let s = if k == 0 { Some(seed) } else { ep.reset.seed };
            env.reset(s).map_err(|e| ModeOutcome::Error(format!("episode {k}: {e}")))?;
            let cx = Ctx { episode: k, step: 0 };
            let calls = env.rng_mut().take_log();
            cx.rng(&calls, &ep.reset.rng_calls).map_err(ModeOutcome::Mismatch)?;
            check_reset(&cx, &env, &ep.reset, true).map_err(ModeOutcome::Mismatch)?;
            replay_steps(&mut env, k, &ep.steps, false, true)?;
        }
        Ok(())
    };
    run().err().unwrap_or(ModeOutcome::Ok)
}
