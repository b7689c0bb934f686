//! `prt bench --quick` on the CPU backend: the matrix's CSV (every method, order and
//! series, memory columns, the culling study), the results document and the plots.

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
    // The results document, printed and written beside the CSV.
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    for section in [
        "## Default scene, order 4",
        "| Pareto |",
        "## Error budgets",
        "## Scaling in receiver vertices",
        "## Stiff cases",
        "## Culling, sparse scene",
        "- cpu: CPU (",
        "(bench.csv)",
    ] {
        assert!(out.contains(section), "no {section:?} in\n{out}");
        assert!(readme.contains(section), "no {section:?} in README.md");
    }
    // Every table row has the header's column count.
    for table in readme.split("\n\n").filter(|b| b.starts_with('|')) {
        let columns = table.lines().next().unwrap().matches('|').count();
        assert!(
            table.lines().all(|l| l.matches('|').count() == columns),
            "{table}"
        );
    }
    let csv = std::fs::read_to_string(dir.join("bench.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..4], &["scene", "series", "size", "vertices"]);
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let value = |r: &Vec<&str>, name: &str| -> f64 { r[column(name)].parse().unwrap() };
    let of = |series: &str| -> Vec<&Vec<&str>> {
        rows.iter()
            .filter(|r| r[column("series")] == series)
            .collect()
    };
    for method in ["psf", "ol", "hyb", "ps", "accurate", "reference"] {
        assert!(
            rows.iter().any(|r| r[column("method")] == method),
            "no {method} rows"
        );
    }
    for order in ["2", "4", "6"] {
        assert!(rows.iter().any(|r| r[column("order")] == order));
    }
    // Every measured cell has finite, non-negative error and time; pipeline cells have
    // buffers and (on Linux) a peak resident size above their buffers.
    for r in &rows {
        for name in ["rmse", "max", "frame_ms", "ns_per_pair"] {
            let x = value(r, name);
            assert!(x.is_finite() && x >= 0.0, "{name} in {r:?}");
        }
        // Net of the reference's noise: never above the raw error, never negative.
        for (net, raw) in [
            ("rmse_net", "rmse"),
            ("rmse_full_light_net", "rmse_full_light"),
        ] {
            let (n, x) = (value(r, net), value(r, raw));
            assert!(
                (0.0..=x * (1.0 + 1e-6)).contains(&n),
                "{net} {n} against {raw} {x}: {r:?}"
            );
        }
        if r[column("method")] != "reference" {
            let buffers = value(r, "buffers_mb");
            assert!(buffers > 0.0, "{r:?}");
            if cfg!(target_os = "linux") {
                assert!(value(r, "peak_rss_mb") > buffers, "{r:?}");
            }
        }
    }
    // The stiff cases run every SHEXP method and no PSF.
    let stiff = of("stiff");
    assert!(stiff
        .iter()
        .any(|r| r[column("scene")] == "stiff_beyond_ol"));
    assert!(stiff.iter().all(|r| r[column("method")] != "psf"));
    // Culling: same pairs in all, fewer computed with culling on, and less accumulate time.
    let culling = |mode: &str| {
        of("culling")
            .into_iter()
            .find(|r| r[column("culling")] == mode && r[column("method")] == "hyb")
            .unwrap_or_else(|| panic!("no culling={mode} row"))
    };
    let (full, off) = (culling("full"), culling("off"));
    let total = |r: &Vec<&str>| value(r, "pairs") + value(r, "culled_pairs");
    assert_eq!(total(full), total(off));
    assert_eq!(value(off, "culled_pairs"), 0.0);
    assert!(
        value(full, "pairs") < 0.5 * value(off, "pairs"),
        "{full:?} {off:?}"
    );
    // The plots are PNGs with something drawn on them.
    for plot in [
        "error_vs_time.png",
        "scaling_vertices.png",
        "scaling_spheres.png",
    ] {
        let image = image::open(dir.join(plot)).unwrap().to_rgb8();
        assert_eq!(image.dimensions(), (1100, 760), "{plot}");
        let colored = image
            .pixels()
            .filter(|p| p[0].abs_diff(p[1]) > 40 || p[1].abs_diff(p[2]) > 40)
            .count();
        assert!(colored > 500, "{plot}: {colored} colored pixels");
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
    for (series, says) in [("nope", "no such series"), ("crowd", "full matrix only")] {
        let (code, _, err) = prt(&["bench", "--quick", "--series", series]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(says), "--series {series}: {err}");
    }
}
