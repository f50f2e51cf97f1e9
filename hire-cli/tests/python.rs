//! Short two-reward runs on the bridged benchmarks (needs `--features python` and the venv from
//! `scripts/setup-python.sh`).
#![cfg(feature = "python")]

use std::process::Command;

fn run(env: &str, extra: &[&str]) -> serde_json::Value {
    let tmp = tempfile::tempdir().unwrap();
    let mut args =
        vec!["run", "S(N,R)", "--env", env, "--steps", "256", "--num-envs", "4", "--quiet", "--threads", "1"];
    args.extend_from_slice(extra);
    let o = Command::new(env!("CARGO_BIN_EXE_hire")).args(&args).current_dir(tmp.path()).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{env}: {err}");
    let line = err.lines().rev().find(|l| l.contains(" -> ")).unwrap();
    let dir = tmp.path().join(line.rsplit(" -> ").next().unwrap());
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn procgen_two_reward_run_finishes() {
    let s = run("procgen:maze", &["--set", "num_steps=32", "--set", "minibatch_size=64"]);
    assert_eq!(s["status"], "complete");
    assert!(s["components"]["ngu"].as_f64().is_some_and(f64::is_finite));
}

#[test]
fn ale_pretrain_then_finetune_finishes() {
    let s = run("ale:Phoenix", &["--pretrain-steps", "256", "--set", "num_steps=32", "--set", "minibatch_size=64"]);
    assert_eq!(s["status"], "complete");
    assert_eq!(s["pretrain_steps"], 256);
    assert_eq!(s["steps"], 512);
}
