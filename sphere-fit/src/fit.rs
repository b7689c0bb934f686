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

    /// Calls `f` on each cell of [`SampleGrid::cells_in`] but those that lie wholly inside
    /// both `a` and `b`: their samples are in both or neither, and a move from one to the
    /// other changes nothing there. Per row of cells, the run inside both is solved for; that
    /// leaves a shell about the spheres' surfaces instead of their whole bounding box. (Loops,
    /// not an iterator: the nested `flat_map` was a fifth of a fit's profile.)
    fn for_cells_except_inside_both(
        &self,
        (lo, hi): (DVec3, DVec3),
        a: &Sphere,
        b: &Sphere,
        mut f: impl FnMut(usize),
    ) {
        let index = |v: f64, axis: usize| {
            (((v - self.lo[axis]) / self.step).floor().max(0.0) as usize).min(self.dims[axis] - 1)
        };
        let (i0, i1) = (index(lo.x, 0), index(hi.x, 0));
        let (j0, j1) = (index(lo.y, 1), index(hi.y, 1));
        let (k0, k1) = (index(lo.z, 2), index(hi.z, 2));
        let (step, origin) = (self.step, self.lo);
        // The cells `i` of row (j, k) whose boxes lie inside sphere `s`, as `[first, end)`.
        let inside_run = |s: &Sphere, j: usize, k: usize| -> (usize, usize) {
            let far = |lo: f64, c: f64| (lo - c).abs().max((lo + step - c).abs());
            let dy = far(origin.y + j as f64 * step, s.center.y);
            let dz = far(origin.z + k as f64 * step, s.center.z);
            // A margin against rounding: a box on the edge is looked at, not skipped.
            let left = s.radius * s.radius * (1.0 - 1e-9) - dy * dy - dz * dz;
            if left <= 0.0 {
                return (0, 0);
            }
            let half = left.sqrt();
            let first = ((s.center.x - half - origin.x) / step).ceil().max(0.0);
            let end = ((s.center.x + half - origin.x) / step).floor();
            (first as usize, end.max(first) as usize)
        };
        for k in k0..=k1 {
            for j in j0..=j1 {
                let (ra, rb) = (inside_run(a, j, k), inside_run(b, j, k));
                let (from, to) = (
                    ra.0.max(rb.0).clamp(i0, i1 + 1),
                    ra.1.min(rb.1).clamp(i0, i1 + 1),
                );
                let to = to.max(from);
                let row = (k * self.dims[1] + j) * self.dims[0];
                for i in (i0..from).chain(to..=i1) {
                    f(row + i);
                }
            }
        }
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
#[derive(Clone)]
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
        grid.for_cells_except_inside_both((lo, hi), old, new, |c| {
            let p = grid.points[c];
            let (was, now) = (old.contains(p), new.contains(p));
            if was == now {
                return;
            }
            let after = self.hits[c] as i64 + if now { 1 } else { -1 };
            let (before_hit, after_hit) = (self.hits[c] > 0, after > 0);
            if before_hit == after_hit {
                return;
            }
            let change = if after_hit { 1 } else { -1 };
            if grid.inside[c] {
                uncovered -= change;
            } else {
                outside += change;
            }
        });
        (outside, uncovered)
    }

    /// Change of (outside covered, inside uncovered) if `s` were added.
    fn insert_delta(&self, grid: &SampleGrid, s: &Sphere) -> (i64, i64) {
        self.alone_delta(grid, s, 1)
    }

    /// Change of (outside covered, inside uncovered) if `s` (one of the spheres) were removed.
    fn remove_delta(&self, grid: &SampleGrid, s: &Sphere) -> (i64, i64) {
        self.alone_delta(grid, s, -1)
    }

    /// The samples of `s` no other sphere holds, counted with `sign`: covered outside by
    /// `sign`, uncovered inside by `-sign` (with `sign` -1, `s` is one of the spheres).
    fn alone_delta(&self, grid: &SampleGrid, s: &Sphere, sign: i64) -> (i64, i64) {
        let others = u32::from(sign < 0);
        let (mut outside, mut uncovered) = (0i64, 0i64);
        for c in grid.cells_of(s) {
            if self.hits[c] == others && s.contains(grid.points[c]) {
                if grid.inside[c] {
                    uncovered -= sign;
                } else {
                    outside += sign;
                }
            }
        }
        (outside, uncovered)
    }

    /// Adds `s` (`sign` 1) or removes it (-1).
    fn add(&mut self, grid: &SampleGrid, s: &Sphere, sign: i32) {
        let (outside, uncovered) = if sign > 0 {
            self.insert_delta(grid, s)
        } else {
            self.remove_delta(grid, s)
        };
        self.outside_covered = (self.outside_covered as i64 + outside) as usize;
        self.inside_uncovered = (self.inside_uncovered as i64 + uncovered) as usize;
        for c in grid.cells_of(s) {
            if s.contains(grid.points[c]) {
                self.hits[c] = self.hits[c].wrapping_add_signed(sign);
            }
        }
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
    /// Balls a sphere may be relocated to after the descent ([`relocate`]).
    pub(crate) relocation_pool: Vec<Sphere>,
}

/// Surface samples a refinement must keep covered: a sample counts as covered while some
/// sphere's surface lies within `reach` of it (inside a sphere or just beyond it), and at
/// most `limit` samples may be left uncovered.
#[derive(Clone)]
pub(crate) struct SurfaceTerm {
    points: Vec<DVec3>,
    buckets: std::sync::Arc<Buckets>,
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
            buckets: std::sync::Arc::new(Buckets::new(&points, 2.0 * reach)),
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
        self.buckets
            .in_box(lo, hi)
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

    /// The samples `s` reaches.
    fn reached<'a>(&'a self, s: &'a Sphere) -> impl Iterator<Item = usize> + 'a {
        let r = DVec3::splat(s.radius + self.reach);
        self.buckets
            .in_box(s.center - r, s.center + r)
            .map(|k| k as usize)
            .filter(|&k| Self::reaches(self.reach, s, self.points[k]))
    }

    /// Change of the uncovered count if `s` were added.
    fn insert_delta(&self, s: &Sphere) -> i64 {
        -(self.reached(s).filter(|&k| self.hits[k] == 0).count() as i64)
    }

    /// Change of the uncovered count if `s` (one of the spheres) were removed.
    fn remove_delta(&self, s: &Sphere) -> i64 {
        self.reached(s).filter(|&k| self.hits[k] == 1).count() as i64
    }

    /// Adds `s` (`sign` 1) or removes it (-1).
    fn add(&mut self, s: &Sphere, sign: i32) {
        let delta = if sign > 0 {
            self.insert_delta(s)
        } else {
            self.remove_delta(s)
        };
        self.uncovered = (self.uncovered as i64 + delta) as usize;
        let reached: Vec<usize> = self.reached(s).collect();
        for k in reached {
            self.hits[k] = self.hits[k].wrapping_add_signed(sign);
        }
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

/// Points binned into the cells of a uniform grid, to find those in a box without looking
/// at every one (the surface term asks per sphere and move).
struct Buckets {
    lo: DVec3,
    cell: f64,
    dims: [usize; 3],
    /// Per cell, where its points begin in `order` (one more entry at the end).
    start: Vec<u32>,
    /// Point indices by cell.
    order: Vec<u32>,
}

impl Buckets {
    fn new(points: &[DVec3], cell: f64) -> Self {
        let lo = points
            .iter()
            .fold(DVec3::splat(f64::INFINITY), |a, p| a.min(*p));
        let hi = points
            .iter()
            .fold(DVec3::splat(f64::NEG_INFINITY), |a, p| a.max(*p));
        let cell = if cell > 0.0 { cell } else { 1.0 };
        let extent = if points.is_empty() {
            DVec3::ZERO
        } else {
            hi - lo
        };
        // At most 128 cells a side: the bounding box of a few points far apart stays small.
        let cell = cell.max(extent.max_element() / 128.0);
        let dims = [extent.x, extent.y, extent.z].map(|e| (e / cell) as usize + 1);
        let mut buckets = Self {
            lo: if points.is_empty() { DVec3::ZERO } else { lo },
            cell,
            dims,
            start: vec![0; dims[0] * dims[1] * dims[2] + 1],
            order: vec![0; points.len()],
        };
        let cells: Vec<usize> = points.iter().map(|p| buckets.cell_of(*p)).collect();
        for &c in &cells {
            buckets.start[c + 1] += 1;
        }
        for c in 0..buckets.start.len() - 1 {
            buckets.start[c + 1] += buckets.start[c];
        }
        let mut next = buckets.start.clone();
        for (k, &c) in cells.iter().enumerate() {
            buckets.order[next[c] as usize] = k as u32;
            next[c] += 1;
        }
        buckets
    }

    fn index(&self, v: f64, axis: usize) -> usize {
        (((v - self.lo[axis]) / self.cell).floor().max(0.0) as usize).min(self.dims[axis] - 1)
    }

    fn cell_of(&self, p: DVec3) -> usize {
        let [i, j, k] = [0, 1, 2].map(|a| self.index(p[a], a));
        (k * self.dims[1] + j) * self.dims[0] + i
    }

    /// The points of every cell the box `[lo, hi]` overlaps (a superset of those inside).
    fn in_box(&self, lo: DVec3, hi: DVec3) -> impl Iterator<Item = u32> + '_ {
        let [i0, j0, k0] = [0, 1, 2].map(|a| self.index(lo[a], a));
        let [i1, j1, k1] = [0, 1, 2].map(|a| self.index(hi[a], a));
        (k0..=k1).flat_map(move |k| {
            (j0..=j1).flat_map(move |j| {
                let row = (k * self.dims[1] + j) * self.dims[0];
                let (a, b) = (self.start[row + i0], self.start[row + i1 + 1]);
                self.order[a as usize..b as usize].iter().copied()
            })
        })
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
/// surface, not the volume, is what that method keeps), a sphere may also shrink while it
/// slides, and [`relocate`] follows with the constraint's candidate balls.
///
/// Step sizes start at two grid cells and halve when a sweep finds no improvement, down to
/// half a cell (the constraint's finest step where given).
pub(crate) fn variational(
    grid: &SampleGrid,
    start: Vec<Sphere>,
    sweeps: usize,
    constraint: Option<SurfaceConstraint>,
) -> Vec<Sphere> {
    let mut state = State {
        coverage: Coverage::new(grid, &start),
        spheres: start,
        surface: None,
    };
    let start_uncovered = state.coverage.inside_uncovered as i64;
    let outside_limit = state.coverage.outside_covered as i64;
    // Under a surface constraint a sphere may also shrink while it slides ([`SLIDES`]).
    let (allowance, finest_step, slides, pool): (_, _, &[f64], _) = match constraint {
        Some(c) => {
            state.surface = Some(c.term);
            (
                c.uncovered_volume as i64,
                c.finest_step,
                &SLIDES,
                c.relocation_pool,
            )
        }
        None => (0, 0.5, &[], Vec::new()),
    };
    let surface_limit = state.surface.as_ref().map_or(0, |t| t.limit as i64);
    let mut limits = Limits {
        outside: outside_limit,
        uncovered: 0,
        surface: surface_limit,
    };
    for phase in [Phase::Both, Phase::Outside] {
        limits.uncovered = phase.uncovered_limit(start_uncovered).max(allowance);
        let steps = Steps {
            first: 2.0,
            finest: finest_step,
            slides,
            sweeps,
        };
        state.descend(grid, phase, limits, steps);
    }
    // Balls the grid cannot see the outside volume of are no place for a sphere.
    let pool: Vec<Sphere> = pool.into_iter().filter(|s| grid.holds(s)).collect();
    if pool.is_empty() {
        return state.spheres;
    }
    let steps = Steps {
        first: 1.0,
        finest: finest_step,
        slides,
        sweeps,
    };
    relocate(grid, state, &pool, limits, steps)
}

/// What a descent may not exceed: grid samples outside the mesh, interior samples
/// uncovered, and surface samples beyond reach.
#[derive(Clone, Copy, Debug)]
struct Limits {
    outside: i64,
    uncovered: i64,
    surface: i64,
}

/// A descent's step sizes, in grid cells: from `first`, halved whenever a sweep finds no
/// move, down to `finest`; at most `sweeps` sweeps.
#[derive(Clone, Copy)]
struct Steps<'a> {
    first: f64,
    finest: f64,
    slides: &'a [f64],
    sweeps: usize,
}

/// Spheres with the counts of what they cover.
#[derive(Clone)]
struct State {
    spheres: Vec<Sphere>,
    coverage: Coverage,
    surface: Option<SurfaceTerm>,
}

impl State {
    /// Coordinate descent on every sphere's center and radius (see [`variational`]).
    fn descend(&mut self, grid: &SampleGrid, phase: Phase, limits: Limits, steps: Steps<'_>) {
        let Self {
            spheres,
            coverage,
            surface,
        } = self;
        let mut h = grid.step * steps.first;
        for _ in 0..steps.sweeps {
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
                    .chain(steps.slides.iter().flat_map(|f| {
                        shifts.map(|d| Sphere {
                            center: old.center + d * (f * h),
                            radius: (old.radius - f * h).max(grid.step * 0.25),
                        })
                    }));
                let reach = DVec3::splat(old.radius + 2.0 * h);
                let near = surface
                    .as_ref()
                    .map(|t| t.near(old.center - reach, old.center + reach));
                let surface_delta = |new: &Sphere| match (&*surface, &near) {
                    (Some(t), Some(near)) => t.delta(near, &old, new),
                    _ => 0,
                };
                // The moves' counts in parallel (each a pass over the cells it may change),
                // then the choice in order, so the first best move wins as before.
                let candidates: Vec<Sphere> = candidates.collect();
                let counted: Vec<_> = candidates
                    .par_iter()
                    .map(|new| (coverage.delta(grid, &old, new), surface_delta(new), *new))
                    .collect();
                let best = counted
                    .into_iter()
                    .filter(|(_, _, new)| {
                        grid.holds(new) || (!grid.holds(&old) && new.radius < old.radius)
                    })
                    .filter(|((dout, du), ds, _)| {
                        coverage.inside_uncovered as i64 + du <= limits.uncovered
                            && coverage.outside_covered as i64 + dout <= limits.outside
                            && surface
                                .as_ref()
                                .is_none_or(|t| t.uncovered as i64 + ds <= limits.surface)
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
                if h < grid.step * steps.finest {
                    break;
                }
            }
        }
    }
}

/// Relocation trials per sphere of the set, over all rounds. Measured on the bunny at N = 32
/// (`prt fit --method coverage --report`; 0.0100 of the mesh volume outside without
/// relocation, in 3.5 s): with seeds 1 and 2, 3 trials per sphere 0.0076 and 0.0082 (22 s), 4
/// trials 0.0072 and 0.0083 (23 s), 6 trials 0.0071 and 0.0079 (37 s); the surface within 2%
/// of the diagonal 0.963-0.968 in each. (One trial after another with no budget, the grid's
/// outside samples fell from 535 to 440 after 16 trials, 370 after 102 and 328 after 237.)
const RELOCATION_TRIALS_PER_SPHERE: usize = 4;

/// Relocation after the coverage method's descent, which only slides spheres and so stops in
/// a local minimum. A trial takes a sphere out and puts it back as the candidate ball (of
/// `pool`) that restores the limits with the least volume outside, then descends again from a
/// step of one cell; a trial that ends with less volume outside, within the same limits, is
/// kept and starts the next round. Each round tries the spheres whose removal costs the least
/// coverage first (on the greedy's objective); a round where no trial gains ends the search,
/// as does the budget of [`RELOCATION_TRIALS_PER_SPHERE`] trials per sphere.
///
/// Trials run in parallel batches; the kept one is the first in the round's order that gains,
/// and the budget counts the trials up to it, so the result does not depend on the threads.
fn relocate(
    grid: &SampleGrid,
    mut best: State,
    pool: &[Sphere],
    limits: Limits,
    steps: Steps<'_>,
) -> Vec<Sphere> {
    let inside_total = grid.inside_count().max(1) as f64;
    let mut budget = RELOCATION_TRIALS_PER_SPHERE * best.spheres.len();
    let batch = rayon::current_num_threads().max(1);
    while budget > 0 {
        let Some(surface) = best.surface.as_ref() else {
            break;
        };
        let surface_total = surface.points.len().max(1) as f64;
        // What each sphere alone covers: its removal's cost.
        let mut order: Vec<(f64, usize)> = (0..best.spheres.len())
            .map(|i| {
                let s = &best.spheres[i];
                let (outside, uncovered) = best.coverage.remove_delta(grid, s);
                let lost = surface.remove_delta(s);
                let cost = lost as f64 / surface_total
                    + (uncovered as f64 + crate::cover::OUTSIDE_WEIGHT * outside as f64)
                        / inside_total;
                (cost, i)
            })
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        order.truncate(budget);
        let before = best.coverage.outside_covered;
        let mut kept = None;
        for (start, chunk) in order.chunks(batch).enumerate() {
            let trials: Vec<Option<State>> = chunk
                .par_iter()
                .map(|&(_, i)| best.relocated(grid, i, pool, limits, steps))
                .collect();
            let gained = trials.into_iter().enumerate().find_map(|(k, t)| {
                t.filter(|t| t.coverage.outside_covered < before)
                    .map(|t| (k, t))
            });
            if let Some((k, trial)) = gained {
                budget -= start * batch + k + 1;
                kept = Some(trial);
                break;
            }
        }
        match kept {
            Some(trial) => best = trial,
            None => break,
        }
    }
    best.spheres
}

impl State {
    /// Sphere `i` moved to the ball of `pool` that keeps every limit with the least volume
    /// outside (then the most coverage), and the descent that follows; `None` when no ball
    /// keeps the limits.
    fn relocated(
        &self,
        grid: &SampleGrid,
        i: usize,
        pool: &[Sphere],
        limits: Limits,
        steps: Steps<'_>,
    ) -> Option<State> {
        let mut trial = self.clone();
        let old = trial.spheres[i];
        trial.coverage.add(grid, &old, -1);
        let term = trial.surface.as_mut()?;
        term.add(&old, -1);
        let (coverage, term) = (&trial.coverage, &*term);
        let (_, new) = pool
            .iter()
            .filter_map(|s| {
                // The surface first: it is cheaper, and most balls fail it.
                let surface = term.uncovered as i64 + term.insert_delta(s);
                if surface > limits.surface {
                    return None;
                }
                let (outside, uncovered) = coverage.insert_delta(grid, s);
                let outside = coverage.outside_covered as i64 + outside;
                let uncovered = coverage.inside_uncovered as i64 + uncovered;
                (outside <= limits.outside && uncovered <= limits.uncovered)
                    .then_some(((outside, surface + uncovered), *s))
            })
            .min_by(|a, b| a.0.cmp(&b.0))?;
        trial.coverage.add(grid, &new, 1);
        trial.surface.as_mut()?.add(&new, 1);
        trial.spheres[i] = new;
        trial.descend(grid, Phase::Outside, limits, steps);
        Some(trial)
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A capsule's sample grid, coarse enough for a quick recount.
    fn capsule_grid() -> SampleGrid {
        let mesh = Mesh::capsule(0.3, 1.0, 8, 16);
        SampleGrid::new(&mesh, &SurfaceQuery::new(&mesh), 24, 3)
    }

    fn random_sphere(rng: &mut SplitMix64, scale: f64) -> Sphere {
        let d = rng.direction();
        Sphere {
            center: DVec3::new(d[0], d[1], d[2]) * rng.range(0.0, scale),
            radius: rng.range(0.02, 0.6),
        }
    }

    /// A move's delta (which skips the cells inside both spheres) is what a recount from
    /// scratch gives, and applying it leaves the counts a recount has: for small moves, large
    /// jumps and radius changes, spheres inside, across and outside the mesh.
    #[test]
    fn a_moves_delta_is_a_recount() {
        let grid = capsule_grid();
        let mut rng = SplitMix64::new(11);
        for case in 0..400 {
            let mut spheres: Vec<Sphere> = (0..5).map(|_| random_sphere(&mut rng, 0.9)).collect();
            let old = spheres[case % 5];
            let new = if case % 3 == 0 {
                random_sphere(&mut rng, 0.9)
            } else {
                let d = rng.direction();
                Sphere {
                    center: old.center + DVec3::new(d[0], d[1], d[2]) * grid.step * rng.uniform(),
                    radius: (old.radius + grid.step * rng.range(-1.0, 1.0)).max(0.01),
                }
            };
            let mut coverage = Coverage::new(&grid, &spheres);
            let delta = coverage.delta(&grid, &old, &new);
            spheres[case % 5] = new;
            let recount = Coverage::new(&grid, &spheres);
            let (before, after) = (coverage.counts(), recount.counts());
            assert_eq!(
                delta,
                (
                    after.0 as i64 - before.0 as i64,
                    after.1 as i64 - before.1 as i64
                ),
                "case {case}"
            );
            coverage.apply(&grid, &old, &new, delta);
            assert_eq!(coverage.counts(), after, "case {case}");
            assert_eq!(coverage.hits, recount.hits, "case {case}");
        }
    }

    /// Taking a sphere out and putting another in (what a relocation does) counts as a
    /// recount does, on the grid and on the surface samples.
    #[test]
    fn removing_and_inserting_a_sphere_is_a_recount() {
        let grid = capsule_grid();
        let mut rng = SplitMix64::new(12);
        let points: Vec<DVec3> = (0..500)
            .map(|_| {
                let d = rng.direction();
                DVec3::new(d[0], d[1], d[2]) * rng.range(0.0, 1.0)
            })
            .collect();
        let reach = 0.05;
        for case in 0..100 {
            let mut spheres: Vec<Sphere> = (0..6).map(|_| random_sphere(&mut rng, 0.9)).collect();
            let mut coverage = Coverage::new(&grid, &spheres);
            let mut term = SurfaceTerm::new(points.clone(), reach, &spheres, 0);
            let (old, new) = (spheres[case % 6], random_sphere(&mut rng, 0.9));
            let removal = (coverage.remove_delta(&grid, &old), term.remove_delta(&old));
            coverage.add(&grid, &old, -1);
            term.add(&old, -1);
            let insertion = (coverage.insert_delta(&grid, &new), term.insert_delta(&new));
            coverage.add(&grid, &new, 1);
            term.add(&new, 1);
            let before = Coverage::new(&grid, &spheres);
            let term_before = SurfaceTerm::new(points.clone(), reach, &spheres, 0);
            spheres[case % 6] = new;
            let recount = Coverage::new(&grid, &spheres);
            let term_recount = SurfaceTerm::new(points.clone(), reach, &spheres, 0);
            assert_eq!(coverage.counts(), recount.counts(), "case {case}");
            assert_eq!(coverage.hits, recount.hits, "case {case}");
            assert_eq!(term.hits, term_recount.hits, "case {case}");
            assert_eq!(term.uncovered, term_recount.uncovered, "case {case}");
            let change = |a: usize, b: usize| b as i64 - a as i64;
            let (b, r) = (before.counts(), recount.counts());
            assert_eq!(
                (
                    (removal.0 .0 + insertion.0 .0, removal.0 .1 + insertion.0 .1),
                    removal.1 + insertion.1
                ),
                (
                    (change(b.0, r.0), change(b.1, r.1)),
                    change(term_before.uncovered, term_recount.uncovered)
                ),
                "case {case}"
            );
        }
    }

    /// The buckets find every point in a box, however the box lies against the points.
    #[test]
    fn buckets_find_every_point_in_a_box() {
        let mut rng = SplitMix64::new(13);
        let points: Vec<DVec3> = (0..2000)
            .map(|_| {
                DVec3::new(
                    rng.range(-1.0, 3.0),
                    rng.range(0.0, 0.5),
                    rng.range(-2.0, 0.0),
                )
            })
            .collect();
        let buckets = Buckets::new(&points, 0.1);
        for _ in 0..300 {
            let a = DVec3::new(
                rng.range(-2.0, 4.0),
                rng.range(-1.0, 1.0),
                rng.range(-3.0, 1.0),
            );
            let b = a + DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 0.8;
            let mut found: Vec<u32> = buckets
                .in_box(a, b)
                .filter(|&k| points[k as usize].cmpge(a).all() && points[k as usize].cmple(b).all())
                .collect();
            found.sort_unstable();
            let want: Vec<u32> = (0..points.len() as u32)
                .filter(|&k| points[k as usize].cmpge(a).all() && points[k as usize].cmple(b).all())
                .collect();
            assert_eq!(found, want);
        }
    }
}
