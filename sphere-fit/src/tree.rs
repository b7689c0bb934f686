//! A sphere tree over a sphere set for culling at run time: a binary hierarchy built bottom
//! up by repeatedly merging the two nodes whose bounding sphere is smallest; every node's
//! sphere bounds its children's.

use crate::fit::Sphere;

/// One node: leaves refer to a sphere of the set, inner nodes to two children.
#[derive(Clone, Debug, PartialEq)]
pub struct TreeNode {
    /// The node's bounding sphere.
    pub sphere: Sphere,
    /// `Some(i)`: this node is sphere `i` of the set.
    pub leaf: Option<usize>,
    /// Indices of the two children in [`SphereTree::nodes`] (inner nodes only).
    pub children: Option<[usize; 2]>,
}

/// The hierarchy; the root is the last node.
#[derive(Clone, Debug, PartialEq)]
pub struct SphereTree {
    /// Nodes, children before parents.
    pub nodes: Vec<TreeNode>,
}

/// The smallest sphere holding spheres `a` and `b`.
pub fn bounding_sphere(a: &Sphere, b: &Sphere) -> Sphere {
    let offset = b.center - a.center;
    let d = offset.length();
    if d + b.radius <= a.radius {
        return *a;
    }
    if d + a.radius <= b.radius {
        return *b;
    }
    let radius = (d + a.radius + b.radius) / 2.0;
    Sphere {
        center: a.center + offset * ((radius - a.radius) / d),
        radius,
    }
}

impl SphereTree {
    /// The bottom-up hierarchy of `spheres`.
    pub fn build(spheres: &[Sphere]) -> Self {
        let mut nodes: Vec<TreeNode> = spheres
            .iter()
            .enumerate()
            .map(|(i, s)| TreeNode {
                sphere: *s,
                leaf: Some(i),
                children: None,
            })
            .collect();
        let mut open: Vec<usize> = (0..nodes.len()).collect();
        while open.len() > 1 {
            let mut best = (f64::MAX, 0, 1);
            for x in 0..open.len() {
                for y in x + 1..open.len() {
                    let r = bounding_sphere(&nodes[open[x]].sphere, &nodes[open[y]].sphere).radius;
                    if r < best.0 {
                        best = (r, x, y);
                    }
                }
            }
            let (_, x, y) = best;
            let (a, b) = (open[x], open[y]);
            nodes.push(TreeNode {
                sphere: bounding_sphere(&nodes[a].sphere, &nodes[b].sphere),
                leaf: None,
                children: Some([a, b]),
            });
            open.swap_remove(y);
            open[x] = nodes.len() - 1;
        }
        Self { nodes }
    }

    /// The root, if there are spheres.
    pub fn root(&self) -> Option<&TreeNode> {
        self.nodes.last()
    }
}
