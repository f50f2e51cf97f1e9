//! `hire env verify <trace.jsonl>...`, `hire env render --env ID --seed S --out map.png`, and
//! `hire env coverage --env ID`: what a uniform-random policy explores, the baseline of the
//! `explore_cells` / `explore_states` metrics.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use hire_envs::minigrid::verify::verify_trace;

use crate::failure::Failure;

#[derive(Debug, Args)]
pub struct EnvArgs {
    #[command(subcommand)]
    pub command: EnvCommand,
}

#[derive(Debug, Subcommand)]
pub enum EnvCommand {
    /// Replay MiniGrid reference traces (layout and seed mode); one line per file, exit 1 if any fails.
    Verify {
        /// Trace files (`.jsonl` or `.jsonl.gz`).
        #[arg(required = true)]
        traces: Vec<PathBuf>,
    },
    /// Render an env's layout after `reset(seed)` to a PNG.
    Render {
        #[arg(long)]
        env: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value = "map.png")]
        out: PathBuf,
        /// Pixels per grid cell.
        #[arg(long, default_value_t = 32)]
        tile: usize,
    },
    /// Exploration of a uniform-random policy: distinct cells, states and rooms per episode (the
    /// baseline an intrinsic-only run must beat), mean return and success rate.
    Coverage {
        #[arg(long)]
        env: String,
        /// Finished episodes to average over.
        #[arg(long, default_value_t = 1000)]
        episodes: u64,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Envs stepped together (env `i` seeded `seed + i`).
        #[arg(long, default_value_t = 16)]
        num_envs: usize,
    },
}

/// Mean per-episode statistics of a uniform-random policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomCoverage {
    pub episodes: u64,
    pub cells: f64,
    pub states: f64,
    pub rooms: f64,
    pub ret: f64,
    pub success: f64,
}

/// Step `env` with uniformly random actions (a seeded PCG stream) until `episodes` have ended.
/// Errors if the env does not report coverage (only the native MiniGrid envs do).
pub fn random_coverage(env: &mut dyn hire_core::VecEnv, episodes: u64, seed: u64) -> hire_core::Result<RandomCoverage> {
    let n = env.num_envs();
    let a = env.action_space().n as u32;
    let mut rng = hire_ppo::rng::Pcg32::new(seed, 4);
    env.reset(seed)?;
    let (mut done, mut cells, mut states, mut rooms, mut ret, mut success) = (0u64, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut actions = vec![0u32; n];
    while done < episodes {
        actions.iter_mut().for_each(|x| *x = rng.below(a));
        env.step(&actions)?;
        for e in env.finished() {
            let c = e.coverage.ok_or_else(|| {
                hire_core::Error::Env("this env does not report coverage (native MiniGrid envs do)".into())
            })?;
            if done < episodes {
                done += 1;
                cells += f64::from(c.cells);
                states += f64::from(c.states);
                rooms += f64::from(c.rooms.unwrap_or(0));
                ret += e.ret;
                success += f64::from(u8::from(e.success));
            }
        }
    }
    let k = episodes.max(1) as f64;
    Ok(RandomCoverage {
        episodes,
        cells: cells / k,
        states: states / k,
        rooms: rooms / k,
        ret: ret / k,
        success: success / k,
    })
}

pub fn run(a: EnvArgs) -> Result<(), Failure> {
    match a.command {
        EnvCommand::Verify { traces } => {
            let mut failed = 0;
            for path in &traces {
                match verify_trace(path) {
                    Ok(report) => {
                        say!("{report}");
                        failed += usize::from(!report.is_ok());
                    }
                    Err(e) => {
                        say!("FAIL {}: {e}", path.display());
                        failed += 1;
                    }
                }
            }
            if failed > 0 {
                return Err(Failure { code: 1, message: format!("{failed} of {} trace files failed", traces.len()) });
            }
            Ok(())
        }
        EnvCommand::Render { env, seed, out, tile } => {
            if tile == 0 {
                return Err(Failure::usage("--tile must be at least 1"));
            }
            hire_envs::render::render_env_png(&env, seed, tile, &out)?;
            say!("wrote {}", out.display());
            Ok(())
        }
        EnvCommand::Coverage { env, episodes, seed, num_envs } => {
            if episodes == 0 || num_envs == 0 {
                return Err(Failure::usage("--episodes and --num-envs must be at least 1"));
            }
            let opts = hire_core::EnvOptions { num_envs, ..Default::default() };
            let mut v = hire_core::registry::make_env(&env, &opts)?;
            let c = random_coverage(v.as_mut(), episodes, seed)?;
            say!(
                "{env}: uniform-random policy over {} episodes: {:.2} cells, {:.2} states, {:.2} rooms per episode; return {:.3}, success {:.3}",
                c.episodes,
                c.cells,
                c.states,
                c.rooms,
                c.ret,
                c.success
            );
            Ok(())
        }
    }
}
