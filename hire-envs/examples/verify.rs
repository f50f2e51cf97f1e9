//! Replays reference traces: `cargo run --release -p hire-envs --example verify -- DIR_OR_FILES...`
//! Prints one line per file and exits non-zero if any differs (what `hire env verify` does).

use std::path::{Path, PathBuf};

use hire_envs::minigrid::verify::verify_trace;

fn main() {
    let mut files: Vec<PathBuf> = Vec::new();
    for a in std::env::args().skip(1) {
        let p = Path::new(&a);
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .into_iter()
                .flatten()
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.to_string_lossy().contains(".jsonl"))
                .collect();
            v.sort();
            files.extend(v);
        } else {
            files.push(p.to_path_buf());
        }
    }
    let mut bad = 0;
    for f in &files {
        match verify_trace(f) {
            Ok(r) => {
                bad += usize::from(!r.is_ok());
                println!("{r}");
            }
            Err(e) => {
                bad += 1;
                println!("FAIL {}: {e}", f.display());
            }
        }
    }
    println!("{} files, {bad} failing", files.len());
    std::process::exit(i32::from(bad > 0));
}
