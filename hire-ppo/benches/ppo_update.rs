//! One full PPO minibatch update (forward, clipped-surrogate loss, backward, global-norm clip,
//! Adam) of the preset agents, and one batched rollout inference.
//!
//! `RAYON_NUM_THREADS=1 cargo bench -p hire-ppo --bench ppo_update`
//! (`HIRE_BENCH_NETS=minigrid,espeholt` selects networks.) The `_2_workers` rows run the same
//! work on a pool of two workers, as a trainer with `--threads 2` does (`hire_nn::par`: large
//! GEMMs and Adam's passes in halves, the other worker taking one).

use candle_core::{Device, Tensor};
use criterion::{Criterion, criterion_group, criterion_main};
use hire_core::ObsSpace;
use hire_nn::{Adam, AdamConfig, EncoderKind};
use hire_ppo::PolicyInit;
use hire_ppo::agent::Agent;
use hire_ppo::loss::{LossCoefs, Minibatch, ppo_loss};
use hire_ppo::rng::Pcg32;

fn bench(c: &mut Criterion) {
    hire_nn::keep_freed_memory();
    let dev = Device::Cpu;
    // (name, encoder, obs space, minibatch of its preset, envs of its preset)
    let cases = [
        ("minigrid", EncoderKind::Minigrid, ObsSpace::image(7, 7, 3, 10.0), 1024, 256),
        ("espeholt", EncoderKind::Espeholt, ObsSpace::image(7, 7, 3, 10.0), 1024, 256),
        ("impala", EncoderKind::Impala, ObsSpace::image(64, 64, 3, 255.0), 2048, 64),
        ("nature", EncoderKind::Nature, ObsSpace::image(84, 84, 4, 255.0), 256, 8),
    ];
    let filter = std::env::var("HIRE_BENCH_NETS").ok();
    for (name, kind, space, m, envs) in cases {
        if filter.as_deref().is_some_and(|f| !f.split(',').any(|x| x == name)) {
            continue;
        }
        let agent = Agent::new(&space, 15, kind, 0, 1, 1.0, PolicyInit::Cleanrl, &dev, &mut Pcg32::new(0, 1)).unwrap();
        let mut opt = Adam::new(&agent.varmap, AdamConfig { lr: 2.5e-4, eps: 1e-5, ..Default::default() }).unwrap();
        let len = space.len();
        let x = agent.input_from_vec((0..m * len).map(|i| (i % 11) as f32 / 11.0).collect(), m).unwrap();
        let xi = agent.input_from_vec((0..envs * len).map(|i| (i % 7) as f32 / 7.0).collect(), envs).unwrap();
        let batch = Minibatch {
            actions: Tensor::from_vec((0..m as u32).map(|i| i % 15).collect(), (m, 1), &dev).unwrap(),
            old_logp: Tensor::from_vec(vec![-2.7f32; m], m, &dev).unwrap(),
            advantages: Tensor::from_vec((0..m).map(|i| (i % 5) as f32 - 2.0).collect(), m, &dev).unwrap(),
            returns: Tensor::from_vec(vec![0.5f32; m], (m, 1), &dev).unwrap(),
            old_values: Tensor::from_vec(vec![0.4f32; m], (m, 1), &dev).unwrap(),
        };
        let coefs = LossCoefs {
            clip_coef: 0.1,
            clip_vloss: true,
            vf_clip: 0.1,
            clipped_heads: 1,
            ent_coef: 0.01,
            vf_coef: 0.5,
        };
        let mut g = c.benchmark_group(name);
        g.sample_size(10);
        // The fast path (written-out encoder backward where there is one) and, beside it, the
        // whole update through candle's graph: their ratio is the fast path's gain.
        // (Not for IMPALA: through candle's graph one update of 2048 frames takes minutes.)
        let variants: &[(bool, usize)] =
            if kind == EncoderKind::Impala { &[(false, 1), (false, 2)] } else { &[(false, 1), (false, 2), (true, 1)] };
        for &(graph, threads) in variants {
            let id = match (graph, threads) {
                (true, _) => format!("update_{m}_candle_graph"),
                (false, 1) => format!("update_{m}"),
                (false, t) => format!("update_{m}_{t}_workers"),
            };
            let workers = hire_nn::par::Workers::new(threads).unwrap();
            g.bench_function(id, |b| {
                b.iter(|| {
                    workers.run(|| {
                        let (logits, values, tape) = if graph {
                            let (l, v) = agent.forward_graph(&x).unwrap();
                            (l, v, None)
                        } else {
                            agent.forward_train(&x).unwrap()
                        };
                        let (loss, _) = ppo_loss(&logits, &values, &batch, &coefs).unwrap();
                        opt.backward_step_with(&loss, tape, Some(0.5)).unwrap()
                    })
                })
            });
        }
        g.bench_function(format!("inference_{envs}"), |b| b.iter(|| agent.act_host(&xi).unwrap()));
        let two = hire_nn::par::Workers::new(2).unwrap();
        g.bench_function(format!("inference_{envs}_2_workers"), |b| {
            b.iter(|| two.run(|| agent.act_host(&xi).unwrap()))
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
