//! Times one reward's `compute` and `update` on a MiniGrid-shaped rollout (7x7x3, values 0..10,
//! 7 actions, the reward's defaults), and the GFLOP its matrix products do in each, for
//! optimisation work and for the floor the products set (docs/speed.md, "How far 3x is").
//!
//! `RAYON_NUM_THREADS=1 cargo run -p hire-rewards --example profile_reward -- icm 128 16`
//! (reward, steps, envs; `REPS=5` repetitions after one untimed round).
use hire_rewards as _;

use std::time::Instant;

use hire_core::{ObsSpace, registry};
use hire_nn::tape::gemm_flops;

#[path = "../benches/fixtures/mod.rs"]
mod fixtures;

/// Runs `f` and returns its seconds and the GFLOP the tape's products did meanwhile.
fn measure(f: impl FnOnce()) -> (f64, f64) {
    let (f0, t) = (gemm_flops(), Instant::now());
    f();
    (t.elapsed().as_secs_f64(), (gemm_flops() - f0) as f64 / 1e9)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("icm", String::as_str);
    let steps: usize = args.get(2).map_or(128, |s| s.parse().expect("steps: a number"));
    let envs: usize = args.get(3).map_or(16, |s| s.parse().expect("envs: a number"));
    let reps: usize = std::env::var("REPS").map_or(5, |s| s.parse().expect("REPS: a number"));
    let space = ObsSpace::image(7, 7, 3, 10.0);
    if let Err(err) = registry::reward(name) {
        eprintln!("profile_reward: {err}");
        std::process::exit(2);
    }
    let mut m = fixtures::build(name, steps, envs, &space);
    let r = fixtures::rollout(steps, envs, &space, 42);
    m.compute(&r).expect("compute");
    m.update(&r).expect("update");
    let mut sum = [0.0f64; 4];
    for _ in 0..reps {
        let (tc, fc) = measure(|| {
            m.compute(&r).expect("compute");
        });
        let (tu, fu) = measure(|| {
            m.update(&r).expect("update");
        });
        for (s, v) in sum.iter_mut().zip([tc, fc, tu, fu]) {
            *s += v / reps as f64;
        }
    }
    let [tc, fc, tu, fu] = sum;
    let rate = |f: f64, t: f64| if t > 0.0 { f / t } else { 0.0 };
    println!(
        "{name} {steps}x{envs}: compute {:.1} ms ({fc:.2} GFLOP, {:.0} GFLOP/s), update {:.1} ms ({fu:.2} GFLOP, {:.0} GFLOP/s)",
        tc * 1e3,
        rate(fc, tc),
        tu * 1e3,
        rate(fu, tu),
    );
}
