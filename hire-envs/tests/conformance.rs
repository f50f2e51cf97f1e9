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
