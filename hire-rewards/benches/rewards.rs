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
use hire_core::ObsSpace;

mod fixtures;
use fixtures::{build, rollout};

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
