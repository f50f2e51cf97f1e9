//! RIDE, Disagreement and NovelD as modules: registry, fusion through `HybridReward`, episodic
//! counts across rollouts, finiteness, save/load.
use hire_rewards as _;

use std::collections::BTreeMap;

use hire_core::fusion::{Fusion, FusionEntry};
use hire_core::{
    ActionSpace, Device, HybridReward, IntrinsicReward, ObsData, ObsSpace, RewardContext, RewardHook, RewardMatrix,
    Rollout, Spec, registry,
};
use hire_rewards::{Network, Ride, RideConfig};

/// This test binary links no fusion crate: a Cycle of its own, `I_t = I^{(t mod n)}_t`.
struct TestCycle;

impl Fusion for TestCycle {
    fn fuse(&self, inputs: &[&RewardMatrix], _weights: &[f32], t0: u64) -> hire_core::Result<RewardMatrix> {
        let (steps, envs) = (inputs[0].steps, inputs[0].envs);
        let mut out = RewardMatrix::zeros(steps, envs);
        for t in 0..steps {
            let src = inputs[((t0 + t as u64) % inputs.len() as u64) as usize];
            for i in 0..envs {
                *out.at_mut(t, i) = src.at(t, i);
            }
        }
        Ok(out)
    }
}

hire_core::inventory::submit! {
    FusionEntry { code: "C", name: "cycle", summary: "test cycle", crate_name: "hire-rewards-tests", takes_weights: false, build: || Box::new(TestCycle) }
}

const NEW: [&str; 3] = ["ride", "disagreement", "noveld"];

fn ctx(envs: usize, steps: usize) -> RewardContext {
    RewardContext {
        obs_space: ObsSpace::image(7, 7, 3, 10.0),
        action_space: ActionSpace { n: 7 },
        num_envs: envs,
        num_steps: steps,
        seed: 11,
        device: Device::Cpu,
    }
}

/// A MiniGrid-like rollout; `next_obs[t] == obs[t + 1]` except at episode ends. Frames are random,
/// or all `constant`.
fn rollout(envs: usize, steps: usize, seed: u64, constant: Option<u8>) -> Rollout {
    rollout_of(envs, steps, seed, constant, None)
}

/// As [`rollout`], with frames drawn from `palette` distinct observations (so states repeat).
fn rollout_of(envs: usize, steps: usize, seed: u64, constant: Option<u8>, palette: Option<u32>) -> Rollout {
    let space = ObsSpace::image(7, 7, 3, 10.0);
    let len = space.len();
    let mut r = Rollout::new(steps, envs, space, ActionSpace { n: 7 });
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 33) as u32
    };
    let mut frames: Vec<u8> =
        (0..(steps + 1) * envs * len).map(|_| constant.unwrap_or_else(|| (next() % 11) as u8)).collect();
    if let Some(p) = palette {
        for f in frames.chunks_exact_mut(len) {
            let id = next() % p;
            f.iter_mut().enumerate().for_each(|(j, v)| *v = ((id as usize * 7 + j) % 11) as u8);
        }
    }
    let n = steps * envs;
    r.obs = ObsData::U8(frames[..n * len].to_vec());
    r.next_obs = ObsData::U8(frames[envs * len..].to_vec());
    for k in 0..n {
        r.actions[k] = next() % 7;
        r.episode_start[k] = (k / envs + 3 * (k % envs)).is_multiple_of(5);
    }
    r.update = seed;
    r.t0 = seed * steps as u64;
    r
}

fn build(name: &str, c: &RewardContext) -> Box<dyn IntrinsicReward> {
    let e = registry::reward(name).unwrap();
    let mut cfg = (e.default_config)();
    hire_core::hybrid::merge_config(name, &mut cfg, &serde_json::json!({"latent": 16})).unwrap();
    (e.build)(c, &cfg).unwrap()
}

#[test]
fn registry_lists_the_new_rewards_by_name_only() {
    registry::validate().unwrap();
    for (name, display) in [("ride", "RIDE"), ("disagreement", "Disagreement"), ("noveld", "NovelD")] {
        let e = registry::reward(name).unwrap();
        assert_eq!(
            (e.name, e.code, e.display, e.paper_order, e.crate_name),
            (name, None, display, None, "hire-rewards")
        );
        assert!(registry::rewards().iter().any(|r| r.name == name));
        assert!(registry::find_reward(&name.to_uppercase()).is_some());
    }
    let cfg = |n: &str| (registry::reward(n).unwrap().default_config)();
    assert_eq!(cfg("noveld")["alpha"], 0.5);
    assert_eq!(cfg("disagreement")["ensemble_size"], 5);
    // RIDE takes ICM's config, less ICM's own `first_visit` gate (on by default; RIDE divides by
    // its own episodic count instead).
    let mut icm = cfg("icm");
    assert_eq!(icm.as_object_mut().unwrap().remove("first_visit"), Some(serde_json::json!(true)));
    assert_eq!(cfg("ride"), icm);
    let e = registry::reward("disagreement").unwrap();
    let mut bad = (e.default_config)();
    bad["ensemble_size"] = serde_json::json!(1);
    let err = (e.build)(&ctx(2, 2), &bad).err().unwrap().to_string();
    assert!(err.contains("ensemble_size"), "{err}");
}

#[test]
fn cycle_of_ngu_ride_noveld_builds_through_hybrid_reward() {
    let spec = Spec::parse("C(N,ride,noveld)").unwrap();
    let c = ctx(4, 6);
    let mut h = HybridReward::build(&spec, &c, &BTreeMap::new()).unwrap();
    assert_eq!(h.component_names(), vec!["ngu", "ride", "noveld"]);
    // Spread over threads (scoring on 3, training on 2), the same hook gives the same bits.
    let mut spread = HybridReward::build(&spec, &c, &BTreeMap::new()).unwrap();
    spread.set_threads(3);
    // The same modules built alone (module k gets seed + 1000 (k + 1)) give the fused rows.
    let mut alone: Vec<Box<dyn IntrinsicReward>> = ["ngu", "ride", "noveld"]
        .iter()
        .enumerate()
        .map(|(k, n)| {
            let mut ck = c.clone();
            ck.seed = c.seed + 1000 * (k as u64 + 1);
            let e = registry::reward(n).unwrap();
            (e.build)(&ck, &(e.default_config)()).unwrap()
        })
        .collect();
    for u in 0..2 {
        let r = rollout(4, 6, u, None);
        let out = h.compute(&r).unwrap();
        h.update(&r).unwrap();
        assert!(out.fused.is_finite());
        assert_eq!(spread.compute(&r).unwrap().fused.data, out.fused.data, "rollout {u}");
        spread.update(&r).unwrap();
        let parts: Vec<RewardMatrix> = alone
            .iter_mut()
            .map(|m| {
                let p = m.compute(&r).unwrap();
                m.update(&r).unwrap();
                p
            })
            .collect();
        for t in 0..6 {
            assert_eq!(out.fused.row(t), parts[(r.t0 as usize + t) % 3].row(t), "rollout {u} row {t}");
        }
    }
}

#[test]
fn rewards_stay_finite_on_constant_rollouts_and_first_steps() {
    let cases = [
        (4, 6, None, "random"),
        (3, 4, Some(0), "all-zero"),
        (3, 4, Some(10), "constant"),
        (1, 1, None, "1x1"),
        (5, 1, None, "one step"),
    ];
    for n in NEW {
        for &(envs, steps, constant, what) in &cases {
            let c = ctx(envs, steps);
            let mut m = build(n, &c);
            for u in 0..3 {
                let mut r = rollout(envs, steps, u, constant);
                // The first step of an episode in every env.
                if what == "one step" || u == 0 {
                    r.episode_start[..envs].fill(true);
                }
                let out = m.compute(&r).unwrap();
                assert_eq!((out.steps, out.envs), (steps, envs));
                assert!(out.is_finite(), "{n} {what} rollout {u}: {:?}", out.data);
                if constant.is_some() && n != "disagreement" {
                    // No movement and no first visits (the state is the episode's start): no reward.
                    assert!(out.data.iter().all(|&v| v == 0.0), "{n} {what}: {:?}", out.data);
                }
                m.update(&r).unwrap();
            }
        }
    }
}

#[test]
fn save_then_load_restores_identical_rewards() {
    let c = ctx(3, 5);
    // Few distinct states, so that the episodic counts matter; episodes run across rollouts.
    let rollout = |envs, steps, u| rollout_of(envs, steps, u, None, Some(3));
    let mut differ = Vec::new();
    for n in NEW {
        let mut a = build(n, &c);
        for u in 0..2 {
            let r = rollout(3, 5, u);
            a.compute(&r).unwrap();
            a.update(&r).unwrap();
        }
        let dir = tempfile::tempdir().unwrap();
        a.save(dir.path()).unwrap();
        let mut b = build(n, &c);
        b.load(dir.path()).unwrap();
        for u in 2..5 {
            let r = rollout(3, 5, u);
            let (ra, rb) = (a.compute(&r).unwrap(), b.compute(&r).unwrap());
            assert!(ra.data.iter().any(|&v| v != 0.0), "{n} rollout {u}");
            let (sa, sb) = (a.update(&r).unwrap(), b.update(&r).unwrap());
            if ra.data != rb.data || format!("{:?}", sa.losses) != format!("{:?}", sb.losses) {
                differ.push(format!("{n} rollout {u}"));
            }
        }
    }
    assert!(differ.is_empty(), "loaded modules differ: {differ:?}");
}

/// RIDE's counts run on across rollouts while an episode lasts and restart with the next one: an
/// env that steps between the same two observations is paid `d / sqrt(N)` for the N-th visit.
#[test]
fn ride_counts_carry_across_rollouts_and_reset_at_episode_starts() {
    let space = ObsSpace::image(7, 7, 3, 10.0);
    let c = ctx(1, 2);
    let mut m = Ride::new(&c, RideConfig { net: Network::with_latent(16), ..Default::default() }).unwrap();
    let (a, b) = (&[1u8; 147][..], &[2u8; 147][..]);
    let make = |obs: [&[u8]; 2], next: [&[u8]; 2], starts: [bool; 2]| {
        let mut r = Rollout::new(2, 1, space.clone(), ActionSpace { n: 7 });
        r.obs = ObsData::U8(obs.concat());
        r.next_obs = ObsData::U8(next.concat());
        r.episode_start = starts.to_vec();
        r
    };
    // a -> b -> a, then b -> a across the rollout boundary, then a new episode a -> b.
    let r1 = m.raw(&make([a, b], [b, a], [true, false])).unwrap();
    let d = r1[0];
    assert!(d > 0.0);
    let r2 = m.raw(&make([a, b], [b, a], [false, false])).unwrap();
    let r3 = m.raw(&make([a, b], [b, a], [true, false])).unwrap();
    let want = [[d, d / 2f32.sqrt()], [d / 2f32.sqrt(), d / 3f32.sqrt()], [d, d / 2f32.sqrt()]];
    for (got, want) in [r1, r2, r3].iter().zip(want) {
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() <= 1e-5 * w, "{got:?} vs {want:?}");
        }
    }
}
