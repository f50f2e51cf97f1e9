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
