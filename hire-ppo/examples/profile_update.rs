//! Times the pieces of one PPO minibatch step of a preset agent (optimisation work).
//! `RAYON_NUM_THREADS=1 cargo run --release -p hire-ppo --example profile_update [minibatch] [network]`
//! (network `minigrid`, `espeholt` or `impala`); the last line is JSON for `scripts/bench-vs-torch.sh`.
//! `HIRE_THREADS=2` runs it on two workers, as a trainer with `--threads 2` does (large GEMMs
//! cut in halves that the other worker takes, `hire_nn::par`); `REPS` sets the repetitions.
use std::time::Instant;

use candle_core::{Device, Tensor};
use hire_core::ObsSpace;
use hire_nn::{Adam, AdamConfig, EncoderKind};
use hire_ppo::PolicyInit;
use hire_ppo::agent::Agent;
use hire_ppo::loss::{LossCoefs, Minibatch, ppo_loss};
use hire_ppo::rng::Pcg32;

fn main() {
    hire_nn::keep_freed_memory();
    let dev = Device::Cpu;
    let m = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1024usize);
    let net = std::env::args().nth(2).unwrap_or_else(|| "minigrid".into());
    let kind = EncoderKind::from_name(&net).unwrap();
    // Latent 512 for both, as the torch script builds them.
    // `graph` as the third argument: the same update through candle's whole graph.
    let graph = std::env::args().nth(3).is_some_and(|a| a == "graph");
    let space =
        if kind == EncoderKind::Impala { ObsSpace::image(64, 64, 3, 255.0) } else { ObsSpace::image(7, 7, 3, 10.0) };
    let agent = Agent::new(&space, 7, kind, 512, 1, 1.0, PolicyInit::Cleanrl, &dev, &mut Pcg32::new(0, 1)).unwrap();
    let mut opt = Adam::new(&agent.varmap, AdamConfig { lr: 2.5e-4, eps: 1e-5, ..Default::default() }).unwrap();
    let x = agent.input_from_vec((0..m * space.len()).map(|i| (i % 11) as f32).collect(), m).unwrap();
    let batch = Minibatch {
        actions: Tensor::from_vec((0..m as u32).map(|i| i % 7).collect(), (m, 1), &dev).unwrap(),
        old_logp: Tensor::from_vec(vec![-1.9f32; m], m, &dev).unwrap(),
        advantages: Tensor::from_vec((0..m).map(|i| (i % 5) as f32 - 2.0).collect(), m, &dev).unwrap(),
        returns: Tensor::from_vec(vec![0.5f32; m], (m, 1), &dev).unwrap(),
        old_values: Tensor::from_vec(vec![0.4f32; m], (m, 1), &dev).unwrap(),
    };
    let c =
        LossCoefs { clip_coef: 0.1, clip_vloss: true, vf_clip: 0.1, clipped_heads: 1, ent_coef: 0.01, vf_coef: 0.5 };
    let env_num = |k: &str| std::env::var(k).ok().and_then(|s| s.parse::<usize>().ok());
    let reps = env_num("REPS").unwrap_or(if kind == EncoderKind::Impala { 2 } else { 20 });
    let workers = hire_nn::par::Workers::new(env_num("HIRE_THREADS").unwrap_or(1)).unwrap();
    let mut best = f64::MAX;
    let (mut tf, mut tl, mut tb, mut ts, mut tcb) = (0.0, 0.0, 0.0, 0.0, 0.0);
    workers.run(|| {
        for i in 0..reps + 1 {
            let t0 = Instant::now();
            let (logits, values, tape) = if graph {
                let (l, v) = agent.forward_graph(&x).unwrap();
                (l, v, None)
            } else {
                agent.forward_train(&x).unwrap()
            };
            let t1 = Instant::now();
            let (loss, _) = ppo_loss(&logits, &values, &batch, &c).unwrap();
            let t2 = Instant::now();
            let mut grads = loss.backward().unwrap();
            let tc = Instant::now();
            if let Some(t) = tape {
                t.backward(&mut grads).unwrap();
            }
            let t3 = Instant::now();
            opt.clip_and_step(&mut grads, Some(0.5)).unwrap();
            let t4 = Instant::now();
            if i > 0 {
                best = best.min((t4 - t0).as_secs_f64());
                tf += (t1 - t0).as_secs_f64();
                tl += (t2 - t1).as_secs_f64();
                tb += (t3 - t2).as_secs_f64();
                tcb += (tc - t2).as_secs_f64();
                ts += (t4 - t3).as_secs_f64();
            }
        }
    });
    let ms = |x: f64| x * 1e3 / reps as f64;
    println!(
        "minibatch {m}: forward {:.1} ms, loss {:.1} ms, backward {:.1} ms (candle {:.1}), clip+adam {:.1} ms, total {:.1} ms (best {:.1} ms)",
        ms(tf),
        ms(tl),
        ms(tb),
        ms(tcb),
        ms(ts),
        ms(tf + tl + tb + ts),
        best * 1e3
    );
    println!(
        "{{\"network\": \"{net}\", \"minibatch\": {m}, \"reps\": {reps}, \"mean_ms\": {:.3}, \"best_ms\": {:.3}}}",
        ms(tf + tl + tb + ts),
        best * 1e3
    );
}
