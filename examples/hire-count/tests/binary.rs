//! The plugin's own `hire` binary sees the plugin's reward next to the built-in ones.

use std::process::Command;

fn hire(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hire-count")).args(args).output().expect("run hire-count");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn list_rewards_shows_the_plugin_and_the_builtins() {
    let (code, out, err) = hire(&["list", "rewards"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.lines().any(|l| l.contains("count") && l.contains("hire-count")), "{out}");
    assert!(out.lines().any(|l| l.contains("ngu")), "{out}");
}

#[test]
fn spec_resolves_the_plugin_reward() {
    let (code, out, err) = hire(&["spec", "C(N,count)"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("C(N,count)"), "{out}");
    assert!(out.contains("visit-count"), "{out}");
}

#[test]
fn unknown_reward_suggests_the_plugin() {
    let (code, _, err) = hire(&["spec", "C(N,cont)"]);
    assert_eq!(code, 2);
    assert!(err.contains("did you mean `count`"), "{err}");
}

#[test]
fn runs_a_spec_that_uses_the_plugin_reward() {
    let tmp = std::env::temp_dir().join(format!("hire-count-test-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_hire-count"))
        .args(["run", "C(N,count)", "--env", "Empty-5x5", "--steps", "512", "--num-envs", "8", "--quiet", "--out"])
        .arg(&tmp)
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .expect("run hire-count");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary = std::fs::read_to_string(tmp.join("Empty-5x5/C(N,count)/seed0/summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&summary).unwrap();
    assert!(v["components"]["count"].as_f64().is_some_and(f64::is_finite), "{v}");
    let _ = std::fs::remove_dir_all(&tmp);
}
