//! `score_report`: the JSON shape of `hire report --scores`.

use hire_report::score_report;
use hire_report::scores::{parse_reps, parse_taus};
use serde_json::Value;

const INPUT: &str = r#"{"cases": {
  "fixed": {"algorithms": {
    "A": {"tasks": ["t0", "t1", "t2"], "scores": [[0.0, 0.2, 1.5], [0.3, 0.4, 0.8], [0.6, 0.9, 1.0]]},
    "B": {"tasks": ["t0", "t1"], "scores": [[1.0, 1.0], [1.0, 1.0]]}
  }},
  "single": {"algorithms": {"C": {"tasks": ["x"], "scores": [[0.5]]}}}
}}"#;

#[test]
fn output_has_the_documented_shape_and_values() {
    let out = score_report(INPUT, &[50, 200], &[0.0, 0.5, 1.0], 3).unwrap();
    let v: Value = serde_json::from_str(&out).unwrap();
    let a = &v["cases"]["fixed"]["A"];
    let num = |x: &Value| x.as_f64().unwrap();
    assert!((num(&a["point"]["iqm"]) - 0.6).abs() < 1e-12);
    assert!((num(&a["point"]["mean"]) - 1.9 / 3.0).abs() < 1e-12);
    assert!((num(&a["point"]["median"]) - 0.5).abs() < 1e-12);
    assert!((num(&a["point"]["optimality_gap"]) - (1.0 - 5.2 / 9.0)).abs() < 1e-12);
    let profile: Vec<f64> = a["profile"].as_array().unwrap().iter().map(num).collect();
    assert_eq!(profile, vec![8.0 / 9.0, 5.0 / 9.0, 1.0 / 9.0]);
    for reps in ["50", "200"] {
        for stat in ["iqm", "mean", "median", "optimality_gap"] {
            let iv = a["ci"][reps][stat].as_array().unwrap();
            assert_eq!(iv.len(), 2);
            assert!(num(&iv[0]) <= num(&a["point"][stat]) && num(&a["point"][stat]) <= num(&iv[1]), "{reps} {stat}");
        }
    }
    // Scores all at the optimum: gap 0, profile above 1 empty.
    let b = &v["cases"]["fixed"]["B"];
    assert_eq!(num(&b["point"]["optimality_gap"]), 0.0);
    assert_eq!(b["profile"][2].as_f64(), Some(0.0));
    assert_eq!(v["cases"]["single"]["C"]["ci"]["50"]["iqm"][0].as_f64(), Some(0.5));
    // Reproducible with the seed.
    assert_eq!(out, score_report(INPUT, &[50, 200], &[0.0, 0.5, 1.0], 3).unwrap());
}

#[test]
fn bad_input_is_one_clear_error() {
    let ragged = r#"{"cases": {"c": {"algorithms": {"A": {"tasks": ["a", "b"], "scores": [[1.0, 2.0], [1.0]]}}}}}"#;
    let e = score_report(ragged, &[10], &[0.5], 0).unwrap_err().to_string();
    assert!(e.contains("case `c`, algorithm `A`") && e.contains("run 1"), "{e}");
    assert_eq!(e.lines().count(), 1);
    let e = score_report("{\"cases\": 3}", &[10], &[0.5], 0).unwrap_err().to_string();
    assert!(e.contains("scores JSON"), "{e}");
    let empty = r#"{"cases": {"c": {"algorithms": {"A": {"tasks": ["a"], "scores": []}}}}}"#;
    assert!(score_report(empty, &[10], &[0.5], 0).is_err());
    assert!(score_report(INPUT, &[], &[0.5], 0).is_err());
    assert_eq!(parse_reps("2000, 50000").unwrap(), vec![2000, 50000]);
    assert!(parse_reps("0").is_err());
    assert_eq!(parse_taus("0,0.25,1").unwrap(), vec![0.0, 0.25, 1.0]);
    assert!(parse_taus("x").is_err());
}
