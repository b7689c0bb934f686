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
//! [`OUTSIDE_WEIGHT`] times the grid samples it puts outside the mesh, and a one-swap local
//! search on the same objective mends its early picks; then the medial method's common
//! inflation (only upward, so coverage never shrinks). Last, the variational
//! method's coordinate descent refines centers and radii under a surface constraint: no move
//! may leave more than [`REFINE_SURFACE_SLACK`] of the surface samples beyond
//! [`REFINE_REACH`] (or more than the greedy cover did, if that is more), and the descent may
//! give up interior volume down to [`UNCOVERED_VOLUME_ALLOWANCE`] uncovered, in steps down to
//! [`FINEST_STEP`] of a cell, a sphere also shrinking while it slides. So the
//! surface the greedy cover bought is kept to the report's 2% with a margin, and what the
//! cover spent beyond that buys back volume outside the mesh. The descent only slides
//! spheres and stops in a local minimum; then spheres are relocated: one at a time, the
//! sphere whose removal costs the least coverage goes to the candidate ball that keeps the
//! same limits with the least volume outside, the descent runs again, and the trial is kept
//! when the volume outside falls (`fit::relocate`, which also gives the trial budget's
//! measurements).
//!
//! Measured by `prt report fit` (surface within 2% of the diagonal, outside and uncovered
//! volume; the variational fit beside it), with the relocation: bunny N = 32 0.964 / 0.0076 /
//! 0.103 (variational 0.861 / 0.0085 / 0.101; before the relocation 0.962 / 0.011 / 0.102), N
//! = 64 0.984 / 0.0017 / 0.096 (before: 0.981 / 0.0019 / 0.100); teapot N = 32 0.976 / 0.0021
//! / 0.103 (0.858 / 0.014 / 0.063; before: 0.978 / 0.005 / 0.100); the torus knot at N = 64
//! 0.999 / 0.015 / 0.32 (before: 0.989 / 0.030 / 0.32); the hand at N = 32 0.894 / 0.105 /
//! 0.198 (before: 0.901 / 0.105 / 0.199). The swap search took the bunny's outside volume at
//! N = 32 from 0.016 to 0.011 (surface 0.970 to 0.962), the teapot's from 0.010 to 0.005 (surface 0.976 to 0.978), the
//! hand's from 0.122 to 0.105 (0.901 both), and at N = 64 every shape's down, its surface
//! within 0.002 of before or higher; at N = 8 and 16 it trades surface for outside volume
//! (bunny N = 8 0.794 / 0.053 to 0.753 / 0.029, teapot N = 16 0.955 / 0.039 to 0.909 /
//! 0.017), still above the variational fit's surface (0.727, 0.839). Swaps that may not give up a surface sample, or
//! only down to the refinement's slack, measured no better at N = 32 (bunny outside 0.017 and
//! 0.016; the latter took the hand to 0.861). Before the surface constraint let the
//! refinement trade (the refinement then kept the greedy cover's 1.2% reach and the start's
//! interior coverage) the bunny at N = 32 was 0.967 / 0.035 / 0.071 and the teapot 0.997 /
//! 0.050 / 0.039. The surface is covered at the price of interior volume (and at small N of
//! volume outside): a trade, so it is a method of its own and not the default.
//!
//! Why the knot and the hand stay below 95% within 2% at N = 32: counting, not the search.
//! The report's knot is a tube of radius `r = 0.25` along a centre line 31.9 long, its
//! diagonal 8.86 (2% is `d = 0.177`). A sphere of radius `R` on the axis reaches the
//! tube's surface within `d` over a length `2 sqrt((R + d)^2 - r^2)`: 0.69 for an inscribed
//! one (`R = r`), so covering the whole tube takes 46 inscribed spheres and 32 of them reach
//! at most 69% (the cover finds 0.706, its spheres poking out a little). Reaching 95% with
//! 32 takes `R >= 0.358` all along the tube, which leaves 0.071 of each sphere's 0.192
//! outside it (`4 pi/3 (R^3 - (R^2 - r^2)^{3/2})` is the part inside): 36% of the knot's
//! volume outside, where N = 64 reaches 0.999 with 0.015. The hand likewise: its palm is a
//! slab 0.24 thick whose two 1 x 1 faces an inscribed ball (`R <= 0.12`) reaches within 2%
//! of the diagonal (about 0.05) over a disc of radius 0.12, so the palm alone takes about
//! 25 balls and each finger (radius 0.08) four or five: about 45 for full coverage without
//! poking out. So at N = 32 both shapes trade surface coverage against volume outside
//! whatever the method; at N = 64 both pass.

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

/// The greedy cover's objective, which [`improve_by_swaps`] raises too: the covered surface
/// fraction plus the covered interior fraction less [`OUTSIDE_WEIGHT`] times the fraction of
/// grid samples put outside the mesh (over the inside count).
#[derive(Clone, Copy, Debug)]
struct Objective {
    surface_total: f64,
    interior_total: f64,
}

impl Objective {
    /// The objective's change when `surface` surface samples and `interior` interior grid
    /// samples become covered and `outside` grid samples outside the mesh are added (each
    /// may be negative).
    fn change(self, surface: f64, interior: f64, outside: f64) -> f64 {
        surface / self.surface_total + (interior - OUTSIDE_WEIGHT * outside) / self.interior_total
    }
}

/// Rounds of [`improve_by_swaps`] per chosen ball, at most.
const SWAP_ROUNDS_PER_BALL: usize = 2;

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
    let objective = Objective {
        surface_total: surface.len().max(1) as f64,
        interior_total: inside.max(1) as f64,
    };
    let mut surface_done = vec![false; surface.len()];
    let mut interior_done = vec![false; grid.points.len()];
    let gain = |k: usize, surface_done: &[bool], interior_done: &[bool]| -> f64 {
        let (s, i, outside) = &covers[k];
        let new_surface = s.iter().filter(|&&p| !surface_done[p as usize]).count();
        let new_interior = i.iter().filter(|&&c| !interior_done[c as usize]).count();
        objective.change(new_surface as f64, new_interior as f64, *outside as f64)
    };
    // Lazy greedy: a gain only shrinks as others are chosen.
    let mut queue: Vec<(f64, usize)> = (0..candidates.len())
        .map(|k| (gain(k, &surface_done, &interior_done), k))
        .collect();
    let mut picked: Vec<usize> = Vec::with_capacity(count);
    while picked.len() < count {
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
        picked.push(k);
    }
    improve_by_swaps(
        &covers,
        &mut picked,
        [surface.len(), grid.points.len()],
        objective,
    );
    let chosen = picked.iter().map(|&k| candidates[k]).collect();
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
        relocation_pool: candidates,
    };
    variational(grid, start, sweeps, Some(constraint))
}

/// One-swap local search after the greedy cover, on the greedy's own objective (the covered
/// surface fraction plus the covered interior fraction less [`OUTSIDE_WEIGHT`] times the
/// outside fraction): each round swaps the chosen ball and the candidate whose exchange gains
/// the most, until no swap gains half a surface sample (within [`SWAP_ROUNDS_PER_BALL`]
/// rounds per ball). A greedy pick made early (a large ball whose volume later picks cover
/// too) can be worth less than what a candidate would now add; the swap finds it, and may
/// give up surface samples for less volume outside where the objective says so. Each round
/// is one pass over the candidates' covers: what a candidate adds where no ball covers,
/// plus, per chosen ball, what only that ball covers (what the candidate takes over if that
/// ball goes).
fn improve_by_swaps(
    covers: &[(Vec<u32>, Vec<u32>, usize)],
    picked: &mut [usize],
    [surface_len, grid_len]: [usize; 2],
    objective: Objective,
) {
    let balls = picked.len();
    for _ in 0..SWAP_ROUNDS_PER_BALL * balls {
        // Per sample, how many chosen balls cover it and, where one does, which.
        let mut surface_count = vec![(0u32, 0u32); surface_len];
        let mut interior_count = vec![(0u32, 0u32); grid_len];
        for (ball, &k) in picked.iter().enumerate() {
            for (samples, counts) in [
                (&covers[k].0, &mut surface_count),
                (&covers[k].1, &mut interior_count),
            ] {
                for &p in samples {
                    let entry = &mut counts[p as usize];
                    *entry = (entry.0 + 1, ball as u32);
                }
            }
        }
        // Per chosen ball, the surface and interior samples only it covers.
        let alone = |counts: &[(u32, u32)], samples: &[u32]| {
            samples
                .iter()
                .filter(|&&p| counts[p as usize].0 == 1)
                .count()
        };
        let only: Vec<(usize, usize)> = picked
            .iter()
            .map(|&k| {
                (
                    alone(&surface_count, &covers[k].0),
                    alone(&interior_count, &covers[k].1),
                )
            })
            .collect();
        let best = (0..covers.len())
            .into_par_iter()
            .filter(|k| !picked.contains(k))
            .filter_map(|k| {
                let (s, i, outside) = &covers[k];
                let (mut surface_gain, mut interior_gain) = (0usize, 0usize);
                let mut takes_over = vec![(0usize, 0usize); balls];
                for &p in s {
                    match surface_count[p as usize] {
                        (0, _) => surface_gain += 1,
                        (1, ball) => takes_over[ball as usize].0 += 1,
                        _ => {}
                    }
                }
                for &c in i {
                    match interior_count[c as usize] {
                        (0, _) => interior_gain += 1,
                        (1, ball) => takes_over[ball as usize].1 += 1,
                        _ => {}
                    }
                }
                (0..balls)
                    .map(|b| {
                        let change = objective.change(
                            (surface_gain + takes_over[b].0) as f64 - only[b].0 as f64,
                            (interior_gain + takes_over[b].1) as f64 - only[b].1 as f64,
                            *outside as f64 - covers[picked[b]].2 as f64,
                        );
                        (change, k, b)
                    })
                    .max_by(|x, y| x.0.total_cmp(&y.0).then(y.2.cmp(&x.2)))
            })
            .max_by(|x, y| x.0.total_cmp(&y.0).then(y.1.cmp(&x.1)));
        match best {
            Some((change, k, ball)) if change > objective.change(0.5, 0.0, 0.0) => picked[ball] = k,
            _ => break,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook case where the greedy cover is not the best: A covers four of six
    /// surface samples, B and C three each, together all six. The greedy takes A and then B
    /// (five samples); one swap of A for C covers all six, and then no swap gains.
    #[test]
    fn a_swap_mends_the_greedy_pick() {
        let surface = |samples: &[u32]| (samples.to_vec(), vec![], 0);
        let covers = [
            surface(&[0, 1, 2, 3]),
            surface(&[0, 1, 4]),
            surface(&[2, 3, 5]),
        ];
        let mut picked = [0, 1];
        let objective = |interior_total| Objective {
            surface_total: 6.0,
            interior_total,
        };
        improve_by_swaps(&covers, &mut picked, [6, 1], objective(1.0));
        assert_eq!(picked, [2, 1]);
        // Volume outside the mesh is charged: a candidate that puts more outside than the
        // surface it would add is not swapped in.
        let covers = [
            surface(&[0, 1, 2, 3]),
            surface(&[0, 1, 4]),
            (vec![2, 3, 5], vec![], 10),
        ];
        let mut picked = [0, 1];
        improve_by_swaps(&covers, &mut picked, [6, 1], objective(100.0));
        assert_eq!(picked, [0, 1]);
    }
}
