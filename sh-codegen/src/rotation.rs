//! Rotation band matrices as straight-line code: the Ivanic-Ruedenberg recurrence unrolled
//! with every index known, weights folded in as constants and the Condon-Shortley signs
//! applied at the end. LLVM shares the repeated `P` subexpressions.

use std::fmt::Write;

use crate::{header, literal};
use sh_core::rotation::{block_offset, recurrence_weights, Rotation, BAND1_PERMUTATION};
use sh_core::MAX_ORDER;

/// Name of entry `(a, b)` (offset indices `0..2l+1`) of band `l` in the basis without the
/// Condon-Shortley phase; band 1 entries are the permuted matrix entries `r{a}{b}`.
fn entry(l: usize, a: usize, b: usize) -> String {
    if l == 1 {
        format!("r{a}{b}")
    } else {
        format!("d{l}_{a}_{b}")
    }
}

/// The paper's `P(i, a, n)` for band `l`, as an expression over band `l - 1`.
fn p_expr(l: usize, i: i32, a: i32, n: i32) -> String {
    let li = l as i32;
    let row = (i + 1) as usize;
    let a = (a + li - 1) as usize;
    let last = 2 * l - 2;
    if n == li {
        format!(
            "(r{row}2 * {} - r{row}0 * {})",
            entry(l - 1, a, last),
            entry(l - 1, a, 0)
        )
    } else if n == -li {
        format!(
            "(r{row}2 * {} + r{row}0 * {})",
            entry(l - 1, a, 0),
            entry(l - 1, a, last)
        )
    } else {
        format!("r{row}1 * {}", entry(l - 1, a, (n + li - 1) as usize))
    }
}

fn rotation_function(order: usize) -> String {
    let size_total = block_offset(order);
    let mut s = String::new();
    writeln!(
        s,
        "\n/// Band matrices of order {order} for the rotation `m` (row-major), packed by band."
    )
    .unwrap();
    // Orders 2 and 3 are bands 0..=2 of the one-shot rotation, whose AVX lanes body must
    // inline them (out of line, every register operation would be a call).
    let inline = if order <= 3 {
        "#[inline(always)]"
    } else {
        "#[inline]"
    };
    writeln!(s, "{inline}").unwrap();
    writeln!(s, "pub fn rotation_blocks_order{order}<T: Arith>(m: &[[T; 3]; 3], out: &mut [T; {size_total}]) {{").unwrap();
    for (a, row) in BAND1_PERMUTATION.iter().enumerate() {
        for (b, col) in BAND1_PERMUTATION.iter().enumerate() {
            writeln!(s, "    let r{a}{b} = m[{row}][{col}];").unwrap();
        }
    }
    for l in 2..order {
        let li = l as i32;
        for n in -li..=li {
            for m in -li..=li {
                let [u, v, w] = recurrence_weights(l, m, n);
                let mut terms = Vec::new();
                if m.abs() < li {
                    terms.push(format!(
                        "T::from_f64({}) * {}",
                        literal(u),
                        p_expr(l, 0, m, n)
                    ));
                }
                let v_term = match m {
                    0 => format!("({} + {})", p_expr(l, 1, 1, n), p_expr(l, -1, -1, n)),
                    1 => p_expr(l, 1, 0, n),
                    -1 => p_expr(l, -1, 0, n),
                    m if m > 0 => format!(
                        "({} - {})",
                        p_expr(l, 1, m - 1, n),
                        p_expr(l, -1, -m + 1, n)
                    ),
                    m => format!(
                        "({} + {})",
                        p_expr(l, 1, m + 1, n),
                        p_expr(l, -1, -m - 1, n)
                    ),
                };
                terms.push(format!("T::from_f64({}) * {v_term}", literal(v)));
                if m != 0 && m.abs() < li - 1 {
                    let w_term = if m > 0 {
                        format!(
                            "({} + {})",
                            p_expr(l, 1, m + 1, n),
                            p_expr(l, -1, -m - 1, n)
                        )
                    } else {
                        format!(
                            "({} - {})",
                            p_expr(l, 1, m - 1, n),
                            p_expr(l, -1, -m + 1, n)
                        )
                    };
                    terms.push(format!("T::from_f64({}) * {w_term}", literal(w)));
                }
                let name = entry(l, (m + li) as usize, (n + li) as usize);
                writeln!(s, "    let {name} = {};", terms.join(" + ")).unwrap();
            }
        }
    }
    writeln!(s, "    out[0] = T::from_f64(1.0);").unwrap();
    for l in 1..order {
        let size = 2 * l + 1;
        for a in 0..size {
            for b in 0..size {
                // Conjugation by diag((-1)^m) moves to the Condon-Shortley basis.
                let sign = if (a + b) % 2 == 1 { "-" } else { "" };
                writeln!(
                    s,
                    "    out[{}] = {sign}{};",
                    block_offset(l) + a * size + b,
                    entry(l, a, b)
                )
                .unwrap();
            }
        }
    }
    writeln!(s, "}}").unwrap();
    s
}

/// Band `l` of the quarter turn about `+x` (`D(Rx(90 deg))`, as `Rotation` builds it in f64),
/// and its transpose: the fixed factors of the one-shot z-y-z rotation, written with their
/// zero entries (about half) left out.
fn quarter_turn_functions(rx90: &Rotation<f64>, l: usize) -> String {
    let size = 2 * l + 1;
    let band = rx90.band(l);
    let mut s = String::new();
    for (name, what, transposed) in [
        ("x90", "`out = X f`", false),
        ("x90t", "`out = X^T f`", true),
    ] {
        writeln!(
            s,
            "\n/// {what} for band {l}, `X` the quarter turn about `+x`; `f` and `out` hold \
             the band's {size} coefficients, `m = -{l}..={l}`."
        )
        .unwrap();
        writeln!(s, "#[inline(always)]").unwrap();
        writeln!(
            s,
            "pub fn {name}_band{l}<T: Arith>(f: &[T; {size}], out: &mut [T; {size}]) {{"
        )
        .unwrap();
        for a in 0..size {
            let terms: Vec<String> = (0..size)
                .filter_map(|b| {
                    let v = if transposed {
                        band[b * size + a]
                    } else {
                        band[a * size + b]
                    };
                    (v.abs() > 1e-12).then(|| format!("T::from_f64({}) * f[{b}]", literal(v)))
                })
                .collect();
            writeln!(s, "    out[{a}] = {};", terms.join(" + ")).unwrap();
        }
        writeln!(s, "}}").unwrap();
    }
    s
}

/// Source of `generated/rotation.rs`.
pub fn rotation_source() -> String {
    let mut out = header("rotation: SH rotation band matrices, orders 2..=8");
    out.push_str("use crate::Arith;\n");
    for order in 2..=8 {
        out.push_str(&rotation_function(order));
    }
    let quarter = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];
    let rx90 = Rotation::from_matrix_recurrence(MAX_ORDER, quarter);
    // Bands 1 and 2 of the one-shot rotation come from the matrix directly.
    for l in 3..MAX_ORDER {
        out.push_str(&quarter_turn_functions(&rx90, l));
    }
    out
}
