//! `prt bench --quick` on the CPU backend: the matrix's CSV and the printed Pareto front.

mod common;

use common::{prt, temp_dir};

#[test]
fn quick_bench_writes_every_method_and_the_pareto_front() {
    let dir = temp_dir("bench");
    let (code, out, err) = prt(&[
        "bench",
        "--quick",
        "--backends",
        "cpu",
        "--reference-rays",
        "128",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("Pareto front") && out.contains("k = "),
        "{out}"
    );
    let csv = std::fs::read_to_string(dir.join("bench.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..4], &["scene", "series", "size", "vertices"]);
    assert!(header.contains(&"ns_per_pair") && header.contains(&"accumulate_log_ms"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    for method in ["psf", "ol", "hyb", "ps", "accurate", "reference"] {
        assert!(rows.iter().any(|r| r[5] == method), "no {method} rows");
    }
    for order in ["2", "4", "6"] {
        assert!(rows.iter().any(|r| r[6] == order));
    }
    // Every measured cell has finite, non-negative error and time.
    for r in &rows {
        for v in [r[7], r[8], r[9]] {
            let x: f64 = v.parse().unwrap();
            assert!(x.is_finite() && x >= 0.0, "{r:?}");
        }
    }
    let (code, _, err) = prt(&[
        "bench",
        "--backends",
        "metal",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not compiled in"));
}
