//! The report over a synthetic runs directory.

use std::collections::BTreeMap;
use std::path::Path;

use hire_report::report::{Category, classify, load_runs};
use hire_report::{Normalization, ReportOptions, RunSummary, write_report};

const SPECS: [&str; 9] =
    ["extrinsic", "N", "R", "C(N,R)", "C(N,R,I)", "S(N,R)", "S(0.7*N,0.3*R)", "P(N,R)", "M(N,R,I,E)"];
const ENVS: [&str; 2] = ["MultiRoom-N7-S8", "KeyCorridorS8R5"];

fn dir_name(spec: &str) -> String {
    spec.replace('*', "x")
}

/// Scores make Cycle best and extrinsic worst, with a little seed noise.
fn score(spec: &str, env: usize, seed: u64) -> f64 {
    let base = match classify(spec).0 {
        Category::Extrinsic => 0.0,
        Category::Baseline => 0.2,
        Category::Strategy(c) if c == "C" => 0.8,
        Category::Strategy(_) => 0.5,
    };
    base + 0.01 * seed as f64 + 0.1 * env as f64 + 0.001 * spec.len() as f64
}

fn write_runs(root: &Path) {
    for (ei, env) in ENVS.iter().enumerate() {
        for spec in SPECS {
            for seed in 0..3 {
                let (_, n) = classify(spec);
                let s = RunSummary {
                    spec: spec.into(),
                    env: env.to_string(),
                    seed,
                    steps: 4096,
                    wall_s: 2.0,
                    sps: 2048.0 / (1.0 + n as f64),
                    episodes: 12,
                    return_mean: score(spec, ei, seed),
                    success_rate: 0.5,
                    components: BTreeMap::from([("ngu".to_string(), 0.1)]),
                    status: None,
                    error: None,
                    num_envs: Some(16),
                    threads: None,
                    pretrain_steps: None,
                    finetune_steps: None,
                    extra: BTreeMap::new(),
                };
                s.write(&root.join(env).join(dir_name(spec)).join(format!("seed{seed}")).join("summary.json")).unwrap();
            }
        }
    }
}

fn opts() -> ReportOptions {
    ReportOptions { reps: 200, seed: 1, ..ReportOptions::default() }
}

fn check_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    assert!(bytes.starts_with(&[0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a]), "{}", path.display());
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert!(info.width > 100 && info.height > 100);
    // Not a blank image: something was drawn on the white background.
    assert!(buf.iter().any(|&b| b < 200), "{} is blank", path.display());
}

fn check_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    let t = text.trim_start();
    assert!(t.starts_with("<svg") || t.starts_with("<?xml"), "{}", path.display());
    assert!(t.trim_end().ends_with("</svg>"));
}

fn csv_rows(path: &Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().count() - 1
}

#[test]
fn report_writes_every_table_and_plot() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    write_runs(&runs);
    // A broken summary is reported, not fatal.
    std::fs::create_dir_all(runs.join(ENVS[0]).join("R").join("seed9")).unwrap();
    std::fs::write(runs.join(ENVS[0]).join("R").join("seed9").join("summary.json"), "{not json").unwrap();
    let out = tmp.path().join("report");
    let summary = write_report(&runs, &out, &opts()).unwrap();
    assert_eq!(summary.runs, SPECS.len() * ENVS.len() * 3);
    assert_eq!(summary.envs, 2);
    assert_eq!(summary.candidates, SPECS.len());
    assert!(summary.warnings.iter().any(|w| w.contains("seed9")), "{:?}", summary.warnings);

    for f in &summary.files {
        assert!(f.is_file(), "{}", f.display());
        match f.extension().and_then(|e| e.to_str()) {
            Some("png") => check_png(f),
            Some("svg") => check_svg(f),
            _ => {}
        }
    }
    for name in
        ["strategy-iqm", "quantity-iqm", "quantity-cdf", "sps", "ranking-MultiRoom-N7-S8", "ranking-KeyCorridorS8R5"]
    {
        assert!(out.join("plots").join(format!("{name}.png")).is_file(), "{name}");
        assert!(out.join("plots").join(format!("{name}.svg")).is_file(), "{name}");
    }
    for name in [
        "strategy-iqm",
        "top-candidates",
        "best-candidates",
        "quantity",
        "quantity-by-strategy",
        "sps",
        "ranking-MultiRoom-N7-S8",
    ] {
        assert!(out.join("tables").join(format!("{name}.md")).is_file(), "{name}");
        assert!(out.join("tables").join(format!("{name}.csv")).is_file(), "{name}");
    }
    // One row per candidate, best first: a Cycle candidate.
    let ranking = out.join("tables").join("ranking-MultiRoom-N7-S8.csv");
    assert_eq!(csv_rows(&ranking), SPECS.len());
    let text = std::fs::read_to_string(&ranking).unwrap();
    let first = text.lines().nth(1).unwrap();
    assert!(first.starts_with("1,\"C(N,R,I)\",Cycle,3,"), "{first}");
    assert!(text.lines().last().unwrap().contains("extrinsic"));
    // Strategy table: Extrinsic, Baseline, Summation, Product, Maximum, Cycle.
    let strat = std::fs::read_to_string(out.join("tables").join("strategy-iqm.csv")).unwrap();
    let names: Vec<&str> = strat.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(names, ["Extrinsic", "Baseline", "Summation", "Product", "Maximum", "Cycle"]);
    // Cycle: both envs' top scores normalise near 1; its IQM is the highest.
    let iqm = |row: &str| row.split(',').nth(4).unwrap().parse::<f64>().unwrap();
    let rows: Vec<&str> = strat.lines().skip(1).collect();
    assert!(rows.iter().all(|r| iqm(r) <= iqm(rows[5])));
    assert!(rows.iter().all(|r| iqm(r) >= iqm(rows[0])), "extrinsic is lowest");
    assert!(iqm(rows[0]) < 0.05, "extrinsic sits at the bottom of the min-max range");
    // Top 1 is Cycle in every env.
    let top = std::fs::read_to_string(out.join("tables").join("top-candidates.csv")).unwrap();
    assert_eq!(top.lines().next().unwrap(), "top,Extrinsic,Baseline,Summation,Product,Maximum,Cycle");
    assert_eq!(top.lines().nth(1).unwrap(), "Top 1,0.00%,0.00%,0.00%,0.00%,0.00%,100.00%");
    // Top 5 over 2 envs: 10 slots, 3 Cycle? no: 2 Cycle candidates per env -> 40%.
    assert!(top.lines().nth(2).unwrap().ends_with(",40.00%"), "{top}");
    // Quantity: HIRE-1..4; SPS rows for 0..4 rewards, falling with n.
    assert_eq!(csv_rows(&out.join("tables").join("quantity.csv")), 4);
    let sps = std::fs::read_to_string(out.join("tables").join("sps.csv")).unwrap();
    let means: Vec<f64> = sps.lines().skip(1).map(|l| l.split(',').nth(3).unwrap().parse().unwrap()).collect();
    assert_eq!(means.len(), 5);
    assert!(means.windows(2).all(|w| w[0] > w[1]), "{means:?}");
    let md = std::fs::read_to_string(&summary.report).unwrap();
    for link in [
        "plots/strategy-iqm.png",
        "tables/top-candidates.csv",
        "plots/quantity-cdf.svg",
        "plots/sps.png",
        "plots/ranking-KeyCorridorS8R5.png",
    ] {
        assert!(md.contains(link), "report.md lacks {link}");
    }
    // Same seed, same report.
    let again = write_report(&runs, &tmp.path().join("report2"), &opts()).unwrap();
    assert_eq!(
        std::fs::read_to_string(out.join("tables/strategy-iqm.csv")).unwrap(),
        std::fs::read_to_string(tmp.path().join("report2/tables/strategy-iqm.csv")).unwrap()
    );
    assert_eq!(again.files.len(), summary.files.len());
}

#[test]
fn text_free_plots_and_given_bounds() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    write_runs(&runs);
    let bounds = BTreeMap::from([(ENVS[0].to_string(), (0.0, 2.0))]);
    let o = ReportOptions { plot_text: false, normalization: Normalization::Bounds(bounds), ..opts() };
    let out = tmp.path().join("r");
    let s = write_report(&runs, &out, &o).unwrap();
    assert!(s.font.is_none());
    check_png(&out.join("plots/strategy-iqm.png"));
    check_svg(&out.join("plots/quantity-cdf.svg"));
    assert!(s.warnings.iter().any(|w| w.contains("no normalisation bounds for `KeyCorridorS8R5`")), "{:?}", s.warnings);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("without text"));
    let bad = BTreeMap::from([(ENVS[0].to_string(), (1.0, 1.0))]);
    let e =
        write_report(&runs, &out, &ReportOptions { normalization: Normalization::Bounds(bad), ..opts() }).unwrap_err();
    assert!(e.to_string().contains("lo < hi"), "{e}");
}

#[test]
fn empty_or_missing_dirs_are_errors_and_summaries_round_trip() {
    let tmp = tempfile::tempdir().unwrap();
    let e = write_report(tmp.path(), &tmp.path().join("r"), &opts()).unwrap_err().to_string();
    assert!(e.contains("no readable summary.json"), "{e}");
    assert!(write_report(&tmp.path().join("nope"), &tmp.path().join("r"), &opts()).is_err());
    // null scores (no episode finished) read back as NaN; unknown fields are kept.
    let p = tmp.path().join("e/N/seed0/summary.json");
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(&p, r#"{"spec":"N","env":"e","seed":0,"steps":10,"wall_s":1.0,"sps":10.0,"episodes":0,"return_mean":null,"success_rate":null,"components":{"ngu":null},"git":"abc"}"#).unwrap();
    let (runs, warnings) = load_runs(tmp.path()).unwrap();
    assert!(warnings.is_empty());
    assert!(runs[0].return_mean.is_nan() && runs[0].components["ngu"].is_nan());
    assert_eq!(runs[0].extra["git"], "abc");
    runs[0].write(&p).unwrap();
    let back = RunSummary::read(&p).unwrap();
    assert_eq!(back.extra, runs[0].extra);
    assert!(back.return_mean.is_nan());
    // A report over runs without any finite score still writes, with warnings.
    let s = write_report(tmp.path(), &tmp.path().join("r"), &opts()).unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("no finite return_mean")));
}

#[test]
fn classify_reads_specs_without_the_registry() {
    assert_eq!(classify("extrinsic"), (Category::Extrinsic, 0));
    assert_eq!(classify("re3"), (Category::Baseline, 1));
    assert_eq!(classify("C(N,R,I)"), (Category::Strategy("C".into()), 3));
    assert_eq!(classify("S(0.7*N,0.3*R)"), (Category::Strategy("S".into()), 2));
    assert_eq!(classify("S(C(N,R),I)"), (Category::Strategy("S".into()), 3));
    assert_eq!(classify("maximum(N, E)"), (Category::Strategy("M".into()), 2));
    assert_eq!(classify("HIRE-P4"), (Category::Strategy("P".into()), 4));
    assert_eq!(classify("HIRE-C1"), (Category::Baseline, 1));
}

/// Writes a sample report to $HIRE_REPORT_SAMPLE for a person to look at (no-op otherwise).
#[test]
fn sample_report_for_inspection() {
    let Some(dir) = std::env::var_os("HIRE_REPORT_SAMPLE") else { return };
    let dir = std::path::PathBuf::from(dir);
    write_runs(&dir.join("runs"));
    write_report(&dir.join("runs"), &dir.join("report"), &opts()).unwrap();
}
