//! Triangle meshes: OBJ input (tobj), validation, and procedural shapes for tests.

use std::path::Path;

use glam::DVec3;
use rayon::prelude::*;

use crate::FitError;

/// The largest coordinate magnitude a mesh may have (f32 ray queries square distances).
pub const MAX_COORDINATE: f64 = 1e15;

/// An indexed triangle mesh in f64.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<DVec3>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

/// What validation found that fitting can live with.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshReport {
    /// Triangles with (near) zero area, dropped.
    pub degenerate_triangles: usize,
    /// Edges used by one triangle only (the mesh is open).
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges whose two triangles traverse them in the same direction (inconsistent winding).
    pub inconsistent_edges: usize,
}

impl MeshReport {
    /// Human-readable warnings, one per problem found.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut warn = |count: usize, what: &str| {
            if count > 0 {
                out.push(format!("{count} {what}"));
            }
        };
        warn(self.degenerate_triangles, "degenerate triangles dropped");
        warn(
            self.boundary_edges,
            "boundary edges: the mesh is open (inside tests use winding numbers)",
        );
        warn(self.non_manifold_edges, "non-manifold edges");
        warn(self.inconsistent_edges, "edges with inconsistent winding");
        out
    }
}

impl Mesh {
    /// Reads an OBJ file (all models merged, faces triangulated) and validates it.
    pub fn load_obj(path: &Path) -> Result<(Mesh, MeshReport), FitError> {
        let bad = |reason: String| FitError::Mesh {
            path: path.display().to_string(),
            reason,
        };
        // Position indices as in the file (no single index): per-vertex data such as bone
        // weights keeps lining up with the file's vertices.
        let options = tobj::LoadOptions {
            triangulate: true,
            single_index: false,
            ..Default::default()
        };
        // tobj says only "open file failed" or "read error"; read the file first so a
        // missing file gets the OS's reason and a binary file says what it is.
        let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read the OBJ: {e}")))?;
        if let Err(e) = std::str::from_utf8(&bytes) {
            return Err(bad(format!(
                "not a text OBJ file (byte {} is not UTF-8 text)",
                e.valid_up_to()
            )));
        }
        let (models, _) =
            tobj::load_obj(path, &options).map_err(|e| bad(format!("malformed OBJ: {e}")))?;
        let mut mesh = Mesh::default();
        for model in models {
            let m = model.mesh;
            if m.indices.len() % 3 != 0 {
                return Err(bad(format!(
                    "model '{}' has {} indices, not triangles",
                    model.name,
                    m.indices.len()
                )));
            }
            let base = mesh.positions.len() as u32;
            for p in m.positions.chunks_exact(3) {
                mesh.positions
                    .push(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            }
            let count = m.positions.len() / 3;
            for t in m.indices.chunks_exact(3) {
                if t.iter().any(|&i| i as usize >= count) {
                    return Err(bad(format!(
                        "model '{}' indexes a vertex that does not exist",
                        model.name
                    )));
                }
                mesh.triangles.push([base + t[0], base + t[1], base + t[2]]);
            }
        }
        mesh.validate().map_err(bad)
    }

    /// Checks positions, drops degenerate triangles, and reports topology problems. Errors
    /// (as text) for non-finite positions or an empty mesh.
    pub fn validate(mut self) -> Result<(Mesh, MeshReport), String> {
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(format!("vertex {i} is not finite: {:?}", self.positions[i]));
        }
        // Ray queries and GPU buffers are f32: coordinates must survive the conversion with
        // room for squared distances.
        if let Some(i) = self
            .positions
            .iter()
            .position(|p| p.abs().max_element() > MAX_COORDINATE)
        {
            return Err(format!(
                "vertex {i} at {:?} is beyond +-{MAX_COORDINATE:e}, the range f32 queries allow",
                self.positions[i]
            ));
        }
        let scale = self
            .bounds()
            .map_or(1.0, |(lo, hi)| (hi - lo).length())
            .max(f64::MIN_POSITIVE);
        let mut report = MeshReport::default();
        let positions = &self.positions;
        self.triangles.retain(|t| {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            let keep = (b - a).cross(c - a).length() > 1e-12 * scale * scale;
            if !keep {
                report.degenerate_triangles += 1;
            }
            keep
        });
        if self.triangles.is_empty() {
            return Err("no triangles (after dropping degenerate ones)".into());
        }
        // Weld by position so that duplicated seam vertices count as one for topology: sort
        // the vertices by their coordinates' bits and number the distinct ones. Sorts, not
        // hash maps: a 1M-vertex mesh took 1.6 s to validate through hash maps.
        let key = |i: u32| {
            let p = positions[i as usize];
            [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
        };
        let mut by_position: Vec<u32> = (0..positions.len() as u32).collect();
        by_position.par_sort_unstable_by_key(|&i| key(i));
        let mut ids = vec![0u32; positions.len()];
        let mut distinct = 0u64;
        for (k, &i) in by_position.iter().enumerate() {
            if k > 0 && key(i) != key(by_position[k - 1]) {
                distinct += 1;
            }
            ids[i as usize] = distinct as u32;
        }
        // Every directed edge as (lower id, higher id, whether it runs from the lower): packed
        // into one word so that a sort brings the uses of an edge together.
        if distinct >= 1 << 31 {
            return Err(format!(
                "{} distinct vertices: more than 2^31",
                distinct + 1
            ));
        }
        let mut edges: Vec<u64> = self
            .triangles
            .par_iter()
            .flat_map_iter(|t| {
                let ids = &ids;
                (0..3).map(move |k| {
                    let (a, b) = (
                        ids[t[k] as usize] as u64,
                        ids[t[(k + 1) % 3] as usize] as u64,
                    );
                    a.min(b) << 32 | a.max(b) << 1 | u64::from(a < b)
                })
            })
            .collect();
        edges.par_sort_unstable();
        for uses in edges.chunk_by(|x, y| x >> 1 == y >> 1) {
            let forward = uses.iter().filter(|&&e| e & 1 == 1).count();
            match uses.len() {
                1 => report.boundary_edges += 1,
                2 if forward != 1 => report.inconsistent_edges += 1,
                2 => {}
                _ => report.non_manifold_edges += 1,
            }
        }
        Ok((self, report))
    }

    /// Axis-aligned bounds, `None` for an empty mesh.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        let first = *self.positions.first()?;
        Some(
            self.positions
                .iter()
                .fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p))),
        )
    }

    /// The triangles in f32 for obvhs's BVH builders and ray tests.
    pub fn bvh_triangles(&self) -> Vec<obvhs::triangle::Triangle> {
        let f32x3 = |p: DVec3| glam::Vec3A::new(p.x as f32, p.y as f32, p.z as f32);
        (0..self.triangles.len())
            .map(|t| {
                let [v0, v1, v2] = self.corners(t).map(f32x3);
                obvhs::triangle::Triangle { v0, v1, v2 }
            })
            .collect()
    }

    /// The three corners of triangle `t`.
    pub fn corners(&self, t: usize) -> [DVec3; 3] {
        self.triangles[t].map(|i| self.positions[i as usize])
    }

    /// Area-weighted vertex normals; a vertex on no triangle of non-zero area gets `+z`.
    pub fn vertex_normals(&self) -> Vec<DVec3> {
        let mut normals = vec![DVec3::ZERO; self.positions.len()];
        for (t, tri) in self.triangles.iter().enumerate() {
            let [a, b, c] = self.corners(t);
            let n = (b - a).cross(c - a);
            for &i in tri {
                normals[i as usize] += n;
            }
        }
        normals
            .iter()
            .map(|n| n.try_normalize().unwrap_or(DVec3::Z))
            .collect()
    }

    /// Signed enclosed volume by the divergence theorem: positive for outward winding
    /// (meaningful for closed, consistently wound meshes).
    pub fn signed_volume(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.corners(t);
                a.dot(b.cross(c)) / 6.0
            })
            .sum::<f64>()
    }

    /// Whether no vertex lies in front of any triangle's plane (beyond a relative tolerance):
    /// a flat mesh, or a convex one wound outward. Such a surface cannot shadow itself, since
    /// no surface point is above another's tangent plane.
    pub fn cannot_shadow_itself(&self) -> bool {
        let Some((lo, hi)) = self.bounds() else {
            return true;
        };
        let tolerance = 1e-9 * (hi - lo).length();
        (0..self.triangles.len()).all(|t| {
            let [a, b, c] = self.corners(t);
            let Some(normal) = (b - a).cross(c - a).try_normalize() else {
                return true;
            };
            self.positions
                .iter()
                .all(|p| (*p - a).dot(normal) <= tolerance)
        })
    }

    /// A UV sphere of `radius` at `center`, outward winding.
    pub fn uv_sphere(center: DVec3, radius: f64, rings: usize, segments: usize) -> Mesh {
        Mesh::revolve(rings, segments, |u, v| {
            let (theta, phi) = (std::f64::consts::PI * u, std::f64::consts::TAU * v);
            center
                + radius
                    * DVec3::new(
                        theta.sin() * phi.cos(),
                        theta.sin() * phi.sin(),
                        theta.cos(),
                    )
        })
    }

    /// A torus about `z` with major radius `big` and tube radius `small`.
    pub fn torus(big: f64, small: f64, rings: usize, segments: usize) -> Mesh {
        let mut mesh = Mesh::torus_grid(rings, segments, |u, v| {
            let (a, b) = (std::f64::consts::TAU * u, std::f64::consts::TAU * v);
            DVec3::new(
                (big + small * a.cos()) * b.cos(),
                (big + small * a.cos()) * b.sin(),
                small * a.sin(),
            )
        });
        mesh.flip();
        mesh
    }

    /// A closed tube of `radius` around the closed curve `curve(t)`, `t` in `[0, 1)` (e.g. a
    /// torus knot), `around` quads around and `along` quads along, outward winding.
    pub fn tube(curve: impl Fn(f64) -> DVec3, radius: f64, around: usize, along: usize) -> Mesh {
        let frame = |t: f64| {
            let h = 1e-4;
            let tangent = (curve(t + h) - curve(t - h)).normalize_or(DVec3::Z);
            let side = tangent.cross(DVec3::Z).try_normalize().unwrap_or(DVec3::X);
            (tangent, side, tangent.cross(side))
        };
        let mut mesh = Mesh::torus_grid(around, along, |u, v| {
            let (_, n, b) = frame(v);
            let a = std::f64::consts::TAU * u;
            curve(v) + radius * (a.cos() * n + a.sin() * b)
        });
        if mesh.signed_volume() < 0.0 {
            mesh.flip();
        }
        mesh
    }

    /// The trefoil, a (2, 3) torus knot `((2 + cos 3a) cos 2a, (2 + cos 3a) sin 2a, sin 3a)`,
    /// as a tube of `radius`: a long thin shape for coverage tests and reports.
    pub fn trefoil(radius: f64, around: usize, along: usize) -> Mesh {
        Mesh::tube(
            |t| {
                let a = std::f64::consts::TAU * t;
                let r = 2.0 + (3.0 * a).cos();
                DVec3::new(r * (2.0 * a).cos(), r * (2.0 * a).sin(), (3.0 * a).sin())
            },
            radius,
            around,
            along,
        )
    }

    /// A capsule along `z`: a cylinder of `radius` and `length` with hemispherical caps.
    pub fn capsule(radius: f64, length: f64, rings: usize, segments: usize) -> Mesh {
        Mesh::revolve(rings, segments, |u, v| {
            let theta = std::f64::consts::PI * u;
            let phi = std::f64::consts::TAU * v;
            let offset = if u < 0.5 { length / 2.0 } else { -length / 2.0 };
            DVec3::new(
                radius * theta.sin() * phi.cos(),
                radius * theta.sin() * phi.sin(),
                radius * theta.cos() + offset,
            )
        })
    }

    /// A flat rectangle in the `z = 0` plane, `size_x` by `size_y`, centered at the origin,
    /// split into `cells_x` by `cells_y` quads of two triangles, facing `+z` (an open mesh).
    pub fn grid_plane(size_x: f64, size_y: f64, cells_x: usize, cells_y: usize) -> Mesh {
        let mut positions = Vec::with_capacity((cells_x + 1) * (cells_y + 1));
        for j in 0..=cells_y {
            for i in 0..=cells_x {
                positions.push(DVec3::new(
                    size_x * (i as f64 / cells_x as f64 - 0.5),
                    size_y * (j as f64 / cells_y as f64 - 0.5),
                    0.0,
                ));
            }
        }
        let at = |i: usize, j: usize| (j * (cells_x + 1) + i) as u32;
        let mut triangles = Vec::with_capacity(2 * cells_x * cells_y);
        for j in 0..cells_y {
            for i in 0..cells_x {
                triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        Mesh {
            positions,
            triangles,
        }
    }

    /// A box with half-extents `half`, 12 triangles, outward winding.
    pub fn cuboid(half: DVec3) -> Mesh {
        let positions = (0..8)
            .map(|i| {
                DVec3::new(
                    if i & 1 == 0 { -half.x } else { half.x },
                    if i & 2 == 0 { -half.y } else { half.y },
                    if i & 4 == 0 { -half.z } else { half.z },
                )
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let triangles = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        Mesh {
            positions,
            triangles,
        }
    }

    /// A closed surface of revolution: `point(u, v)` with `u` in `[0, 1]` from pole to pole.
    fn revolve(rings: usize, segments: usize, point: impl Fn(f64, f64) -> DVec3) -> Mesh {
        let mut positions = vec![point(0.0, 0.0)];
        for r in 1..rings {
            for s in 0..segments {
                positions.push(point(r as f64 / rings as f64, s as f64 / segments as f64));
            }
        }
        positions.push(point(1.0, 0.0));
        let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
        let last = (positions.len() - 1) as u32;
        let mut triangles = Vec::new();
        for s in 0..segments {
            triangles.push([0, ring(1, s), ring(1, s + 1)]);
            triangles.push([last, ring(rings - 1, s + 1), ring(rings - 1, s)]);
        }
        for r in 1..rings - 1 {
            for s in 0..segments {
                triangles.push([ring(r, s), ring(r + 1, s), ring(r + 1, s + 1)]);
                triangles.push([ring(r, s), ring(r + 1, s + 1), ring(r, s + 1)]);
            }
        }
        Mesh {
            positions,
            triangles,
        }
    }

    /// A closed grid surface periodic in both parameters (a torus).
    fn torus_grid(rows: usize, cols: usize, point: impl Fn(f64, f64) -> DVec3) -> Mesh {
        let mut positions = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                positions.push(point(r as f64 / rows as f64, c as f64 / cols as f64));
            }
        }
        let at = |r: usize, c: usize| ((r % rows) * cols + c % cols) as u32;
        let mut triangles = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                triangles.push([at(r, c), at(r + 1, c), at(r + 1, c + 1)]);
                triangles.push([at(r, c), at(r + 1, c + 1), at(r, c + 1)]);
            }
        }
        Mesh {
            positions,
            triangles,
        }
    }

    /// Reverses the winding of every triangle.
    pub fn flip(&mut self) {
        for t in &mut self.triangles {
            t.swap(1, 2);
        }
    }
}
