//! The coverage method: spheres chosen to cover the mesh *surface* as well as its volume, so
//! thin parts (tails, horns, ears, fingers) get spheres of their own (in the spirit of
//! Coverage Axis, Dou et al. 2022: select medial balls as a set cover of surface samples).
//!
//! Candidates are inscribed balls (center inside, radius its distance to the surface): the
//! fit grid's interior samples, plus, for every surface sample no grid ball can reach, balls
//! at points probed along its normal at a quarter, an eighth and a sixteenth of a grid cell.
//! That is the adaptive sampling where the shape is thinner than the grid: a finger half a
//! cell thick has no grid sample inside, but its probes do. Every candidate also comes one
//! and two reaches larger, so a ball may poke out a little to reach a bulge of the surface.
//! A ball covers the surface samples within `reach` (1.2% of the diagonal) of its surface and
//! the interior grid samples it contains. A lazy greedy picks `count` balls maximising the
//! newly covered surface fraction plus the newly covered interior fraction, minus
//! [`OUTSIDE_WEIGHT`] times the grid samples it puts outside the mesh; then the medial
//! method's common inflation (only upward, so coverage never shrinks). Last, the variational
//! method's coordinate descent refines centers and radii under a surface constraint: no move
//! may leave more than [`REFINE_SURFACE_SLACK`] of the surface samples beyond
//! [`REFINE_REACH`] (or more than the greedy cover did, if that is more), and the descent may
//! give up interior volume down to [`UNCOVERED_VOLUME_ALLOWANCE`] uncovered, in steps down to
//! [`FINEST_STEP`] of a cell, a sphere also shrinking while it slides. So the
//! surface the greedy cover bought is kept to the report's 2% with a margin, and what the
//! cover spent beyond that buys back volume outside the mesh.
//!
//! Measured by `prt report fit` (surface within 2% of the diagonal, outside and uncovered
//! volume; the variational fit beside it): bunny N = 32 0.970 / 0.016 / 0.102 (variational
//! 0.861 / 0.009 / 0.101), N = 64 0.983 / 0.004 / 0.104 (0.927 / 0.012 / 0.067); teapot
//! N = 32 0.976 / 0.010 / 0.102 (0.858 / 0.014 / 0.063), N = 64 0.980 / 0.003 / 0.104 (0.912
//! / 0.014 / 0.048). Before the surface constraint let the refinement trade (the refinement
//! then kept the greedy cover's 1.2% reach and the start's interior coverage) the bunny at
//! N = 32 was 0.967 / 0.035 / 0.071 and the teapot 0.997 / 0.050 / 0.039. The surface is
//! covered at the price of interior volume (and at small N of volume outside): a trade, so
//! it is a method of its own and not the default.

use glam::DVec3;
use rayon::prelude::*;

use crate::fit::{
    candidate_samples, inflate, variational, SampleGrid, Sphere, SurfaceConstraint, SurfaceTerm,
};
use crate::metrics::oriented_surface_samples;
use crate::query::SurfaceQuery;
use crate::Mesh;

/// Surface samples the cover is computed over.
const COVER_SURFACE_SAMPLES: usize = 6000;

/// A surface sample counts as covered within this fraction of the bounding-box diagonal
/// (below the 2% the report asks for, so the inflation and the metric's fresh samples keep a
/// margin).
const REACH: f64 = 0.012;

/// The refinement keeps surface samples within this fraction of the diagonal: the report's
/// 2% less a margin for its fresh samples.
pub const REFINE_REACH: f64 = 0.018;

/// The fraction of the surface samples the refinement may leave beyond [`REFINE_REACH`] (or
/// as many as the greedy cover leaves, if more): what it spends on less volume outside.
pub const REFINE_SURFACE_SLACK: f64 = 0.035;

/// The fraction of the interior the refinement may leave uncovered for less volume outside
/// (the variational fit's own figure on the bunny at N = 32 is 0.10).
pub const UNCOVERED_VOLUME_ALLOWANCE: f64 = 0.10;

/// The refinement's finest step, in grid cells (the variational fit stops at half a cell):
/// measured on the bunny at N = 32 (before the sliding moves), outside 0.023 at half a cell,
/// 0.0175 at an eighth, 0.017 at a sixteenth.
pub const FINEST_STEP: f64 = 0.125;

/// How much a grid sample outside the mesh costs the greedy cover against one covered inside
/// (measured by `prt report fit` with the constrained refinement before it had its sliding
/// moves, outside and surface within 2%: bunny N = 32 at 4: 0.022 and 0.968, at 6: 0.018 and 0.970, at 8: 0.018 and 0.968;
/// but 8 drops the hand at N = 32 from 0.904 to 0.868 and the torus knot from 0.710 to 0.697,
/// and 4 doubles the knot's outside volume).
pub const OUTSIDE_WEIGHT: f64 = 6.0;

/// Fits `count` spheres by the coverage method (see the module docs).
pub(crate) fn cover(
    mesh: &Mesh,
    query: &SurfaceQuery,
    grid: &SampleGrid,
    count: usize,
    seed: u64,
    sweeps: usize,
) -> Vec<Sphere> {
    let (lo, hi) = mesh.bounds().expect("validated meshes are not empty");
    let diagonal = (hi - lo).length();
    let reach = REACH * diagonal;
    let surface = oriented_surface_samples(mesh, COVER_SURFACE_SAMPLES, seed ^ 0xC0FE_A815);
    let inside = grid.inside_count();
    let mut candidates: Vec<Sphere> = candidate_samples(grid, seed)
        .iter()
        .map(|&c| Sphere {
            center: grid.points[c],
            radius: grid.depth[c],
        })
        .collect();
    let reaches = |s: &Sphere, p: DVec3| (p - s.center).length() <= s.radius + reach;
    // Surface samples no grid ball reaches: probe inward for balls of their own.
    let probes: Vec<Sphere> = surface
        .par_iter()
        .filter(|(p, _)| !candidates.iter().any(|s| reaches(s, *p)))
        .filter_map(|(p, n)| {
            [0.25, 0.125, 0.0625]
                .iter()
                .flat_map(|f| [*p - *n * (f * grid.step), *p + *n * (f * grid.step)])
                .filter(|q| query.inside(*q))
                .map(|q| Sphere {
                    center: q,
                    radius: query.distance(q),
                })
                .max_by(|a, b| a.radius.total_cmp(&b.radius))
        })
        .collect();
    candidates.extend(probes);
    // Each ball also at one and two reaches larger: a ball may poke out of the mesh a little
    // to reach a bulge, at the price of outside volume, which the gain charges.
    let grown: Vec<Sphere> = candidates
        .iter()
        .flat_map(|s| {
            [1.0, 2.0].map(|k| Sphere {
                radius: s.radius + k * reach,
                ..*s
            })
        })
        .collect();
    candidates.extend(grown);
    // What each candidate covers: surface samples and interior grid samples.
    let covers: Vec<(Vec<u32>, Vec<u32>, usize)> = candidates
        .par_iter()
        .map(|s| {
            let on_surface = (0..surface.len() as u32)
                .filter(|&k| reaches(s, surface[k as usize].0))
                .collect();
            let interior = grid
                .cells_of(s)
                .filter(|&c| grid.inside[c] && s.contains(grid.points[c]))
                .map(|c| c as u32)
                .collect();
            let outside = grid
                .cells_of(s)
                .filter(|&c| !grid.inside[c] && s.contains(grid.points[c]))
                .count();
            (on_surface, interior, outside)
        })
        .collect();
    let (surface_total, interior_total) = (surface.len().max(1) as f64, inside.max(1) as f64);
    let mut surface_done = vec![false; surface.len()];
    let mut interior_done = vec![false; grid.points.len()];
    let gain = |k: usize, surface_done: &[bool], interior_done: &[bool]| -> f64 {
        let (s, i, outside) = &covers[k];
        let new_surface = s.iter().filter(|&&p| !surface_done[p as usize]).count();
        let new_interior = i.iter().filter(|&&c| !interior_done[c as usize]).count();
        new_surface as f64 / surface_total
            + (new_interior as f64 - OUTSIDE_WEIGHT * *outside as f64) / interior_total
    };
    // Lazy greedy: a gain only shrinks as others are chosen.
    let mut queue: Vec<(f64, usize)> = (0..candidates.len())
        .map(|k| (gain(k, &surface_done, &interior_done), k))
        .collect();
    let mut chosen: Vec<Sphere> = Vec::with_capacity(count);
    while chosen.len() < count {
        let Some(top) = (0..queue.len()).max_by(|&a, &b| {
            queue[a]
                .0
                .total_cmp(&queue[b].0)
                .then(queue[b].1.cmp(&queue[a].1))
        }) else {
            break;
        };
        let (stale, k) = queue[top];
        let fresh = gain(k, &surface_done, &interior_done);
        if fresh < stale {
            queue[top].0 = fresh;
            continue;
        }
        queue.swap_remove(top);
        for &p in &covers[k].0 {
            surface_done[p as usize] = true;
        }
        for &c in &covers[k].1 {
            interior_done[c as usize] = true;
        }
        chosen.push(candidates[k]);
    }
    let start = inflate(grid, chosen, count);
    let constraint = SurfaceConstraint {
        term: SurfaceTerm::new(
            surface.iter().map(|(p, _)| *p).collect(),
            REFINE_REACH * diagonal,
            &start,
            (REFINE_SURFACE_SLACK * surface.len() as f64) as usize,
        ),
        uncovered_volume: (UNCOVERED_VOLUME_ALLOWANCE * inside as f64) as usize,
        finest_step: FINEST_STEP,
    };
    variational(grid, start, sweeps, Some(constraint))
}
