//! `hire eval DIR [--episodes K] [--greedy] [--gif out.gif]`: play the last checkpoint.

use std::path::PathBuf;

use clap::Args;
use hire_core::{EnvOptions, registry};
use hire_envs::render::{GifWriter, RgbImage};
use hire_ppo::Policy;

use crate::failure::Failure;
use crate::run_config::RunConfig;

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A run directory (`runs/<env>/<spec>/seed<S>`).
    pub dir: PathBuf,
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Arg-max actions instead of sampling from the policy.
    #[arg(long)]
    pub greedy: bool,
    /// Seed of the evaluation env (default: the run's seed + 10000, unseen in training).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Render the first episode to this GIF.
    #[arg(long)]
    pub gif: Option<PathBuf>,
    /// Pixels per grid cell in the GIF.
    #[arg(long, default_value_t = 16)]
    pub tile: usize,
    /// Give up on an episode after this many steps.
    #[arg(long, default_value_t = 100_000)]
    pub max_steps: u64,
}

pub fn run(a: EvalArgs) -> Result<(), Failure> {
    if a.episodes == 0 {
        return Err(Failure::usage("--episodes must be at least 1"));
    }
    let rc = RunConfig::load(&a.dir, "hire eval")?;
    let ckpt = a.dir.join("checkpoints").join("last");
    hire_ppo::Trainer::recover_checkpoint(&ckpt)?;
    if !ckpt.join("state.json").exists() {
        return Err(Failure::usage(format!("{} has no checkpoint (checkpoints/last)", a.dir.display())));
    }
    // Only the policy: the weights and the evaluation RNG, not the trainer (no optimiser, reward
    // hook or replay of every training action).
    let mut env = registry::make_env(&rc.env, &EnvOptions { num_envs: 1, ..EnvOptions::default() })?;
    let mut policy = Policy::load(&ckpt, &env.obs_space(), env.action_space().n)?;
    env.reset(a.seed.unwrap_or(rc.seed + 10_000))?;

    let mut gif: Option<GifWriter> = None;
    let mut want_gif = a.gif.is_some();
    let mut returns = Vec::new();
    let mut successes = 0usize;
    let mut rooms: Vec<u32> = Vec::new();
    let mut steps = 0u64;
    while returns.len() < a.episodes {
        if want_gif && let Some((h, w, data)) = env.render(0, a.tile) {
            let img = RgbImage { width: w, height: h, data };
            if gif.is_none()
                && let Some(p) = &a.gif
            {
                gif = Some(GifWriter::create(p, w, h, 15)?);
            }
            if let Some(g) = gif.as_mut() {
                g.add_frame(&img)?;
            }
        }
        let actions = policy.act(env.obs(), a.greedy)?;
        env.step(&actions)?;
        steps += 1;
        if let Some(ep) = env.finished().first() {
            returns.push(ep.ret);
            successes += usize::from(ep.success);
            let explored = ep.coverage.map_or_else(String::new, |c| match c.rooms {
                Some(r) => format!("  cells {}  rooms {r}", c.cells),
                None => format!("  cells {}", c.cells),
            });
            if let Some(r) = ep.coverage.and_then(|c| c.rooms) {
                rooms.push(r);
            }
            say!(
                "episode {:>3}: return {:.3}  length {}{explored}  {}",
                returns.len(),
                ep.ret,
                ep.length,
                if ep.success { "success" } else { "" }
            );
            steps = 0;
            want_gif = false;
        } else if steps >= a.max_steps {
            return Err(Failure {
                code: 1,
                message: format!("episode {} did not end within {} steps", returns.len() + 1, a.max_steps),
            });
        }
    }
    if let (Some(g), Some(p)) = (gif, &a.gif) {
        g.finish()?;
        say!("wrote {}", p.display());
    } else if a.gif.is_some() {
        say!("this env cannot render; no GIF written");
    }
    let n = returns.len() as f64;
    let mean = returns.iter().sum::<f64>() / n;
    say!(
        "{} on {}: {} episodes ({}), return {mean:.3}, success {:.2}",
        rc.spec,
        rc.env,
        returns.len(),
        if a.greedy { "greedy" } else { "sampled" },
        successes as f64 / n
    );
    if !rooms.is_empty() {
        // How far the episodes got, for envs with rooms (MultiRoom's chain above all).
        let mean = f64::from(rooms.iter().sum::<u32>()) / rooms.len() as f64;
        let (lo, hi) = (rooms.iter().min().copied().unwrap_or(0), rooms.iter().max().copied().unwrap_or(0));
        say!("rooms entered per episode: mean {mean:.2}, min {lo}, max {hi}");
    }
    Ok(())
}
