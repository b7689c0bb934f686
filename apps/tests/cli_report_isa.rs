//! `prt report isa`: the CPU's instruction sets side by side, their frames compared.

mod common;

use common::prt;
use sh_core::lanes::Isa;

#[test]
fn the_instruction_sets_render_in_turn_and_the_lanes_builds_agree_bit_for_bit() {
    let lanes = Isa::lanes_to_test();
    if lanes.is_empty() {
        // No AVX2, allowed (and said) by `lanes_to_test`: no lanes build to report.
        return;
    }
    // The lanes builds first (the report holds every other lanes build to the first bit for
    // bit), then the scalar reference (which sums SHEXP logs in another order: compared,
    // not held to the bits).
    let names: Vec<&str> = lanes
        .iter()
        .map(|isa| isa.name())
        .chain(["scalar"])
        .collect();
    let list = names.join(",");
    let (code, out, err) = prt(&["report", "isa", "--rounds", "2", "--isa", &list]);
    assert_eq!(code, 0, "{err}");
    let header = out.lines().nth(1).unwrap_or_default();
    for name in &names {
        assert!(header.contains(name), "no column {name} in\n{out}");
    }
    for stage in [
        "accumulate log",
        "exp",
        "fields (psf)",
        "shade",
        "raster",
        "total",
    ] {
        let row = out
            .lines()
            .find(|l| l.starts_with(stage))
            .unwrap_or_else(|| panic!("no {stage} row in\n{out}"));
        assert_eq!(row.matches("x)").count(), names.len(), "{row}");
    }
    for build in &names[1..names.len() - 1] {
        let line = format!("radiance on {build} against {}: 0 of ", names[0]);
        assert!(out.contains(&line), "no {line:?} in\n{out}");
    }
    let scalar = format!("radiance on scalar against {}: ", names[0]);
    assert!(out.contains(&scalar), "no {scalar:?} in\n{out}");
}

#[test]
fn unknown_instruction_sets_and_no_rounds_are_input_errors() {
    for args in [
        ["report", "isa", "--isa", "sse9"],
        ["report", "isa", "--rounds", "0"],
        ["report", "isa", "--frame", "100000"],
    ] {
        let (code, _, err) = prt(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains("prt: error: --"), "{args:?}: {err}");
    }
}
