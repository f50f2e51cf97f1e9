//! `hire env verify <trace.jsonl>...` and `hire env render --env ID --seed S --out map.png`.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use hire_envs::minigrid::verify::verify_trace;

use crate::Failure;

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
    }
}
