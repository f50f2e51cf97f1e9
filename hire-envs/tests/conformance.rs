//! Replays every reference trace of Farama MiniGrid 3.2 (tests/data/minigrid/*.jsonl.gz) in
//! layout mode and in seed mode; fails listing every file that differs.

use std::path::PathBuf;

use hire_envs::minigrid::verify::verify_trace;

#[test]
fn all_reference_traces_replay_in_layout_and_seed_mode() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/minigrid");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("trace directory")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".jsonl.gz"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 62, "expected the 62 reference traces in {}", dir.display());
    let mut failures = Vec::new();
    let mut steps = 0;
    for f in &files {
        match verify_trace(f) {
            Ok(r) => {
                steps += r.steps;
                if !r.is_ok() {
                    failures.push(r.to_string());
                }
            }
            Err(e) => failures.push(format!("FAIL {}: {e}", f.display())),
        }
    }
    assert!(failures.is_empty(), "{} of {} traces differ:\n{}", failures.len(), files.len(), failures.join("\n"));
    assert_eq!(steps, 7008, "all recorded steps were replayed");
}

#[test]
fn a_tampered_trace_reports_the_first_mismatch() {
    use hire_envs::minigrid::trace;
    use hire_envs::minigrid::verify::{ModeOutcome, verify_episodes};
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/minigrid/DoorKey-5x5__seed0__scripted.jsonl.gz");
    let mut eps = trace::load(&p).unwrap();
    assert!(verify_episodes(&p, &eps).is_ok());
    // A reward one ulp off is caught (bit-exact comparison), at its step, in both modes.
    let last = eps[0].steps.len() - 1;
    let r = eps[0].steps[last].reward;
    eps[0].steps[last].reward = f64::from_bits(r.to_bits() + 1);
    let rep = verify_episodes(&p, &eps);
    for m in [&rep.layout, &rep.seed] {
        match m {
            ModeOutcome::Mismatch(m) => assert_eq!((m.step, m.field.as_str()), (last + 1, "reward")),
            other => panic!("expected a reward mismatch, got {other:?}"),
        }
    }
    let line = rep.to_string();
    assert!(line.starts_with("FAIL DoorKey-5x5__seed0__scripted.jsonl.gz") && line.contains("reward"), "{line}");
    // A layout change is caught by seed mode at the reset, and by layout mode in the replay.
    let mut eps = trace::load(&p).unwrap();
    eps[0].reset.grid[3][1] = [6, 2, 0];
    let rep = verify_episodes(&p, &eps);
    assert!(matches!(&rep.seed, ModeOutcome::Mismatch(m) if m.step == 0 && m.field == "grid"), "{rep}");
    assert!(!rep.layout.is_ok());
}

#[test]
fn an_obstacle_outside_the_grid_is_an_error_not_a_panic() {
    use hire_envs::minigrid::trace;
    use hire_envs::minigrid::verify::{ModeOutcome, verify_episodes};
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/minigrid/Dynamic-Obstacles-5x5__seed0__random3.jsonl.gz");
    let mut eps = trace::load(&p).unwrap();
    assert!(verify_episodes(&p, &eps).is_ok());
    // Found by the trace fuzzer: an obstacle moved off the grid used to index past the cells.
    for bad in [[164, 1], [5, 2], [-1, 0]] {
        eps[0].reset.task["obstacles"][0] = serde_json::json!(bad);
        let rep = verify_episodes(&p, &eps);
        match &rep.layout {
            ModeOutcome::Error(e) => assert!(e.contains("outside the 5 x 5 grid"), "{e}"),
            other => panic!("expected an error for obstacle {bad:?}, got {other:?}"),
        }
    }
}
