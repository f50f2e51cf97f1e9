//! Module-level tests: registry, configs, finiteness on degenerate rollouts, save/load, learning.
use hire_rewards as _;

use hire_core::{ActionSpace, Device, IntrinsicReward, ObsData, ObsSpace, RewardContext, Rollout, registry};
use hire_rewards::{Icm, IcmConfig, Network, Ngu, NguConfig, Re3, Re3Config, Rnd, RndConfig};

fn ctx(envs: usize, steps: usize) -> RewardContext {
    RewardContext {
        obs_space: ObsSpace::image(7, 7, 3, 10.0),
        action_space: ActionSpace { n: 7 },
        num_envs: envs,
        num_steps: steps,
        seed: 7,
        device: Device::Cpu,
    }
}

/// A deterministic MiniGrid-like rollout; `next_obs[t] == obs[t + 1]` except at episode ends.
fn rollout(envs: usize, steps: usize, seed: u64, constant: Option<u8>) -> Rollout {
    let space = ObsSpace::image(7, 7, 3, 10.0);
    let len = space.len();
    let mut r = Rollout::new(steps, envs, space, ActionSpace { n: 7 });
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 33) as u32
    };
    let frames: Vec<u8> =
        (0..(steps + 1) * envs * len).map(|_| constant.unwrap_or_else(|| (next() % 11) as u8)).collect();
    let (mut obs, mut nobs) = (vec![0u8; steps * envs * len], vec![0u8; steps * envs * len]);
    for k in 0..steps * envs {
        obs[k * len..(k + 1) * len].copy_from_slice(&frames[k * len..(k + 1) * len]);
        nobs[k * len..(k + 1) * len].copy_from_slice(&frames[(k + envs) * len..(k + envs + 1) * len]);
        r.actions[k] = next() % 7;
        let t = k / envs;
        r.episode_start[k] = (t + 3 * (k % envs)).is_multiple_of(5);
    }
    r.obs = ObsData::U8(obs);
    r.next_obs = ObsData::U8(nobs);
    r
}

const NAMES: [&str; 6] = ["ngu", "re3", "icm", "e3b", "pseudocounts", "rnd"];

fn build(name: &str, c: &RewardContext, overrides: serde_json::Value) -> Box<dyn IntrinsicReward> {
    let e = registry::reward(name).unwrap();
    let mut cfg = (e.default_config)();
    hire_core::hybrid::merge_config(name, &mut cfg, &overrides).unwrap();
    (e.build)(c, &cfg).unwrap()
}

#[test]
fn all_six_are_registered_with_codes_and_paper_order() {
    registry::validate().unwrap();
    let got: Vec<(&str, Option<&str>, Option<u8>)> = registry::rewards()
        .iter()
        .filter(|e| e.crate_name == "hire-rewards")
        .map(|e| (e.name, e.code, e.paper_order))
        .collect();
    assert_eq!(
        got,
        vec![
            ("ngu", Some("N"), Some(0)),
            ("re3", Some("R"), Some(1)),
            ("icm", Some("I"), Some(2)),
            ("e3b", Some("E"), Some(3)),
            ("disagreement", None, None),
            ("noveld", None, None),
            ("pseudocounts", None, None),
            ("ride", None, None),
            ("rnd", None, None),
        ]
    );
}

#[test]
fn configs_have_the_section_11_defaults_and_reject_bad_values() {
    let cfg = |n: &str| (registry::reward(n).unwrap().default_config)();
    assert_eq!(cfg("re3")["rwd_norm"], "minmax");
    assert_eq!(cfg("re3")["obs_norm"], "rms");
    assert_eq!(cfg("re3")["k"], 5);
    assert_eq!(cfg("re3")["estimator"], "mean");
    assert_eq!(cfg("icm")["obs_norm"], "none");
    assert_eq!(cfg("e3b")["obs_norm"], "rms");
    assert_eq!(cfg("ngu")["max_reward_scaling"], 5.0);
    for n in NAMES {
        let c = cfg(n);
        assert_eq!(c["weight_init"], "orthogonal", "{n}");
        if n != "re3" {
            assert_eq!(c["batch_size"], 256, "{n}");
            assert_eq!(c["lr"], 1e-3, "{n}");
            assert_eq!(c["update_proportion"], 1.0, "{n}");
        }
    }
    let e = registry::reward("e3b").unwrap();
    let mut bad = (e.default_config)();
    bad["lambda"] = serde_json::json!(-1.0);
    let err = (e.build)(&ctx(2, 2), &bad).err().unwrap().to_string();
    assert!(err.contains("lambda") && !err.contains('\n'), "{err}");
    let mut unknown = (e.default_config)();
    unknown["lamda"] = serde_json::json!(1.0);
    let err = (e.build)(&ctx(2, 2), &unknown).err().unwrap().to_string();
    assert!(err.contains("lamda"), "{err}");
}

#[test]
fn obs_rms_modules_want_the_warmup() {
    let c = ctx(2, 2);
    for (n, wants) in
        [("ngu", true), ("re3", true), ("e3b", true), ("rnd", true), ("icm", false), ("pseudocounts", false)]
    {
        let mut m = build(n, &c, serde_json::json!({"latent": 16}));
        assert_eq!(m.wants_obs_warmup(), wants, "{n}");
        let r = rollout(2, 2, 1, None);
        m.warmup(r.obs.as_ref(), 4).unwrap();
    }
}

#[test]
fn rewards_stay_finite_on_degenerate_rollouts() {
    let cases =
        [(4, 6, None, "random"), (3, 4, Some(0), "all-zero"), (3, 4, Some(10), "constant"), (1, 1, None, "1x1")];
    for n in NAMES {
        for &(envs, steps, constant, what) in &cases {
            let c = ctx(envs, steps);
            let mut m = build(n, &c, serde_json::json!({"latent": 16}));
            for u in 0..2 {
                let mut r = rollout(envs, steps, u, constant);
                r.update = u;
                let out = m.compute(&r).unwrap();
                assert_eq!((out.steps, out.envs), (steps, envs));
                assert!(out.is_finite(), "{n} {what} rollout {u}: {:?}", out.data);
                m.update(&r).unwrap();
            }
        }
    }
}

#[test]
fn save_then_load_restores_identical_rewards() {
    let c = ctx(3, 5);
    for n in NAMES {
        let mut a = build(n, &c, serde_json::json!({"latent": 16}));
        for u in 0..2 {
            let mut r = rollout(3, 5, u, None);
            r.update = u;
            a.compute(&r).unwrap();
            a.update(&r).unwrap();
        }
        let dir = tempfile::tempdir().unwrap();
        a.save(dir.path()).unwrap();
        let mut b = build(n, &c, serde_json::json!({"latent": 16}));
        b.load(dir.path()).unwrap();
        for u in 2..4 {
            let mut r = rollout(3, 5, u, None);
            r.update = u;
            let (ra, rb) = (a.compute(&r).unwrap(), b.compute(&r).unwrap());
            assert_eq!(ra.data, rb.data, "{n} rollout {u}");
            a.update(&r).unwrap();
            b.update(&r).unwrap();
        }
    }
}

/// RE3's ring on MiniGrid-sized observations is saved as the observations that wrote it (147 bytes
/// a row against 512 for an embedding at latent 128), replayed through the frozen encoder on load:
/// the rebuilt ring equals the one saved bit for bit, after the ring has wrapped and while the obs
/// statistics moved under every rollout. A state holding the rows themselves (saved before the
/// log existed) still loads, and the module then goes on saving rows.
#[test]
fn re3_rebuilds_its_ring_from_the_logged_observations() {
    use hire_rewards::common::Memory;
    let c = ctx(3, 5);
    let cfg = Re3Config { net: Network::with_latent(128), storage_size: 12, ..Re3Config::default() };
    let bits = |m: &Re3| -> Vec<Vec<u32>> {
        (0..3).map(|i| m.formula().ring.rows(i).unwrap().iter().map(|v| v.to_bits()).collect()).collect()
    };
    let mut a = Re3::new(&c, cfg.clone()).unwrap();
    // 4 rollouts of 5 steps wrap the 12-slot ring; the write position ends mid-rollout.
    for u in 0..4 {
        a.compute(&rollout(3, 5, u, None)).unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    a.save(dir.path()).unwrap();
    let files: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert!(files.iter().any(|f| f == "ring-log.safetensors"), "{files:?}");
    assert!(!files.iter().any(|f| f == "ring.safetensors"), "{files:?}");
    // The last three rollouts hold the 12 slots' rows (5 + 5 + 2 of 5); the first is forgotten.
    let log = std::fs::metadata(dir.path().join("ring-log.safetensors")).unwrap().len();
    assert!(log < 3 * 5 * 3 * 147 + 1024, "{log} bytes");

    let mut b = Re3::new(&c, cfg.clone()).unwrap();
    b.load(dir.path()).unwrap();
    assert_eq!(bits(&b), bits(&a));
    assert_eq!(b.formula().ring.meta, a.formula().ring.meta);
    for u in 4..7 {
        let r = rollout(3, 5, u, None);
        assert_eq!(a.compute(&r).unwrap().data, b.compute(&r).unwrap().data, "rollout {u}");
    }
    // Saved again after going on, it replays again.
    b.save(dir.path()).unwrap();
    let mut b2 = Re3::new(&c, cfg.clone()).unwrap();
    b2.load(dir.path()).unwrap();
    assert_eq!(bits(&b2), bits(&a));

    // A state with the rows: the adapter's files plus `ring.json` and `ring.safetensors`.
    let old = tempfile::tempdir().unwrap();
    a.save(old.path()).unwrap();
    std::fs::remove_file(old.path().join("ring-log.json")).unwrap();
    std::fs::remove_file(old.path().join("ring-log.safetensors")).unwrap();
    Memory::save(&a.formula().ring, old.path(), &candle_core::Device::Cpu).unwrap();
    let mut d = Re3::new(&c, cfg).unwrap();
    d.load(old.path()).unwrap();
    assert_eq!(bits(&d), bits(&a));
    let again = tempfile::tempdir().unwrap();
    d.save(again.path()).unwrap();
    assert!(again.path().join("ring.safetensors").exists(), "no log to replay: the rows are saved");
    let r = rollout(3, 5, 7, None);
    assert_eq!(a.compute(&r).unwrap().data, d.compute(&r).unwrap().data);
}

/// The forward error is measured in a moving embedding: while the inverse model is still being
/// learnt the features spread out and the error can rise, so the error is compared once the
/// inverse model has converged (then the embedding is nearly still).
#[test]
fn icm_prediction_error_falls_and_inverse_accuracy_rises() {
    let c = ctx(16, 8);
    // The paper's formula: the first-visit gate counts each call's visits, and this test scores one
    // rollout again and again.
    let cfg = IcmConfig { net: Network::with_latent(64), first_visit: false, ..IcmConfig::default() };
    let mut m = Icm::new(&c, cfg).unwrap();
    let r = rollout(16, 8, 3, None);
    let accuracy = |m: &mut Icm| m.update(&r).unwrap().losses.iter().find(|l| l.0 == "inverse_accuracy").unwrap().1;
    let acc0 = accuracy(&mut m);
    for _ in 0..40 {
        accuracy(&mut m);
    }
    let acc = accuracy(&mut m);
    assert!(acc > acc0 + 0.3, "inverse accuracy {acc0} -> {acc}");
    let mid: f32 = m.raw(&r).unwrap().iter().sum();
    for _ in 0..80 {
        m.update(&r).unwrap();
    }
    let last: f32 = m.raw(&r).unwrap().iter().sum();
    assert!(last < 0.7 * mid, "forward error {mid} -> {last}");
}

#[test]
fn rnd_prediction_error_falls() {
    let c = ctx(16, 8);
    let mut m = Rnd::new(&c, RndConfig { net: Network::with_latent(64), ..RndConfig::default() }).unwrap();
    let r = rollout(16, 8, 4, None);
    let first: f32 = m.raw(&r).unwrap().iter().sum();
    for _ in 0..30 {
        m.update(&r).unwrap();
    }
    let last: f32 = m.raw(&r).unwrap().iter().sum();
    assert!(last < 0.5 * first, "distillation error {first} -> {last}");
}

#[test]
fn ngu_is_episodic_times_clipped_lifelong_factor() {
    let c = ctx(4, 6);
    let cfg = NguConfig { net: Network::with_latent(16), ..NguConfig::default() };
    let (mut a, mut b) = (Ngu::new(&c, cfg.clone()).unwrap(), Ngu::new(&c, cfg).unwrap());
    for u in 0..3 {
        let r = rollout(4, 6, u, None);
        let (n, alpha) = a.parts(&r).unwrap();
        let out = b.compute(&r).unwrap();
        assert!(alpha.iter().all(|x| (1.0..=5.0).contains(x)), "{alpha:?}");
        // Above-average errors amplify; later, a trained predictor may leave every error below the
        // running mean (all factors 1).
        if u == 0 {
            assert!(alpha.iter().any(|&x| x > 1.0) && alpha.contains(&1.0), "{alpha:?}");
        }
        for k in 0..out.data.len() {
            assert!((out.data[k] - n.data[k] * alpha[k]).abs() <= 1e-6 * out.data[k].abs().max(1.0));
        }
        a.update(&r).unwrap();
        b.update(&r).unwrap();
    }
}

/// E3B's `zero_first` (the official code's `b = 0` at an episode's first step) pays every episode
/// start nothing and leaves every other bonus as it was: the ellipsoid still takes the first
/// state in, so the later bonuses are the ones without the switch.
#[test]
fn e3b_zero_first_pays_episode_starts_nothing_and_keeps_the_rest() {
    let c = ctx(4, 6);
    let cfg =
        |zero: bool| serde_json::json!({"latent": 16, "rwd_norm": "none", "zero_first": zero, "unit_features": false});
    let (mut plain, mut zeroed) = (build("e3b", &c, cfg(false)), build("e3b", &c, cfg(true)));
    for u in 0..3 {
        let mut r = rollout(4, 6, u, None);
        r.update = u;
        let (a, b) = (plain.compute(&r).unwrap(), zeroed.compute(&r).unwrap());
        for (k, &start) in r.episode_start.iter().enumerate() {
            if start {
                assert_eq!(b.data[k], 0.0, "rollout {u} row {k}");
                // What it drops: the bonus against a fresh ellipsoid, |phi|^2 / lambda.
                assert!(a.data[k] > 0.0, "rollout {u} row {k}: {}", a.data[k]);
            } else {
                assert!((a.data[k] - b.data[k]).abs() <= 1e-6 * a.data[k].abs().max(1.0), "row {k}");
            }
        }
        plain.update(&r).unwrap();
        zeroed.update(&r).unwrap();
    }
}

/// E3B's `unit_features` scores `phi / |phi|`: against the fresh ellipsoid of an episode's first
/// state the bonus is then exactly `1 / lambda`, and no bonus leaves `[0, 1 / lambda]`, whatever
/// the features' own scale (without it, the first state pays `|phi|^2 / lambda`).
#[test]
fn e3b_unit_features_bound_the_bonus_by_one_over_lambda() {
    let c = ctx(4, 6);
    let lambda = 0.1f32;
    let cfg = |unit: bool| serde_json::json!({"latent": 16, "rwd_norm": "none", "lambda": lambda, "unit_features": unit, "zero_first": false});
    let (mut unit, mut raw) = (build("e3b", &c, cfg(true)), build("e3b", &c, cfg(false)));
    for u in 0..3 {
        let mut r = rollout(4, 6, u, None);
        r.update = u;
        let (a, b) = (unit.compute(&r).unwrap(), raw.compute(&r).unwrap());
        for (k, &start) in r.episode_start.iter().enumerate() {
            assert!((0.0..=1.0 / lambda * (1.0 + 1e-4)).contains(&a.data[k]), "rollout {u} row {k}: {}", a.data[k]);
            if start {
                assert!((a.data[k] - 1.0 / lambda).abs() <= 1e-3, "rollout {u} row {k}: {}", a.data[k]);
                assert!((b.data[k] - 1.0 / lambda).abs() > 1e-2, "unnormalised features of unit norm? {}", b.data[k]);
            }
        }
        unit.update(&r).unwrap();
        raw.update(&r).unwrap();
    }
}
