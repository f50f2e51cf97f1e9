//! Reset (generation + first observation) times over seeds 0..N, as in docs/speed.md,
//! "Native MiniGrid":
//! `cargo run --release -p hire-envs --example reset_times -- MiniGrid-MultiRoom-N12-S10-v0 200`

use std::time::Instant;

use hire_envs::minigrid::MiniGridEnv;

fn main() -> hire_core::Result<()> {
    let mut args = std::env::args().skip(1);
    let id = args.next().unwrap_or_else(|| "MiniGrid-MultiRoom-N12-S10-v0".into());
    let n: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(200);
    let mut env = MiniGridEnv::new(&id)?;
    let mut ms: Vec<f64> = (0..n)
        .map(|seed| {
            let t = Instant::now();
            env.reset(Some(seed)).map(|_| t.elapsed().as_secs_f64() * 1e3)
        })
        .collect::<hire_core::Result<_>>()?;
    ms.sort_by(f64::total_cmp);
    let mean = ms.iter().sum::<f64>() / ms.len() as f64;
    let q = |p: f64| ms[((ms.len() - 1) as f64 * p).round() as usize];
    println!(
        "{id}: {n} seeds, reset ms mean {mean:.3} / median {:.3} / p99 {:.3} / max {:.3}",
        q(0.5),
        q(0.99),
        q(1.0)
    );
    Ok(())
}
