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

use crate::{header, literal};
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
    pub order: usize,
    pub groups: Vec<PairGroup>,
    pub multiplies: usize,
}

fn groups(order: usize) -> Vec<PairGroup> {
    let mut diagonal: BTreeMap<usize, PairGroup> = BTreeMap::new();
    let mut distinct: Vec<(usize, usize, usize, f64)> = Vec::new();
    for e in unique_entries(order) {
        let (i, j, k, v) = (e.i as usize, e.j as usize, e.k as usize, e.value);
        let diag = |p: usize| PairGroup { p, q: p, members: vec![], cube: None };
        if i == j && j == k {
            diagonal.entry(i).or_insert_with(|| diag(i)).cube = Some(v);
        } else if i == j || j == k {
            let (p, other) = if i == j { (i, k) } else { (j, i) };
            diagonal.entry(p).or_insert_with(|| diag(p)).members.push((other, v));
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
        pairs.push(PairGroup { p, q, members, cube: None });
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
    ProductPlan { order, groups, multiplies }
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
    ProductPlan { order, groups, multiplies }
}

fn weighted_sum(members: &[(usize, f64)], scale: f64, var: &str) -> String {
    members
        .iter()
        .map(|(i, v)| format!("T::from_f64({}) * {var}[{i}]", literal(v * scale)))
        .collect::<Vec<_>>()
        .join(" + ")
}

fn product_function(plan: &ProductPlan) -> String {
    let (order, n) = (plan.order, num_coeffs(plan.order));
    let mut s = String::new();
    writeln!(s, "\n/// `a * b` at order {order}: {} multiplies.", plan.multiplies).unwrap();
    writeln!(s, "#[inline]").unwrap();
    writeln!(s, "pub fn product_order{order}<T: Real>(a: &[T; {n}], b: &[T; {n}]) -> [T; {n}] {{").unwrap();
    writeln!(s, "    let mut c = [T::ZERO; {n}];").unwrap();
    for g in &plan.groups {
        let (p, q) = (g.p, g.q);
        writeln!(s, "    {{").unwrap();
        if p == q {
            writeln!(s, "        let t = a[{p}] * b[{p}];").unwrap();
        } else {
            writeln!(s, "        let t = a[{p}] * b[{q}] + a[{q}] * b[{p}];").unwrap();
        }
        if let Some(v) = g.cube {
            writeln!(s, "        c[{p}] += T::from_f64({}) * t;", literal(v)).unwrap();
        }
        for (i, v) in &g.members {
            writeln!(s, "        c[{i}] += T::from_f64({}) * t;", literal(*v)).unwrap();
        }
        if !g.members.is_empty() {
            writeln!(s, "        let ta = {};", weighted_sum(&g.members, 1.0, "a")).unwrap();
            writeln!(s, "        let tb = {};", weighted_sum(&g.members, 1.0, "b")).unwrap();
            writeln!(s, "        c[{p}] += ta * b[{q}] + tb * a[{q}];").unwrap();
            if p != q {
                writeln!(s, "        c[{q}] += ta * b[{p}] + tb * a[{p}];").unwrap();
            }
        }
        writeln!(s, "    }}").unwrap();
    }
    writeln!(s, "    c\n}}").unwrap();
    s
}

fn square_function(plan: &ProductPlan) -> String {
    let (order, n) = (plan.order, num_coeffs(plan.order));
    let mut s = String::new();
    writeln!(s, "\n/// `f * f` at order {order}: {} multiplies.", plan.multiplies).unwrap();
    writeln!(s, "#[inline]").unwrap();
    writeln!(s, "pub fn square_order{order}<T: Real>(f: &[T; {n}]) -> [T; {n}] {{").unwrap();
    writeln!(s, "    let mut c = [T::ZERO; {n}];").unwrap();
    for g in &plan.groups {
        let (p, q) = (g.p, g.q);
        // Off-diagonal pairs appear twice in the symmetric sum: fold the 2 into the constants.
        let twice = if p == q { 1.0 } else { 2.0 };
        writeln!(s, "    {{").unwrap();
        writeln!(s, "        let t = f[{p}] * f[{q}];").unwrap();
        if let Some(v) = g.cube {
            writeln!(s, "        c[{p}] += T::from_f64({}) * t;", literal(v)).unwrap();
        }
        for (i, v) in &g.members {
            writeln!(s, "        c[{i}] += T::from_f64({}) * t;", literal(v * twice)).unwrap();
        }
        if !g.members.is_empty() {
            writeln!(s, "        let ta = {};", weighted_sum(&g.members, 2.0, "f")).unwrap();
            writeln!(s, "        c[{p}] += ta * f[{q}];").unwrap();
            if p != q {
                writeln!(s, "        c[{q}] += ta * f[{p}];").unwrap();
            }
        }
        writeln!(s, "    }}").unwrap();
    }
    writeln!(s, "    c\n}}").unwrap();
    s
}

/// Source of `generated/product.rs`.
pub fn product_source() -> String {
    let mut out = header("product: projected SH products and squares, orders 2..=6");
    out.push_str("use crate::Real;\n");
    for order in 2..=6 {
        out.push_str(&product_function(&plan_product(order)));
        out.push_str(&square_function(&plan_square(order)));
    }
    out
}
