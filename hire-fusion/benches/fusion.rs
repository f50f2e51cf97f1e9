//! Each fusion on a MiniGrid-preset rollout: 32 steps x 256 envs x n rewards.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hire_core::{Fusion, RewardMatrix};
use hire_fusion::{Cycle, Maximum, Product, Summation};

fn bench(c: &mut Criterion) {
    let (t, n) = (32, 256);
    for k in [2usize, 4] {
        let inputs: Vec<RewardMatrix> = (0..k)
            .map(|j| RewardMatrix {
                steps: t,
                envs: n,
                data: (0..t * n).map(|i| ((i * 7 + j * 13) % 97) as f32 * 0.01).collect(),
            })
            .collect();
        let refs: Vec<&RewardMatrix> = inputs.iter().collect();
        let w = vec![1.0; k];
        let mut g = c.benchmark_group(format!("fusion_32x256x{k}"));
        g.throughput(Throughput::Elements((t * n) as u64));
        for (name, f) in [("S", &Summation as &dyn Fusion), ("P", &Product), ("C", &Cycle), ("M", &Maximum)] {
            g.bench_function(name, |b| b.iter(|| f.fuse(std::hint::black_box(&refs), &w, 5).unwrap()));
        }
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
