//! Same seed => identical metrics; resume from a checkpoint == the uninterrupted run.
//! Small settings (4 envs x 16 steps) so these run in seconds; the count hook exercises
//! warm-up, `watch`, `compute` and hook save/load.

mod common;

use std::ops::ControlFlow;

use hire_ppo::{MetricsRecord, Mixing, PpoConfig, RewardMode, Trainer};

fn cfg(seed: u64) -> PpoConfig {
    PpoConfig {
        num_envs: 4,
        num_steps: 16,
        minibatch_size: 32,
        update_epochs: 2,
        latent: 32,
        warmup_steps: 8,
        total_steps: 6 * 64,
        mode: RewardMode::Mixed,
        kappa: 0.1,
        seed,
        ..PpoConfig::minigrid()
    }
}

fn trainer(seed: u64) -> Trainer {
    let env = common::env("DoorKey-5x5", 4);
    Trainer::new(cfg(seed), env, Box::new(common::CountHook::default())).unwrap()
}

fn run(t: &mut Trainer, until: u64) -> Vec<MetricsRecord> {
    let mut out = Vec::new();
    t.train_until(until, &mut |r| {
        out.push(r.without_wall_clock());
        ControlFlow::Continue(())
    })
    .unwrap();
    out
}

#[test]
fn same_seed_gives_identical_metrics_and_another_seed_does_not() {
    let a = run(&mut trainer(3), 6 * 64);
    let b = run(&mut trainer(3), 6 * 64);
    let c = run(&mut trainer(4), 6 * 64);
    assert_eq!(a.len(), 6);
    assert_eq!(a, b);
    assert_ne!(a, c);
    // The hook really fed the loop: intrinsic rewards and their component stats are logged.
    assert!(a.iter().all(|r| r.intrinsic_mean > 0.0 && r.components.len() == 1));
    assert!(a[5].beta < a[0].beta, "kappa decays beta");
    assert!(a.iter().all(|r| r.policy_loss.is_finite() && r.value_loss > 0.0));
    // Two heads (the default mixing): the advantage's scale and its intrinsic part are logged.
    assert!(a.iter().all(|r| r.adv_std > 0.0 && r.adv_int_std.is_some_and(|s| s > 0.0 && s.is_finite())));
    assert_eq!(a.iter().map(|r| r.update).collect::<Vec<_>>(), [0, 1, 2, 3, 4, 5]);
    assert_eq!(a[5].global_step, 6 * 64);
}

#[test]
fn one_value_head_logs_no_intrinsic_part_of_the_advantage() {
    let env = common::env("DoorKey-5x5", 4);
    let cfg = PpoConfig { mixing: Mixing::Paper, ..cfg(3) };
    let a = run(&mut Trainer::new(cfg, env, Box::new(common::CountHook::default())).unwrap(), 2 * 64);
    assert!(a.iter().all(|r| r.adv_std > 0.0 && r.adv_int_std.is_none()), "{a:?}");
}

#[test]
fn resumed_run_equals_the_uninterrupted_one() {
    let full = run(&mut trainer(5), 6 * 64);

    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("checkpoints").join("last");
    let mut first = trainer(5);
    first.set_checkpoint_dir(Some(ck.clone()));
    let head = run(&mut first, 3 * 64);
    drop(first);
    assert!(ck.join("state.json").exists() && ck.join("model.safetensors").exists() && ck.join("hook").is_dir());
    // The intrinsic return filter travels with the state (two-head mixing is the default).
    let state = std::fs::read_to_string(ck.join("state.json")).unwrap();
    assert!(state.contains("\"int_filter\"") && state.contains("\"format\": 4"), "{state}");
    // No temp or old directories are left next to the checkpoint.
    assert_eq!(std::fs::read_dir(dir.path().join("checkpoints")).unwrap().count(), 1);

    let env = common::env("DoorKey-5x5", 4);
    let mut resumed = Trainer::resume(&ck, env, Box::new(common::CountHook::default())).unwrap();
    assert_eq!((resumed.update_index(), resumed.global_step()), (3, 3 * 64));
    let tail = run(&mut resumed, 6 * 64);
    let joined: Vec<MetricsRecord> = head.into_iter().chain(tail).collect();
    assert_eq!(joined, full);
}

#[test]
fn act_gives_valid_actions_and_greedy_is_deterministic() {
    let mut t = trainer(1);
    let env = common::env("DoorKey-5x5", 3);
    let obs = env.obs().to_owned();
    let g1 = t.act(obs.as_ref(), true).unwrap();
    let g2 = t.act(obs.as_ref(), true).unwrap();
    let s = t.act(obs.as_ref(), false).unwrap();
    assert_eq!(g1, g2);
    assert_eq!(s.len(), 3);
    assert!(s.iter().chain(&g1).all(|&a| (a as usize) < env.action_space().n));
    assert!(t.act(obs.as_ref().slice(0, 5), true).is_err());
}

#[test]
fn mismatched_env_count_is_a_config_error() {
    let env = common::env("Empty-5x5", 2);
    let e = Trainer::new(cfg(0), env, Box::new(common::CountHook::default())).unwrap_err().to_string();
    assert!(e.contains("num_envs"), "{e}");
}

/// Micro-batches (`micro_batch_size` rows per pass, gradients summed) give the minibatch's update
/// up to rounding: the same losses and, after an update, the same weights.
#[test]
fn micro_batches_give_the_whole_minibatch_update() {
    let make = |micro: usize| {
        let c = PpoConfig { micro_batch_size: micro, ..cfg(7) };
        let env = common::env("DoorKey-5x5", 4);
        Trainer::new(c, env, Box::new(common::CountHook::default())).unwrap()
    };
    let (mut whole, mut parts, mut uneven) = (make(0), make(8), make(12));
    let (a, b, c) = (whole.update().unwrap(), parts.update().unwrap(), uneven.update().unwrap());
    for (x, what) in [(&b, "8-row parts"), (&c, "12-row parts")] {
        for (u, v) in [
            (a.policy_loss, x.policy_loss),
            (a.value_loss, x.value_loss),
            (a.entropy, x.entropy),
            (a.approx_kl, x.approx_kl),
            (a.grad_norm, x.grad_norm),
        ] {
            assert!((u - v).abs() <= 1e-5 * u.abs().max(1e-3), "{what}: {u} vs {v}");
        }
    }
    let weights = |t: &Trainer| -> Vec<f32> {
        hire_nn::optim::sorted_vars(&t.agent().varmap)
            .iter()
            .flat_map(|(_, v)| v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap())
            .collect()
    };
    let (wa, wb) = (weights(&whole), weights(&parts));
    let moved = wa.iter().zip(&weights(&make(0))).filter(|(x, y)| x != y).count();
    assert!(moved > wa.len() / 2, "the update moved only {moved} of {} weights", wa.len());
    let worst = wa.iter().zip(&wb).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
    assert!(worst <= 1e-5, "largest weight difference {worst}");
}
