//! Products and squares as straight-line code, factored as in Snyder 2006.
//!
//! Every nonzero `G_ijk` (`i <= j <= k`) is attached to one pair of indices it contains:
//! - a triple with a repeated index `{p, p, q}` belongs to the diagonal pair `(p, p)`;
//! - a triple of distinct indices belongs to one of its three pairs, chosen by a greedy set
//!   cover that uses as few pairs as possible.
//!
//! A pair `(p, q)` with attached third indices `S` then costs
//! `t = a_p b_q + a_q b_p` (2), `c_i += G t` (|S|), `ta = sum G a_i`, `tb = sum G b_i` (2|S|),
//! `c_p += ta b_q + tb a_q`, `c_q += ta b_p + tb a_p` (4): `3|S| + 6` multiplies instead of
//! `9|S|`. A diagonal pair costs `3|S| + 3` (plus 1 for `G_ppp`).

use std::collections::BTreeMap;
use std::fmt::Write;

use crate::{header, literal, INLINE_NOTE};
use sh_core::gaunt::unique_entries;
use sh_core::num_coeffs;

/// One pair of input indices and the terms attached to it.
#[derive(Clone, Debug)]
pub struct PairGroup {
    pub p: usize,
    pub q: usize,
    /// Third indices with their Gaunt values.
    pub members: Vec<(usize, f64)>,
    /// `G_ppp` when `p == q` and it is nonzero.
    pub cube: Option<f64>,
}

/// The factored plan of an order's product (or square) and its multiply count.
#[derive(Clone, Debug)]
pub struct ProductPlan {
    /// SH order.
    pub order: usize,
    /// The Gaunt terms grouped by the pair they are factored on.
    pub groups: Vec<PairGroup>,
    /// Multiplies of the emitted code.
    pub multiplies: usize,
}

fn groups(order: usize) -> Vec<PairGroup> {
    let mut diagonal: BTreeMap<usize, PairGroup> = BTreeMap::new();
    let mut distinct: Vec<(usize, usize, usize, f64)> = Vec::new();
    for e in unique_entries(order) {
        let (i, j, k, v) = (e.i as usize, e.j as usize, e.k as usize, e.value);
        let diag = |p: usize| PairGroup {
            p,
            q: p,
            members: vec![],
            cube: None,
        };
        if i == j && j == k {
            diagonal.entry(i).or_insert_with(|| diag(i)).cube = Some(v);
        } else if i == j || j == k {
            let (p, other) = if i == j { (i, k) } else { (j, i) };
            diagonal
                .entry(p)
                .or_insert_with(|| diag(p))
                .members
                .push((other, v));
        } else {
            distinct.push((i, j, k, v));
        }
    }
    // Greedy cover of the distinct triples by pairs.
    let mut by_pair: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for (t, &(i, j, k, _)) in distinct.iter().enumerate() {
        for pair in [(i, j), (i, k), (j, k)] {
            by_pair.entry(pair).or_default().push(t);
        }
    }
    let mut covered = vec![false; distinct.len()];
    let mut pairs = Vec::new();
    loop {
        let best = by_pair
            .iter()
            .map(|(pair, ts)| (ts.iter().filter(|&&t| !covered[t]).count(), *pair))
            .max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)));
        let Some((count, (p, q))) = best else { break };
        if count == 0 {
            break;
        }
        let mut members = Vec::new();
        for &t in &by_pair[&(p, q)] {
            if !covered[t] {
                covered[t] = true;
                let (i, j, k, v) = distinct[t];
                let third = [i, j, k].into_iter().find(|&x| x != p && x != q).unwrap();
                members.push((third, v));
            }
        }
        members.sort_by_key(|m| m.0);
        pairs.push(PairGroup {
            p,
            q,
            members,
            cube: None,
        });
    }
    pairs.sort_by_key(|g| (g.p, g.q));
    let mut all: Vec<PairGroup> = diagonal.into_values().collect();
    all.extend(pairs);
    all.sort_by_key(|g| (g.p, g.q));
    all
}

/// The plan for `a * b` at `order`.
pub fn plan_product(order: usize) -> ProductPlan {
    let groups = groups(order);
    let multiplies = groups
        .iter()
        .map(|g| {
            let s = g.members.len();
            let cube = usize::from(g.cube.is_some());
            if g.p == g.q {
                1 + cube + if s > 0 { 3 * s + 2 } else { 0 }
            } else {
                3 * s + 6
            }
        })
        .sum();
    ProductPlan {
        order,
        groups,
        multiplies,
    }
}

/// The plan for `f * f` at `order` (same groups; symmetric terms computed once).
pub fn plan_square(order: usize) -> ProductPlan {
    let groups = groups(order);
    let multiplies = groups
        .iter()
        .map(|g| {
            let s = g.members.len();
            let cube = usize::from(g.cube.is_some());
            if g.p == g.q {
                1 + cube + if s > 0 { 2 * s + 1 } else { 0 }
            } else {
                2 * s + 3
            }
        })
        .sum();
    ProductPlan {
        order,
        groups,
        multiplies,
    }
}

fn weighted_sum(members: &[(usize, f64)], scale: f64, var: &str) -> String {
    members
        .iter()
        .map(|(i, v)| format!("T::from_f64({}) * {var}[{i}]", literal(v * scale)))
        .collect::<Vec<_>>()
        .join(" + ")
}

/// Emits the function body in two phases: first every pair's temporaries (they depend only
/// on the inputs), then each output once as a single sum. Writing each output once keeps
/// the accumulation out of memory (no read-modify-write chains through store forwarding),
/// which matters once the outputs no longer fit in registers.
fn emit_body(plan: &ProductPlan, square: bool) -> String {
    let n = num_coeffs(plan.order);
    let mut s = String::new();
    let mut terms: Vec<Vec<String>> = vec![Vec::new(); n];
    for (g, group) in plan.groups.iter().enumerate() {
        let (p, q) = (group.p, group.q);
        // Off-diagonal pairs appear twice in the symmetric square: fold the 2 into constants.
        let twice = if square && p != q { 2.0 } else { 1.0 };
        let t = if square || p == q {
            if square {
                format!("f[{p}] * f[{q}]")
            } else {
                format!("a[{p}] * b[{p}]")
            }
        } else {
            format!("a[{p}] * b[{q}] + a[{q}] * b[{p}]")
        };
        writeln!(s, "    let t{g} = {t};").unwrap();
        if let Some(v) = group.cube {
            terms[p].push(format!("T::from_f64({}) * t{g}", literal(v)));
        }
        for (i, v) in &group.members {
            terms[*i].push(format!("T::from_f64({}) * t{g}", literal(v * twice)));
        }
        if group.members.is_empty() {
            continue;
        }
        if square {
            writeln!(
                s,
                "    let ta{g} = {};",
                weighted_sum(&group.members, 2.0, "f")
            )
            .unwrap();
            terms[p].push(format!("ta{g} * f[{q}]"));
            if p != q {
                terms[q].push(format!("ta{g} * f[{p}]"));
            }
        } else {
            writeln!(
                s,
                "    let ta{g} = {};",
                weighted_sum(&group.members, 1.0, "a")
            )
            .unwrap();
            writeln!(
                s,
                "    let tb{g} = {};",
                weighted_sum(&group.members, 1.0, "b")
            )
            .unwrap();
            terms[p].push(format!("ta{g} * b[{q}] + tb{g} * a[{q}]"));
            if p != q {
                terms[q].push(format!("ta{g} * b[{p}] + tb{g} * a[{p}]"));
            }
        }
    }
    for (i, t) in terms.iter().enumerate() {
        let sum = if t.is_empty() {
            "T::ZERO".to_string()
        } else {
            t.join(" + ")
        };
        writeln!(s, "    c[{i}] = {sum};").unwrap();
    }
    s
}

/// The whole function: `product_order{n}(a, b, c)` or, for `square`, `square_order{n}(f, c)`.
pub(crate) fn function(plan: &ProductPlan, square: bool) -> String {
    let (order, n) = (plan.order, num_coeffs(plan.order));
    let (name, what, inputs) = if square {
        ("square", "f * f", format!("f: &[T; {n}]"))
    } else {
        ("product", "a * b", format!("a: &[T; {n}], b: &[T; {n}]"))
    };
    let mut s = String::new();
    writeln!(
        s,
        "\n/// `c = {what}` at order {order}: {} multiplies.",
        plan.multiplies
    )
    .unwrap();
    writeln!(s, "#[inline(always)]").unwrap();
    writeln!(
        s,
        "pub fn {name}_order{order}<T: Arith>({inputs}, c: &mut [T; {n}]) {{"
    )
    .unwrap();
    s.push_str(&emit_body(plan, square));
    writeln!(s, "}}").unwrap();
    s
}

/// Source of `generated/product.rs`.
pub fn product_source() -> String {
    let orders = sh_core::GENERATED_ORDERS;
    let mut out = header(&format!(
        "product: projected SH products and squares, orders {}..={}",
        orders.start(),
        orders.end()
    ));
    out.push_str(INLINE_NOTE);
    out.push_str("use crate::Arith;\n");
    for order in orders {
        out.push_str(&function(&plan_product(order), false));
        out.push_str(&function(&plan_square(order), true));
    }
    out
}
