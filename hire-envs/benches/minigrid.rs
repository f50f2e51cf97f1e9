//! MiniGrid throughput: single-env steps with random actions (observation included, unseeded
//! auto-reset), MultiRoom-N12-S10 resets, and a 256-env batched KeyCorridorS10R7 step.
//!
//! `cargo bench -p hire-envs --bench minigrid`
//!
//! Measured on the shared 2-vCPU dev box (load average ~7, so pessimistic), against the Python
//! MiniGrid figures of docs/speed.md, "Native MiniGrid": DoorKey-8x8 ~4.7 M steps/s (Python 6.6 k,
//! ~700x), MultiRoom-N7-S8 ~3.2 M steps/s (Python 9.8 k, ~320x), 256-env KeyCorridorS10R7 step
//! ~0.12 ms. For the N12-S10 reset median over seeds 0..199 (Python 106 ms) run the
//! `reset_times` example.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hire_core::VecEnv;
use hire_envs::minigrid::{MiniGridEnv, MiniGridVec};

/// Uniform random actions from a fixed LCG (the bench needs no RNG crate).
fn actions(n: usize, k: u32, seed: u64) -> Vec<u32> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 33) % k as u64) as u32
        })
        .collect()
}

fn single_env_steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("step");
    g.throughput(Throughput::Elements(1));
    for id in ["MiniGrid-DoorKey-8x8-v0", "MiniGrid-MultiRoom-N7-S8-v0"] {
        let mut env = MiniGridEnv::new(id).unwrap();
        let acts = actions(1 << 16, env.n_actions(), 7);
        let mut obs = vec![0u8; env.obs_len()];
        let mut t = 0usize;
        g.bench_function(id, |b| {
            b.iter(|| {
                let r = env.step_core(acts[t & 0xffff]).unwrap();
                t += 1;
                if r.terminated || r.truncated {
                    env.reset(None).unwrap();
                }
                env.write_obs(&mut obs);
                black_box(&obs);
            })
        });
    }
    g.finish();
}

fn multiroom_reset(c: &mut Criterion) {
    let mut env = MiniGridEnv::new("MiniGrid-MultiRoom-N12-S10-v0").unwrap();
    let mut seed = 0u64;
    c.bench_function("reset/MiniGrid-MultiRoom-N12-S10-v0", |b| {
        b.iter(|| {
            env.reset(Some(seed)).unwrap();
            seed += 1;
            black_box(env.obs());
        })
    });
}

fn batched_step(c: &mut Criterion) {
    let mut v = MiniGridVec::new("MiniGrid-KeyCorridorS10R7-v0", 256, false).unwrap();
    let acts = actions(256 * 64, 7, 11);
    let mut t = 0usize;
    let mut g = c.benchmark_group("vec256");
    g.throughput(Throughput::Elements(256));
    g.bench_function("MiniGrid-KeyCorridorS10R7-v0", |b| {
        b.iter(|| {
            let k = (t % 64) * 256;
            v.step(&acts[k..k + 256]).unwrap();
            t += 1;
            black_box(v.obs());
        })
    });
    g.finish();
}

criterion_group!(benches, single_env_steps, multiroom_reset, batched_step);
criterion_main!(benches);
