//! The `exp` kernel: every receiver's visibility from its log (semantics:
//! `kernel_contract::kernels`), in two builds:
//!
//! - the scalar path, receiver by receiver with [`sh_exp::methods::exp`]: the reference;
//! - the lanes path ([`sh_exp::lanes::exp_lanes`]): 8 receivers at once, their products and
//!   squarings by the generated code on AVX registers, each lane the scalar operations (so
//!   the same scaling steps), agreeing to f32 rounding. For PS, OL and HYB at orders 2..=6
//!   (the orders with generated products); the accurate exp and orders 7, 8 stay scalar.

use rayon::prelude::*;
use sh_core::lanes::{Isa, LaneMath, Lanes};
use sh_core::num_coeffs;
use sh_exp::lanes::exp_lanes;
use sh_exp::methods::{exp, ExpMethod};
use sh_exp::tables::{HasTables, OlTable};

/// Receivers per parallel task.
const RUN: usize = 256;

/// `N` receivers at a time (a last group of fewer on the scalar path); `COEFFS = order^2`.
#[inline(always)]
fn run_lanes<const N: usize, const COEFFS: usize, M: LaneMath<N>>(
    m: M,
    order: usize,
    method: ExpMethod,
    table: &OlTable<f32>,
    log: &[f32],
    out: &mut [f32],
) {
    for (f, v) in log.chunks(N * COEFFS).zip(out.chunks_mut(N * COEFFS)) {
        if f.len() < N * COEFFS {
            for (f, v) in f.chunks_exact(COEFFS).zip(v.chunks_exact_mut(COEFFS)) {
                exp(order, f, method, v);
            }
            continue;
        }
        // Rows to lanes and back by the instruction set's transposes: element by element, in
        // `from_fn` closures (compiled without the kernel's target features), they took a
        // quarter of the kernel's samples on the 1M-receiver plane.
        let mut rows = [m.splat(0.0); COEFFS];
        m.load_rows(f, COEFFS, &mut rows);
        let mut lanes = [Lanes::splat(0.0); COEFFS];
        for (lane, row) in lanes.iter_mut().zip(&rows) {
            *lane = m.store(*row);
        }
        let mut visibility = [Lanes::splat(0.0); COEFFS];
        exp_lanes(m, &lanes, method, table, &mut visibility);
        for (row, lane) in rows.iter_mut().zip(&visibility) {
            *row = m.load(*lane);
        }
        m.store_rows(&rows, v);
    }
}

/// A run of receivers on the lanes path (orders 2..=6).
#[inline(always)]
fn run_lanes_of<M: LaneMath<8>>(
    m: M,
    order: usize,
    method: ExpMethod,
    log: &[f32],
    out: &mut [f32],
) {
    let table = &f32::tables(order).ol;
    match order {
        2 => run_lanes::<8, 4, _>(m, order, method, table, log, out),
        3 => run_lanes::<8, 9, _>(m, order, method, table, log, out),
        4 => run_lanes::<8, 16, _>(m, order, method, table, log, out),
        5 => run_lanes::<8, 25, _>(m, order, method, table, log, out),
        6 => run_lanes::<8, 36, _>(m, order, method, table, log, out),
        _ => unreachable!("the caller checks the order"),
    }
}

lanes_builds! {
    /// [`run_lanes_of`] on the instruction set `isa`.
    unsafe fn run_on(order: usize, method: ExpMethod, log: &[f32], out: &mut [f32]) => run_lanes_of
}

/// The kernel over every receiver, on `isa` (one this CPU has).
pub(crate) fn exp_all(isa: Isa, order: usize, method: ExpMethod, log: &[f32], out: &mut [f32]) {
    isa.assert_available();
    let n = num_coeffs(order);
    let lanes = isa.has_lanes() && method != ExpMethod::Accurate && (2..=6).contains(&order);
    out.par_chunks_mut(n * RUN)
        .zip(log.par_chunks(n * RUN))
        .for_each(|(v, f)| match lanes {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `isa.assert_available()` passed, and `isa` has lanes.
            true => unsafe { run_on(isa, order, method, f, v) },
            _ => {
                for (v, f) in v.chunks_exact_mut(n).zip(f.chunks_exact(n)) {
                    exp(order, f, method, v);
                }
            }
        });
}
