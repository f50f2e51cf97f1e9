//! Seeded learning tests on hire-envs' MiniGrid: extrinsic rewards only, and the two-head critic
//! with a non-episodic count bonus.

mod common;

use std::ops::ControlFlow;

use hire_ppo::{MetricsRecord, Mixing, PpoConfig, RewardMode, Trainer};

/// Train until the last-100-episode mean return reaches `target` or `budget` steps pass;
/// returns the best mean seen with at least 100 finished episodes, and the step it came at.
fn learn(id: &str, cfg: PpoConfig, budget: u64, target: f64) -> (f64, u64) {
    let env = common::env(id, cfg.num_envs);
    let hook = match cfg.mode {
        RewardMode::Extrinsic => common::extrinsic_hook(env.as_ref(), cfg.num_steps),
        _ => Box::new(common::CountHook::default()),
    };
    let mut t = Trainer::new(cfg, env, hook).unwrap();
    let (mut best, mut at) = (f64::NEG_INFINITY, 0);
    let start = std::time::Instant::now();
    t.train_until(budget, &mut |r: &MetricsRecord| {
        if r.update.is_multiple_of(10) {
            eprintln!(
                "{id} step {} return {:?} ent {:.3} kl {:.4} sps {:.0} ({:.1}s: env {:.2} inf {:.2} ppo {:.2})",
                r.global_step,
                r.return_mean,
                r.entropy,
                r.approx_kl,
                r.sps,
                start.elapsed().as_secs_f64(),
                r.time.env_s,
                r.time.inference_s,
                r.time.ppo_s
            );
        }
        if r.episodes >= 100
            && let Some(m) = r.return_mean
            && m > best
        {
            (best, at) = (m, r.global_step);
        }
        if best >= target { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    })
    .unwrap();
    (best, at)
}

/// The tests' settings: the MiniGrid preset with 16 envs x 128 steps (2048 per update),
/// minibatches of 512, lr 1e-3 without annealing, and the given network and latent size
/// (small latents keep the test inside the CI budget).
fn small(seed: u64, network: &str, latent: usize) -> PpoConfig {
    PpoConfig {
        num_envs: 16,
        num_steps: 128,
        minibatch_size: 512,
        lr: 1e-3,
        anneal_lr: false,
        mode: RewardMode::Extrinsic,
        network: network.parse().unwrap(),
        latent,
        seed,
        ..PpoConfig::minigrid()
    }
}

#[test]
fn empty_5x5_reaches_0_9_within_100k_steps() {
    let (best, at) = learn("Empty-5x5", small(1, "minigrid", 64), 100_000, 0.9);
    assert!(best >= 0.9, "best mean return {best:.3} (at step {at})");
}

#[test]
fn doorkey_5x5_reaches_0_8_within_500k_steps() {
    let (best, at) = learn("DoorKey-5x5", small(2, "espeholt", 128), 500_000, 0.8);
    assert!(best >= 0.8, "best mean return {best:.3} (at step {at})");
}

/// The two-head critic (separate value heads and GAE, intrinsic returns not cut at episode ends)
/// still learns the task while a count bonus `1/sqrt(n)` is mixed in with beta0 = 0.25.
#[test]
fn two_head_critic_with_count_bonus_reaches_0_9_on_empty_5x5_within_150k_steps() {
    let cfg = PpoConfig {
        mode: RewardMode::Mixed,
        mixing: Mixing::TwoHead,
        int_episodic: false,
        beta0: 0.25,
        ..small(3, "minigrid", 64)
    };
    let (best, at) = learn("Empty-5x5", cfg, 150_000, 0.9);
    assert!(best >= 0.9, "best mean return {best:.3} (at step {at})");
}
