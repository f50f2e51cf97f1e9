//! `compute` and `update` of every reward on MiniGrid- and Procgen-shaped rollouts.
//!
//! Throughput is in transitions (criterion's elements/s); time per 1000 transitions is 1000 / that.
//! Presets: `minigrid-32x256` (the MiniGrid preset: 32 steps x 256 envs of 7x7x3, values 0..10),
//! `minigrid-32x32` (the shape of the PyTorch reference figures) and `procgen-16x8` (64x64x3).
//! Run with `RAYON_NUM_THREADS=1` on the 2-core machines; filter with e.g. `-- minigrid-32x32`.
use hire_rewards as _;

use std::hint::black_box;
use std::time::Duration;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use hire_core::{ActionSpace, Device, IntrinsicReward, ObsData, ObsSpace, RewardContext, Rollout, registry};

fn rollout(steps: usize, envs: usize, space: &ObsSpace, seed: u64) -> Rollout {
    let len = space.len();
    let high = space.high as u64 + 1;
    let mut r = Rollout::new(steps, envs, space.clone(), ActionSpace { n: 7 });
    let mut s = seed | 1;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let frames: Vec<u8> = (0..(steps + 1) * envs * len).map(|_| (next() % high) as u8).collect();
    let n = steps * envs;
    r.obs = ObsData::U8(frames[..n * len].to_vec());
    r.next_obs = ObsData::U8(frames[envs * len..].to_vec());
    for k in 0..n {
        r.actions[k] = (next() % 7) as u32;
        // Every env starts one episode per rollout, so repeated rollouts keep memories bounded.
        r.episode_start[k] = k / envs == (k % envs * 7) % steps;
    }
    r
}

fn build(name: &str, steps: usize, envs: usize, space: &ObsSpace) -> Box<dyn IntrinsicReward> {
    let ctx = RewardContext {
        obs_space: space.clone(),
        action_space: ActionSpace { n: 7 },
        num_envs: envs,
        num_steps: steps,
        seed: 1,
        device: Device::Cpu,
    };
    let e = registry::reward(name).expect("registered");
    (e.build)(&ctx, &(e.default_config)()).expect("builds")
}

fn bench(c: &mut Criterion) {
    let presets = [
        ("minigrid-32x256", 32, 256, ObsSpace::image(7, 7, 3, 10.0)),
        ("minigrid-32x32", 32, 32, ObsSpace::image(7, 7, 3, 10.0)),
        ("procgen-16x8", 16, 8, ObsSpace::image(64, 64, 3, 255.0)),
    ];
    for (preset, steps, envs, space) in presets {
        let r = rollout(steps, envs, &space, 42);
        let mut g = c.benchmark_group(preset);
        g.throughput(Throughput::Elements((steps * envs) as u64));
        g.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
        for name in ["ngu", "re3", "icm", "e3b", "pseudocounts", "rnd", "ride", "disagreement", "noveld"] {
            let mut m = build(name, steps, envs, &space);
            // One full round first, so memories and statistics have history.
            m.compute(&r).expect("compute");
            m.update(&r).expect("update");
            g.bench_function(format!("{name}/compute"), |b| b.iter(|| black_box(m.compute(&r).expect("compute"))));
            if name != "re3" {
                g.bench_function(format!("{name}/update"), |b| {
                    b.iter_batched(|| (), |_| black_box(m.update(&r).expect("update")), BatchSize::PerIteration)
                });
            }
        }
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
