//! Learning curves from hand-made `metrics.jsonl` files in a fake sweep directory.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hire_report::stats::{ScoreMatrix, stratified_bootstrap, trim_mean};
use hire_report::{ReportOptions, ReportSummary, RunSummary, write_report};

const ENVS: [&str; 2] = ["EnvA", "EnvB"];
const SPECS: [&str; 4] = ["extrinsic", "N", "C(N,R)", "S(N,R)"];
const SEEDS: u64 = 4;
/// extrinsic, Baseline, Summation, Cycle.
const CATEGORIES: usize = 4;

/// Return at a step: linear in the step (so interpolation is exact), seeds spread unevenly (so
/// the IQM of 4 seeds differs from their mean).
fn ret(spec: &str, env: usize, seed: u64, step: f64) -> f64 {
    let slope = match spec {
        "extrinsic" => 0.1,
        "N" => 0.4,
        "C(N,R)" => 0.9,
        _ => 0.6,
    };
    slope * step / 1000.0 + 0.05 * (seed * seed) as f64 + 0.2 * env as f64
}

/// EnvB's `N` seed 3 logs every 150 steps to 1200; every other run every 100 steps to 1000.
fn steps(spec: &str, env: usize, seed: u64) -> Vec<u64> {
    if env == 1 && spec == "N" && seed == 3 {
        (1..=8).map(|u| 150 * u).collect()
    } else {
        (1..=10).map(|u| 100 * u).collect()
    }
}

fn record(spec: &str, env: usize, seed: u64, u: usize, step: u64, last: bool, explore: bool) -> String {
    let r = ret(spec, env, seed, step as f64);
    // No episode has ended at the first update: null return and success.
    let (r, success) =
        if u == 0 { ("null".to_string(), "null".to_string()) } else { (r.to_string(), r.min(1.0).to_string()) };
    let mut line = format!(
        r#"{{"update":{u},"global_step":{step},"phase":"train","sps":100.0,"episodes":{u},"return_mean":{r},"success_rate":{success},"policy_loss":0.1,"components":[]"#
    );
    // Only Cycle logs exploration (from its 7th update on: the last value counts); extrinsic logs
    // explicit nulls; files from before the fields existed have neither.
    if !explore {
    } else if spec == "C(N,R)" && (u >= 6 || last) {
        write!(
            line,
            r#","explore_cells":{},"explore_states":{},"explore_rooms":{}"#,
            10 + seed,
            20 + 2 * seed,
            2 + seed
        )
        .unwrap();
    } else if spec == "extrinsic" {
        line.push_str(r#","explore_cells":null,"explore_states":null"#);
    }
    line + "}\n"
}

fn run_dir(root: &Path, env: usize, spec: &str, seed: u64) -> PathBuf {
    root.join(ENVS[env]).join(spec).join(format!("seed{seed}"))
}

/// Writes the sweep; returns the malformed run's metrics path.
fn write_sweep(root: &Path, explore: bool) -> PathBuf {
    for (ei, env) in ENVS.iter().enumerate() {
        for spec in SPECS {
            for seed in 0..SEEDS {
                let st = steps(spec, ei, seed);
                let summary = RunSummary {
                    spec: spec.into(),
                    env: env.to_string(),
                    seed,
                    steps: *st.last().unwrap(),
                    wall_s: 1.0,
                    sps: 1000.0,
                    episodes: 9,
                    return_mean: ret(spec, ei, seed, *st.last().unwrap() as f64),
                    success_rate: 0.5,
                    components: BTreeMap::new(),
                    status: None,
                    error: None,
                    num_envs: None,
                    threads: None,
                    pretrain_steps: None,
                    finetune_steps: None,
                    extra: BTreeMap::new(),
                };
                let dir = run_dir(root, ei, spec, seed);
                summary.write(&dir.join("summary.json")).unwrap();
                // EnvB S(N,R) seed 2 has no metrics file: left out of the curves.
                if ei == 1 && spec == "S(N,R)" && seed == 2 {
                    continue;
                }
                let mut text = String::new();
                for (u, &s) in st.iter().enumerate() {
                    text.push_str(&record(spec, ei, seed, u, s, u + 1 == st.len(), explore));
                }
                std::fs::write(dir.join("metrics.jsonl"), text).unwrap();
            }
        }
    }
    // EnvA S(N,R) seed 1: a malformed line 5 and a truncated last line (a writer killed mid-line).
    let bad = run_dir(root, 0, "S(N,R)", 1).join("metrics.jsonl");
    let mut lines: Vec<String> = std::fs::read_to_string(&bad).unwrap().lines().map(String::from).collect();
    lines.insert(4, "{\"update\": oops".into());
    let text = lines.join("\n") + "\n" + r#"{"update":10,"global_step":1100,"return_me"#;
    std::fs::write(&bad, text).unwrap();
    bad
}

fn opts() -> ReportOptions {
    ReportOptions { reps: 200, curve_reps: 300, curve_points: 4, seed: 7, ..ReportOptions::default() }
}

fn report(explore: bool) -> (tempfile::TempDir, ReportSummary, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    write_sweep(&tmp.path().join("runs"), explore);
    let out = tmp.path().join("report");
    let s = write_report(&tmp.path().join("runs"), &out, &opts()).unwrap();
    (tmp, s, out)
}

fn check_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(bytes.starts_with(&[0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a]), "{}", path.display());
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    reader.next_frame(&mut buf).unwrap();
    assert!(buf.iter().any(|&b| b < 200), "{} is blank", path.display());
}

/// The SVG's curve lines: `<polyline>`s drawn 2 px wide (axes and ticks are 1 px), checking
/// that the lines have distinct colours.
fn svg_polylines(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(text.contains("<svg") && text.trim_end().ends_with("</svg>"), "{}", path.display());
    assert!(text.contains("<polygon"), "{}: no band", path.display());
    let lines: Vec<&str> = text
        .split("<polyline")
        .skip(1)
        .map(|p| &p[..p.find('>').unwrap()])
        .filter(|p| p.contains("stroke-width=\"2\""))
        .collect();
    let mut colours: Vec<&str> =
        lines.iter().map(|p| p.split("stroke=\"").nth(1).unwrap().split('"').next().unwrap()).collect();
    colours.sort();
    colours.dedup();
    assert_eq!(colours.len(), lines.len(), "{}: two lines share a colour", path.display());
    lines.len()
}

/// Rows of a curve CSV: (curve, step, runs, mean, iqm, lo, hi).
fn curve_rows(path: &Path) -> Vec<(String, f64, usize, [f64; 4])> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        text.lines().next().unwrap().split(',').skip(1).collect::<Vec<_>>(),
        ["step", "runs", "mean", "iqm", "ci_low", "ci_high"]
    );
    text.lines()
        .skip(1)
        .map(|l| {
            // The name may be quoted (it contains a comma): the numbers are the last six fields.
            let f: Vec<&str> = l.rsplitn(7, ',').collect();
            let num = |i: usize| f[i].parse::<f64>().unwrap();
            (f[6].trim_matches('"').to_string(), num(5), f[4].parse().unwrap(), [num(3), num(2), num(1), num(0)])
        })
        .collect()
}

fn row<'a>(rows: &'a [(String, f64, usize, [f64; 4])], name: &str, step: f64) -> &'a (String, f64, usize, [f64; 4]) {
    rows.iter().find(|r| r.0 == name && r.1 == step).unwrap_or_else(|| panic!("no point {name} at {step}: {rows:?}"))
}

#[test]
fn curve_files_are_valid_png_and_svg_with_one_line_per_candidate() {
    let (_tmp, s, out) = report(true);
    let plots = out.join("plots");
    for env in ENVS {
        for metric in ["return", "success"] {
            let base = plots.join(format!("curves-{env}-{metric}"));
            check_png(&base.with_extension("png"));
            assert_eq!(svg_polylines(&base.with_extension("svg")), SPECS.len(), "{env} {metric}");
            assert!(s.files.contains(&base.with_extension("png")), "{} not listed", base.display());
        }
    }
    check_png(&plots.join("curves-strategy.png"));
    assert_eq!(svg_polylines(&plots.join("curves-strategy.svg")), CATEGORIES);
    let md = std::fs::read_to_string(&s.report).unwrap();
    let curves = &md[md.find("## Learning curves").expect("no Learning curves section")..];
    for link in [
        "plots/curves-strategy.png",
        "plots/curves-EnvA-return.png",
        "plots/curves-EnvB-success.svg",
        "tables/curves-EnvA-return.csv",
    ] {
        assert!(curves.contains(link), "the section lacks {link}");
    }
    assert!(curves.contains(&format!(
        "{} of {} runs",
        ENVS.len() * SPECS.len() * SEEDS as usize - 1,
        ENVS.len() * SPECS.len() * SEEDS as usize
    )));
    // A shared grid of 10 updates is thinned to 4 of them (100, 400, 700, 1000), and a step where
    // no run has a value (100: null returns) is no point.
    let rows = curve_rows(&out.join("tables/curves-EnvA-return.csv"));
    let n_steps: Vec<f64> = rows.iter().filter(|r| r.0 == "N").map(|r| r.1).collect();
    assert_eq!(n_steps, [400.0, 700.0, 1000.0]);
    assert_eq!(rows.len(), 3 * SPECS.len());
    // The run without metrics.jsonl is left out; the malformed one keeps its good records.
    let b = curve_rows(&out.join("tables/curves-EnvB-return.csv"));
    assert_eq!(row(&b, "S(N,R)", 1000.0).2, 3);
    assert_eq!(row(&rows, "S(N,R)", 1000.0).2, 4);
}

#[test]
fn curve_points_match_a_direct_iqm_and_bootstrap() {
    let (_tmp, _s, out) = report(true);
    let o = opts();
    // Per env, one stratum: the 4 seeds of C(N,R) on EnvA at step 400.
    let rows = curve_rows(&out.join("tables/curves-EnvA-return.csv"));
    let v: Vec<f64> = (0..SEEDS).map(|seed| ret("C(N,R)", 0, seed, 400.0)).collect();
    let iqm = trim_mean(&v, 0.25).unwrap();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    assert!((iqm - mean).abs() > 1e-3, "the test needs IQM != mean");
    let m = ScoreMatrix::from_tasks(vec![v]).unwrap();
    let ci = stratified_bootstrap(&m, o.curve_reps, 0.95, o.seed, |m| vec![m.iqm()]).unwrap()[0];
    let (_, _, runs, got) = row(&rows, "C(N,R)", 400.0);
    assert_eq!(*runs, 4);
    for (g, want) in got.iter().zip([mean, iqm, ci.0, ci.1]) {
        assert!((g - want).abs() < 1e-6, "{got:?} vs mean {mean} iqm {iqm} ci {ci:?}");
    }
    assert!(ci.0 < iqm && iqm < ci.1, "a band, not a line: {ci:?}");
    // Runs on different grids (EnvB N seed 3) are interpolated onto 4 whole steps to 1000 (the
    // smallest final step); step 0 has no value.
    let b = curve_rows(&out.join("tables/curves-EnvB-return.csv"));
    let n_steps: Vec<f64> = b.iter().filter(|r| r.0 == "N").map(|r| r.1).collect();
    assert_eq!(n_steps, [333.0, 667.0, 1000.0]);
    let v: Vec<f64> = (0..SEEDS).map(|seed| ret("N", 1, seed, n_steps[1])).collect();
    assert!((row(&b, "N", n_steps[1]).3[1] - trim_mean(&v, 0.25).unwrap()).abs() < 1e-6);

    // Strategy level, stratified over envs: Cycle's normalised return at step 1000, each env
    // min-max normalised over its runs' final scores (as the score tables).
    let strat = curve_rows(&out.join("tables/curves-strategy.csv"));
    let tasks: Vec<Vec<f64>> = (0..ENVS.len())
        .map(|e| {
            let finals: Vec<f64> = SPECS
                .iter()
                .flat_map(|s| (0..SEEDS).map(move |seed| ret(s, e, seed, *steps(s, e, seed).last().unwrap() as f64)))
                .collect();
            let lo = finals.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = finals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (0..SEEDS).map(|seed| (ret("C(N,R)", e, seed, 1000.0) - lo) / (hi - lo)).collect()
        })
        .collect();
    let m = ScoreMatrix::from_tasks(tasks).unwrap();
    let ci = stratified_bootstrap(&m, o.curve_reps, 0.95, o.seed, |m| vec![m.iqm()]).unwrap()[0];
    let (_, _, runs, got) = row(&strat, "Cycle", 1000.0);
    assert_eq!(*runs, 8);
    for (g, want) in got.iter().zip([m.mean(), m.iqm(), ci.0, ci.1]) {
        assert!((g - want).abs() < 1e-6, "Cycle at 1000: {got:?} vs iqm {} ci {ci:?}", m.iqm());
    }
}

#[test]
fn malformed_lines_warn_and_exploration_columns_appear_only_when_logged() {
    let (_tmp, s, out) = report(true);
    let bad = Path::new("EnvA").join("S(N,R)").join("seed1").join("metrics.jsonl");
    let warned = |what: &str| s.warnings.iter().any(|w| w.contains(bad.to_str().unwrap()) && w.contains(what));
    assert!(warned("line 5: malformed"), "{:?}", s.warnings);
    assert!(warned("line 12: truncated last line"), "{:?}", s.warnings);
    assert_eq!(s.warnings.len(), 2, "{:?}", s.warnings);
    let md = std::fs::read_to_string(&s.report).unwrap();
    assert!(md.contains("## Warnings") && md.contains("truncated last line"));
    // Final exploration: mean over seeds of the last value (10 + seed, 20 + 2 seed); n/a elsewhere.
    let ranking = std::fs::read_to_string(out.join("tables/ranking-EnvA.csv")).unwrap();
    assert!(ranking.lines().next().unwrap().ends_with(",explore cells,explore states"), "{ranking}");
    let cycle = ranking.lines().find(|l| l.contains("\"C(N,R)\"")).unwrap();
    assert!(cycle.ends_with(",11.50,23.00"), "{cycle}");
    assert!(ranking.lines().find(|l| l.contains(",extrinsic,")).unwrap().ends_with(",n/a,n/a"), "{ranking}");

    // Old files without the fields: no exploration columns, the rest unchanged.
    let (_tmp, s2, out2) = report(false);
    let old = std::fs::read_to_string(out2.join("tables/ranking-EnvA.csv")).unwrap();
    assert!(!old.contains("explore"), "{old}");
    assert!(out2.join("plots/curves-EnvA-return.png").is_file());
    // Nor cells and rooms figures; with the fields, one per env each (PNG, SVG, CSV) with one
    // line, the only candidate that logs them: at 1000 steps the mean of 10..13 and of 2..5.
    assert!(!out2.join("plots/curves-EnvA-cells.svg").exists());
    assert_eq!(s.files.len(), s2.files.len() + 2 * 3 * ENVS.len());
    for (metric, want) in [("cells", 11.5), ("rooms", 3.5)] {
        assert_eq!(svg_polylines(&out.join(format!("plots/curves-EnvA-{metric}.svg"))), 1, "{metric}");
        let rows = curve_rows(&out.join(format!("tables/curves-EnvA-{metric}.csv")));
        assert!(rows.iter().all(|r| r.0 == "C(N,R)" && r.1 >= 700.0), "{metric}: {rows:?}");
        let (_, _, runs, [mean, iqm, lo, hi]) = row(&rows, "C(N,R)", 1000.0);
        assert_eq!(*runs, 4, "{metric}");
        assert!((mean - want).abs() < 1e-9 && (iqm - want).abs() < 1e-9, "{metric}: {rows:?}");
        assert!(lo < iqm && iqm < hi, "{metric}: {rows:?}");
    }
    let md = std::fs::read_to_string(&s.report).unwrap();
    assert!(md.contains("plots/curves-EnvB-rooms.png"), "the section links the rooms figure");
}

#[test]
fn a_sweep_without_any_metrics_still_reports() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    write_sweep(&runs, false);
    for e in 0..ENVS.len() {
        for spec in SPECS {
            for seed in 0..SEEDS {
                let _ = std::fs::remove_file(run_dir(&runs, e, spec, seed).join("metrics.jsonl"));
            }
        }
    }
    let s = write_report(&runs, &tmp.path().join("r"), &opts()).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert!(!s.files.iter().any(|f| f.to_string_lossy().contains("curves-")));
    assert!(std::fs::read_to_string(&s.report).unwrap().contains("No run has a readable `metrics.jsonl`"));
}

/// Writes a sample sweep and report to $HIRE_REPORT_SAMPLE/curves for a person to look at.
#[test]
fn sample_curves_for_inspection() {
    let Some(dir) = std::env::var_os("HIRE_REPORT_SAMPLE") else { return };
    let dir = PathBuf::from(dir).join("curves");
    write_sweep(&dir.join("runs"), true);
    write_report(&dir.join("runs"), &dir.join("report"), &ReportOptions { curve_points: 100, ..opts() }).unwrap();
}
