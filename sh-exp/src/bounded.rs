//! The ringing-free sphere log: for a cap of half-angle `theta_s`, the zonal function `f` with
//! `f(w) <= 0` in every direction whose SH exp best matches the cap's projected visibility.
//!
//! Why: the projected log of a cap (the classic table) rings, with a positive lobe on the side
//! away from the sphere. A sum of hundreds of such logs makes that lobe large and `exp` blows
//! up (400 crowded spheres: visibility DC 146 where the largest possible is `sqrt(4 pi)`). When
//! every sphere's log is `<= 0` everywhere, so is their sum `F`, the eigenvalues of its product
//! matrix `M_F` (Rayleigh quotients of multiplication by `F`) are `<= 0`, and the accurate
//! `exp(F) = exp(M_F) 1` has norm at most `|1| = sqrt(4 pi)`: bounded for any number of spheres.
//!
//! The fit, per tabulated angle: minimise `|exp(f) - v|^2` (`v` the projected cap visibility,
//! `exp` the accurate zonal exp) plus a quadratic penalty on `max(0, f(t_j))` over 257 polar
//! angles, by Levenberg-Marquardt with a finite-difference Jacobian, raising the penalty weight
//! in four steps; finally `f` is shifted down by its largest remaining positive value on a grid
//! four times as dense, so the constraint holds exactly there. Each angle starts from the
//! solution at the previous angle (warm start), which also keeps the table smooth in `theta_s`.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{DMatrix, DVector};

use crate::logexp::{exp_zonal, SQRT_4PI};
use crate::tables::{SphereLogTable, THETA_INTERVALS};

/// Polar angles at which the fit penalises `f > 0`.
const PENALTY_ANGLES: usize = 257;

/// Polar angles of the final feasibility shift (denser than the penalty grid).
const CHECK_ANGLES: usize = 1025;

/// `y_l0` at polar angle `pi j / (count - 1)`: row `j` evaluates a zonal vector there.
fn zonal_basis(order: usize, count: usize) -> Vec<Vec<f64>> {
    let mut basis = vec![0.0; order * order];
    (0..count)
        .map(|j| {
            let theta = PI * j as f64 / (count - 1) as f64;
            sh_core::eval(order, [theta.sin(), 0.0, theta.cos()], &mut basis);
            (0..order).map(|l| basis[l * (l + 1)]).collect()
        })
        .collect()
}

fn eval_rows<'a>(rows: &'a [Vec<f64>], f: &'a [f64]) -> impl Iterator<Item = f64> + 'a {
    rows.iter()
        .map(move |row| row.iter().zip(f).map(|(a, b)| a * b).sum())
}

/// The residual vector: `exp(f) - target`, then `sqrt(weight) max(0, f(t_j))` per angle.
fn residual(order: usize, f: &[f64], target: &[f64], rows: &[Vec<f64>], weight: f64) -> Vec<f64> {
    let e = exp_zonal(order, f);
    let mut r: Vec<f64> = e.iter().zip(target).map(|(a, b)| a - b).collect();
    let w = weight.sqrt();
    r.extend(eval_rows(rows, f).map(|v| w * v.max(0.0)));
    r
}

fn cost(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// Levenberg-Marquardt on [`residual`] from `f` (in place).
fn minimise(order: usize, f: &mut [f64], target: &[f64], rows: &[Vec<f64>], weight: f64) {
    let mut lambda = 1e-3;
    let mut r = residual(order, f, target, rows, weight);
    let mut c = cost(&r);
    for _ in 0..100 {
        let h = 1e-7;
        let mut jac = DMatrix::<f64>::zeros(r.len(), order);
        for k in 0..order {
            let mut g = f.to_vec();
            g[k] += h;
            let rk = residual(order, &g, target, rows, weight);
            for (i, (a, b)) in rk.iter().zip(&r).enumerate() {
                jac[(i, k)] = (a - b) / h;
            }
        }
        let jt = jac.transpose();
        let jtj = &jt * &jac;
        let jtr = &jt * DVector::from_column_slice(&r);
        let mut improved = false;
        for _ in 0..12 {
            let mut a = jtj.clone();
            for k in 0..order {
                a[(k, k)] += lambda * (1.0 + jtj[(k, k)]);
            }
            let Some(step) = a.lu().solve(&jtr) else {
                lambda *= 10.0;
                continue;
            };
            let trial: Vec<f64> = f.iter().zip(step.iter()).map(|(x, s)| x - s).collect();
            let rt = residual(order, &trial, target, rows, weight);
            let ct = cost(&rt);
            if ct < c {
                let gain = c - ct;
                f.copy_from_slice(&trial);
                r = rt;
                c = ct;
                lambda = (lambda / 3.0).max(1e-12);
                improved = gain > 1e-16 * (1.0 + c);
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
}

/// The sphere log table of bounded logs at `order`, at the same angles as the projected one.
pub fn bounded_table(order: usize) -> SphereLogTable<f64> {
    let angles: Vec<f64> = (0..=THETA_INTERVALS)
        .map(|k| FRAC_PI_2 * k as f64 / THETA_INTERVALS as f64)
        .collect();
    SphereLogTable {
        order,
        values: bounded_logs(order, &angles).concat(),
        // Total occlusion is a constant log, `<= 0` already.
        inside_dc: SphereLogTable::build_inside_dc(order),
    }
}

/// Fits the bounded logs of the caps at `angles` (in increasing order) at `order`, each row
/// `order` zonal coefficients.
pub fn bounded_logs(order: usize, angles: &[f64]) -> Vec<Vec<f64>> {
    let penalty_rows = zonal_basis(order, PENALTY_ANGLES);
    let check_rows = zonal_basis(order, CHECK_ANGLES);
    let mut f = vec![0.0; order];
    angles
        .iter()
        .map(|&theta| {
            let target = sh_core::zonal::cap_visibility(order, theta);
            for weight in [1e2, 1e4, 1e6, 1e8] {
                minimise(order, &mut f, &target, &penalty_rows, weight);
            }
            let highest = eval_rows(&check_rows, &f).fold(0.0f64, f64::max);
            f[0] -= highest * SQRT_4PI;
            f.clone()
        })
        .collect()
}
