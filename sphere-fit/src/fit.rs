//! Fitting `N` spheres to a mesh: the medial method (greedy cover by inscribed balls, then
//! grown to cover, in the spirit of Bradshaw and O'Sullivan 2004) and the variational method
//! (Lloyd-like refinement in the spirit of Wang et al. 2006, started from the medial result).
//!
//! Both work on the same seeded interior samples: points of a jittered grid over the
//! bounding box that the winding number puts inside, each with its distance to the surface.

use glam::DVec3;
use rayon::prelude::*;
use sh_core::sampling::SplitMix64;

use crate::query::SurfaceQuery;
use crate::{FitError, Mesh};

/// A sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Center.
    pub center: DVec3,
    /// Radius.
    pub radius: f64,
}

impl Sphere {
    /// Whether `p` lies inside (or on).
    pub fn contains(&self, p: DVec3) -> bool {
        (p - self.center).length_squared() <= self.radius * self.radius
    }
}

/// Which fitting method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Greedy cover by inscribed balls, then one common inflation.
    Medial,
    /// Medial, then coordinate descent on centers and radii.
    Variational,
    /// Inscribed balls chosen to cover the surface and the volume (thin parts included).
    Coverage,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "medial" => Ok(Method::Medial),
            "variational" => Ok(Method::Variational),
            "coverage" => Ok(Method::Coverage),
            other => Err(format!(
                "unknown fitting method '{other}' (medial, variational, coverage)"
            )),
        }
    }
}

/// Fitting parameters.
#[derive(Clone, Copy, Debug)]
pub struct FitParams {
    /// Grid cells along the longest side of the (padded) bounding box for the samples.
    pub resolution: usize,
    /// Sweeps of the variational refinement.
    pub iterations: usize,
    /// Seed of the sample jitter.
    pub seed: u64,
}

impl Default for FitParams {
    fn default() -> Self {
        Self {
            resolution: 80,
            iterations: 40,
            seed: 1,
        }
    }
}

/// One jittered sample per cell of a grid over the padded bounding box, classified inside or
/// outside by the winding number; inside samples carry their depth (distance to the surface).
pub struct SampleGrid {
    lo: DVec3,
    /// Edge length of a grid cell.
    pub step: f64,
    dims: [usize; 3],
    /// Sample positions.
    pub points: Vec<DVec3>,
    /// Whether each sample lies inside the mesh.
    pub inside: Vec<bool>,
    /// Distance to the surface of inside samples (0 outside).
    pub depth: Vec<f64>,
}

impl SampleGrid {
    /// Samples one jittered point per cell at `resolution` cells along the longest side.
    pub fn new(mesh: &Mesh, query: &SurfaceQuery, resolution: usize, seed: u64) -> Self {
        let (lo, hi) = mesh.bounds().expect("validated meshes are not empty");
        let pad = (hi - lo) * 0.1;
        let (lo, hi) = (lo - pad, hi + pad);
        let step = (hi - lo).max_element() / resolution as f64;
        let d = ((hi - lo) / step).ceil().max(DVec3::ONE);
        let dims = [d.x as usize, d.y as usize, d.z as usize];
        let mut rng = SplitMix64::new(seed);
        let mut points = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let jitter = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform());
                    points.push(lo + (DVec3::new(i as f64, j as f64, k as f64) + jitter) * step);
                }
            }
        }
        let inside = query.inside_many(&points);
        let depth = points
            .par_iter()
            .zip(&inside)
            .map(|(p, &i)| if i { query.distance(*p) } else { 0.0 })
            .collect();
        Self {
            lo,
            step,
            dims,
            points,
            inside,
            depth,
        }
    }

    /// Cell indices whose cells overlap the box `[lo, hi]`.
    fn cells_in(&self, lo: DVec3, hi: DVec3) -> impl Iterator<Item = usize> + '_ {
        let index = |v: f64, axis: usize| {
            (((v - self.lo[axis]) / self.step).floor().max(0.0) as usize).min(self.dims[axis] - 1)
        };
        let (i0, i1) = (index(lo.x, 0), index(hi.x, 0));
        let (j0, j1) = (index(lo.y, 1), index(hi.y, 1));
        let (k0, k1) = (index(lo.z, 2), index(hi.z, 2));
        let dims = self.dims;
        (k0..=k1).flat_map(move |k| {
            (j0..=j1).flat_map(move |j| (i0..=i1).map(move |i| (k * dims[1] + j) * dims[0] + i))
        })
    }

    pub(crate) fn cells_of(&self, s: &Sphere) -> impl Iterator<Item = usize> + '_ {
        let r = DVec3::splat(s.radius);
        self.cells_in(s.center - r, s.center + r)
    }

    /// Whether the sphere's bounding box lies within the grid: the grid cannot see the
    /// outside volume of a sphere beyond it.
    pub(crate) fn holds(&self, s: &Sphere) -> bool {
        let hi = self.lo
            + DVec3::new(
                self.dims[0] as f64,
                self.dims[1] as f64,
                self.dims[2] as f64,
            ) * self.step;
        (s.center - DVec3::splat(s.radius)).cmpge(self.lo).all()
            && (s.center + DVec3::splat(s.radius)).cmple(hi).all()
    }

    /// Samples inside the mesh.
    pub fn inside_count(&self) -> usize {
        self.inside.iter().filter(|&&i| i).count()
    }
}

/// Fits exactly `count` spheres.
pub fn fit(
    mesh: &Mesh,
    count: usize,
    method: Method,
    params: FitParams,
) -> Result<Vec<Sphere>, FitError> {
    if count == 0 {
        return Err(FitError::Parameters(
            "the sphere count must be at least 1".into(),
        ));
    }
    if !(4..=400).contains(&params.resolution) {
        return Err(FitError::Parameters(format!(
            "resolution {} outside 4..=400",
            params.resolution
        )));
    }
    let query = SurfaceQuery::new(mesh);
    let grid = SampleGrid::new(mesh, &query, params.resolution, params.seed);
    if grid.inside_count() < count {
        return Err(FitError::Parameters(format!(
            "only {} interior samples for {count} spheres: is the mesh closed? raise the resolution",
            grid.inside_count()
        )));
    }
    Ok(match method {
        Method::Medial => medial(&grid, count, params.seed),
        Method::Variational => variational(
            &grid,
            medial(&grid, count, params.seed),
            params.iterations,
            None,
        ),
        Method::Coverage => {
            crate::cover::cover(mesh, &query, &grid, count, params.seed, params.iterations)
        }
    })
}

/// At most this many inside samples are candidate ball centers (a seeded subset).
const MAX_CANDIDATES: usize = 3000;

/// The inside samples that may center a ball: all of them, or a seeded subset of
/// `MAX_CANDIDATES`.
pub(crate) fn candidate_samples(grid: &SampleGrid, seed: u64) -> Vec<usize> {
    let inside: Vec<usize> = (0..grid.points.len()).filter(|&c| grid.inside[c]).collect();
    if inside.len() <= MAX_CANDIDATES {
        return inside;
    }
    let mut rng = SplitMix64::new(seed ^ 0x3ED1_A100);
    (0..MAX_CANDIDATES)
        .map(|_| inside[(rng.uniform() * inside.len() as f64) as usize % inside.len()])
        .collect()
}

/// Greedy cover of the inside samples by inscribed balls (center at a sample, radius its
/// depth), then one common radius scale chosen to minimise outside plus uncovered samples.
/// The gain of a ball only shrinks as others are chosen, so the greedy is lazy: stale gains
/// are recomputed only when they reach the top of the queue.
fn medial(grid: &SampleGrid, count: usize, seed: u64) -> Vec<Sphere> {
    let candidates = candidate_samples(grid, seed);
    let ball = |c: usize| Sphere {
        center: grid.points[c],
        radius: grid.depth[c],
    };
    let mut covered = vec![false; grid.points.len()];
    let gain = |c: usize, covered: &[bool]| {
        let b = ball(c);
        grid.cells_of(&b)
            .filter(|&s| grid.inside[s] && !covered[s] && b.contains(grid.points[s]))
            .count()
    };
    let initial: Vec<usize> = candidates.par_iter().map(|&c| gain(c, &covered)).collect();
    let mut queue: std::collections::BinaryHeap<(usize, std::cmp::Reverse<usize>)> = candidates
        .iter()
        .zip(initial)
        .map(|(&c, g)| (g, std::cmp::Reverse(c)))
        .collect();
    let mut chosen: Vec<Sphere> = Vec::with_capacity(count);
    while chosen.len() < count {
        let Some((stale, std::cmp::Reverse(c))) = queue.pop() else {
            break;
        };
        let fresh = gain(c, &covered);
        if fresh < stale {
            queue.push((fresh, std::cmp::Reverse(c)));
            continue;
        }
        let b = ball(c);
        for s in grid.cells_of(&b) {
            covered[s] |= b.contains(grid.points[s]);
        }
        chosen.push(b);
    }
    inflate(grid, chosen, count)
}

/// Completes `chosen` to `count` spheres (splitting the largest) and applies the common
/// radius scale in `[1, 1.6]` that minimises outside plus uncovered grid samples.
pub(crate) fn inflate(grid: &SampleGrid, mut chosen: Vec<Sphere>, count: usize) -> Vec<Sphere> {
    // Fewer distinct candidates than spheres: split the largest until there are `count`.
    while chosen.len() < count {
        let largest = (0..chosen.len())
            .max_by(|&a, &b| chosen[a].radius.total_cmp(&chosen[b].radius))
            .unwrap();
        let s = chosen[largest];
        chosen[largest].radius *= 0.5;
        chosen.push(Sphere {
            center: s.center + DVec3::X * s.radius * 0.5,
            radius: s.radius * 0.5,
        });
    }
    // Inscribed balls leave the thin parts uncovered; a common inflation trades that against
    // volume outside.
    let cost = |scale: f64| {
        let scaled: Vec<Sphere> = chosen
            .iter()
            .map(|s| Sphere {
                radius: s.radius * scale,
                ..*s
            })
            .collect();
        let (outside, uncovered) = Coverage::new(grid, &scaled).counts();
        outside + uncovered
    };
    let scale = (0..=12)
        .map(|k| 1.0 + 0.05 * k as f64)
        .min_by(|a, b| cost(*a).cmp(&cost(*b)))
        .unwrap();
    chosen
        .iter()
        .map(|s| Sphere {
            radius: s.radius * scale,
            ..*s
        })
        .collect()
}

/// How many spheres contain each sample, and the counts the objective needs.
struct Coverage {
    hits: Vec<u32>,
    outside_covered: usize,
    inside_uncovered: usize,
}

impl Coverage {
    fn new(grid: &SampleGrid, spheres: &[Sphere]) -> Self {
        let mut hits = vec![0u32; grid.points.len()];
        for s in spheres {
            for c in grid.cells_of(s) {
                hits[c] += u32::from(s.contains(grid.points[c]));
            }
        }
        let outside_covered = (0..hits.len())
            .filter(|&c| !grid.inside[c] && hits[c] > 0)
            .count();
        let inside_uncovered = (0..hits.len())
            .filter(|&c| grid.inside[c] && hits[c] == 0)
            .count();
        Self {
            hits,
            outside_covered,
            inside_uncovered,
        }
    }

    fn counts(&self) -> (usize, usize) {
        (self.outside_covered, self.inside_uncovered)
    }

    /// Change of (outside covered, inside uncovered) if `old` became `new`, without applying.
    fn delta(&self, grid: &SampleGrid, old: &Sphere, new: &Sphere) -> (i64, i64) {
        let lo = (old.center - DVec3::splat(old.radius)).min(new.center - DVec3::splat(new.radius));
        let hi = (old.center + DVec3::splat(old.radius)).max(new.center + DVec3::splat(new.radius));
        let (mut outside, mut uncovered) = (0i64, 0i64);
        for c in grid.cells_in(lo, hi) {
            let p = grid.points[c];
            let (was, now) = (old.contains(p), new.contains(p));
            if was == now {
                continue;
            }
            let after = self.hits[c] as i64 + if now { 1 } else { -1 };
            let (before_hit, after_hit) = (self.hits[c] > 0, after > 0);
            if before_hit == after_hit {
                continue;
            }
            let change = if after_hit { 1 } else { -1 };
            if grid.inside[c] {
                uncovered -= change;
            } else {
                outside += change;
            }
        }
        (outside, uncovered)
    }

    /// Moves `old` to `new`; `(outside, uncovered)` is their [`Coverage::delta`].
    fn apply(
        &mut self,
        grid: &SampleGrid,
        old: &Sphere,
        new: &Sphere,
        (outside, uncovered): (i64, i64),
    ) {
        self.outside_covered = (self.outside_covered as i64 + outside) as usize;
        self.inside_uncovered = (self.inside_uncovered as i64 + uncovered) as usize;
        for c in grid.cells_of(old) {
            self.hits[c] -= u32::from(old.contains(grid.points[c]));
        }
        for c in grid.cells_of(new) {
            self.hits[c] += u32::from(new.contains(grid.points[c]));
        }
    }
}

/// What the coverage method's refinement must keep and may spend: surface samples to keep
/// covered, interior volume it may give up for less volume outside, and how fine its steps go.
pub(crate) struct SurfaceConstraint {
    pub(crate) term: SurfaceTerm,
    /// Interior grid samples the refinement may leave uncovered (it may always keep the
    /// start's count).
    pub(crate) uncovered_volume: usize,
    /// The finest step of centers and radii, in grid cells.
    pub(crate) finest_step: f64,
}

/// Surface samples a refinement must keep covered: a sample counts as covered while some
/// sphere's surface lies within `reach` of it (inside a sphere or just beyond it), and at
/// most `limit` samples may be left uncovered.
pub(crate) struct SurfaceTerm {
    points: Vec<DVec3>,
    reach: f64,
    hits: Vec<u32>,
    uncovered: usize,
    limit: usize,
}

impl SurfaceTerm {
    /// The term over `points` for `spheres`, which may leave `allowed` samples uncovered or
    /// as many as `spheres` already do, whichever is more.
    pub(crate) fn new(points: Vec<DVec3>, reach: f64, spheres: &[Sphere], allowed: usize) -> Self {
        let hits: Vec<u32> = points
            .iter()
            .map(|&p| {
                spheres
                    .iter()
                    .filter(|s| Self::reaches(reach, s, p))
                    .count() as u32
            })
            .collect();
        let uncovered = hits.iter().filter(|&&h| h == 0).count();
        Self {
            points,
            reach,
            hits,
            uncovered,
            limit: uncovered.max(allowed),
        }
    }

    fn reaches(reach: f64, s: &Sphere, p: DVec3) -> bool {
        (p - s.center).length_squared() <= (s.radius + reach) * (s.radius + reach)
    }

    /// The samples a sphere moving within `[lo, hi]` (padded by the reach) may change.
    fn near(&self, lo: DVec3, hi: DVec3) -> Vec<u32> {
        let (lo, hi) = (lo - DVec3::splat(self.reach), hi + DVec3::splat(self.reach));
        (0..self.points.len() as u32)
            .filter(|&k| {
                let p = self.points[k as usize];
                p.cmpge(lo).all() && p.cmple(hi).all()
            })
            .collect()
    }

    /// Change of the uncovered count if `old` became `new`, over the samples `near` them.
    fn delta(&self, near: &[u32], old: &Sphere, new: &Sphere) -> i64 {
        near.iter()
            .map(|&k| {
                let p = self.points[k as usize];
                let (was, now) = (
                    Self::reaches(self.reach, old, p),
                    Self::reaches(self.reach, new, p),
                );
                let hits = self.hits[k as usize];
                match (was, now) {
                    (true, false) if hits == 1 => 1,
                    (false, true) if hits == 0 => -1,
                    _ => 0,
                }
            })
            .sum()
    }

    fn apply(&mut self, near: &[u32], old: &Sphere, new: &Sphere, delta: i64) {
        self.uncovered = (self.uncovered as i64 + delta) as usize;
        for &k in near {
            let p = self.points[k as usize];
            self.hits[k as usize] -= u32::from(Self::reaches(self.reach, old, p));
            self.hits[k as usize] += u32::from(Self::reaches(self.reach, new, p));
        }
    }
}

/// Under a surface constraint, a sphere may also shrink by these fractions of the step while
/// its center moves as far along an axis: a sphere that pokes out to reach the surface keeps
/// its reach on one side while it draws in on the other, which no move along one coordinate
/// does. Measured by `prt report fit`, outside volume at the same surface coverage: half a
/// step alone took the bunny at N = 64 from 0.0060 to 0.0043, the torus knot from 0.053 to
/// 0.040 and the hand from 0.084 to 0.076; a quarter step beside it then the bunny at N = 32
/// from 0.0168 to 0.0159, the teapot from 0.0130 to 0.0104 and the knot to 0.0315 (a whole
/// step instead of half: the bunny at 32 worse, 0.019).
const SLIDES: [f64; 2] = [0.5, 0.25];

/// Variational refinement by coordinate descent on every sphere's center and radius, in two
/// phases, never letting the outside volume exceed the start's:
/// 1. lower outside plus uncovered volume together;
/// 2. then spend the coverage gained in phase 1 on less outside volume: lower the outside
///    volume while the uncovered volume stays within the start's (Wang et al.'s objective:
///    least volume outside while the mesh stays covered).
///
/// With a [`SurfaceConstraint`] (the coverage method), no move may leave more surface samples
/// uncovered than its term allows, the uncovered volume may grow to its allowance (the
/// surface, not the volume, is what that method keeps), and a sphere may also shrink while it
/// slides.
///
/// Step sizes start at two grid cells and halve when a sweep finds no improvement, down to
/// half a cell (the constraint's finest step where given).
pub(crate) fn variational(
    grid: &SampleGrid,
    start: Vec<Sphere>,
    sweeps: usize,
    constraint: Option<SurfaceConstraint>,
) -> Vec<Sphere> {
    let mut spheres = start;
    let mut coverage = Coverage::new(grid, &spheres);
    let start_uncovered = coverage.inside_uncovered as i64;
    let outside_limit = coverage.outside_covered as i64;
    // Under a surface constraint a sphere may also shrink while it slides ([`SLIDES`]).
    let (mut surface, allowance, finest_step, slides): (_, _, _, &[f64]) = match constraint {
        Some(c) => (
            Some(c.term),
            c.uncovered_volume as i64,
            c.finest_step,
            &SLIDES,
        ),
        None => (None, 0, 0.5, &[]),
    };
    let surface_limit = surface.as_ref().map_or(0, |t| t.limit as i64);
    for phase in [Phase::Both, Phase::Outside] {
        let uncovered_limit = phase.uncovered_limit(start_uncovered).max(allowance);
        let mut h = grid.step * 2.0;
        for _ in 0..sweeps {
            let mut improved = false;
            for sphere in spheres.iter_mut() {
                let old = *sphere;
                let shifts = [
                    DVec3::X,
                    -DVec3::X,
                    DVec3::Y,
                    -DVec3::Y,
                    DVec3::Z,
                    -DVec3::Z,
                ];
                let candidates = shifts
                    .map(|d| Sphere {
                        center: old.center + d * h,
                        radius: old.radius,
                    })
                    .into_iter()
                    .chain([old.radius - h, old.radius + h].map(|r| Sphere {
                        center: old.center,
                        radius: r.max(grid.step * 0.25),
                    }))
                    .chain(slides.iter().flat_map(|f| {
                        shifts.map(|d| Sphere {
                            center: old.center + d * (f * h),
                            radius: (old.radius - f * h).max(grid.step * 0.25),
                        })
                    }));
                let reach = DVec3::splat(old.radius + 2.0 * h);
                let near = surface
                    .as_ref()
                    .map(|t| t.near(old.center - reach, old.center + reach));
                let surface_delta = |new: &Sphere| match (&surface, &near) {
                    (Some(t), Some(near)) => t.delta(near, &old, new),
                    _ => 0,
                };
                let best = candidates
                    .map(|new| (coverage.delta(grid, &old, &new), surface_delta(&new), new))
                    .filter(|(_, _, new)| {
                        grid.holds(new) || (!grid.holds(&old) && new.radius < old.radius)
                    })
                    .filter(|((dout, du), ds, _)| {
                        coverage.inside_uncovered as i64 + du <= uncovered_limit
                            && coverage.outside_covered as i64 + dout <= outside_limit
                            && surface
                                .as_ref()
                                .is_none_or(|t| t.uncovered as i64 + ds <= surface_limit)
                    })
                    .map(|(delta, ds, new)| (phase.gain(delta.0, delta.1), delta, ds, new))
                    .min_by_key(|(gain, _, _, _)| *gain);
                if let Some((gain, delta, ds, new)) = best {
                    if gain < (0, 0) {
                        coverage.apply(grid, &old, &new, delta);
                        if let (Some(t), Some(near)) = (surface.as_mut(), &near) {
                            t.apply(near, &old, &new, ds);
                        }
                        *sphere = new;
                        improved = true;
                    }
                }
            }
            if !improved {
                h *= 0.5;
                if h < grid.step * finest_step {
                    break;
                }
            }
        }
    }
    spheres
}

#[derive(Clone, Copy)]
enum Phase {
    Both,
    Outside,
}

impl Phase {
    /// Phase 2 keeps 5% of the medial start's uncovered samples in reserve: moves chosen for
    /// what the grid samples show are biased toward growth the samples miss, and coverage must
    /// not be lost to that.
    fn uncovered_limit(self, medial: i64) -> i64 {
        match self {
            Phase::Both => medial,
            Phase::Outside => medial * 95 / 100,
        }
    }

    /// The key a move is ranked by; a move is taken when its key is below `(0, 0)`.
    fn gain(self, outside: i64, uncovered: i64) -> (i64, i64) {
        match self {
            Phase::Both => (outside + uncovered, 0),
            Phase::Outside => (outside, uncovered),
        }
    }
}
