//! Triangle meshes and their topology.

use std::collections::HashMap;

use glam::{DVec3, Vec3};

use crate::{Aabb, GeometryError};

/// An indexed triangle mesh. Counter-clockwise triangles (seen from outside) face outward.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions, metres.
    pub positions: Vec<Vec3>,
    /// Triangles as three vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

/// What [`TriMesh::topology`] found: whether the mesh bounds a volume, and if not, why.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshTopology {
    /// Vertices referenced by at least one triangle.
    pub used_vertices: usize,
    /// Distinct undirected edges.
    pub edges: usize,
    /// Edges used by exactly one triangle (holes). Zero for a closed mesh.
    pub boundary_edges: usize,
    /// Edges used by three or more triangles. Zero for a manifold mesh.
    pub nonmanifold_edges: usize,
    /// Edges whose two triangles traverse them in the same direction (inconsistent winding).
    pub misoriented_edges: usize,
    /// Triangles with a repeated vertex or zero area.
    pub degenerate_triangles: usize,
    /// Connected components (through shared edges).
    pub components: usize,
    /// Euler characteristic V - E + F over the used part of the mesh.
    pub euler_characteristic: i64,
    /// A boundary edge, for error messages (vertex indices).
    pub first_boundary_edge: Option<[u32; 2]>,
    /// A non-manifold edge, for error messages (vertex indices).
    pub first_nonmanifold_edge: Option<[u32; 2]>,
}

impl MeshTopology {
    /// Closed: every edge is shared by exactly two triangles.
    pub fn is_closed(&self) -> bool {
        self.boundary_edges == 0 && self.nonmanifold_edges == 0 && self.edges > 0
    }

    /// Closed and consistently wound: it bounds a volume.
    pub fn is_watertight(&self) -> bool {
        self.is_closed() && self.misoriented_edges == 0
    }

    /// Total genus (sum over components) of a closed mesh, `None` if it is not closed.
    pub fn genus(&self) -> Option<i64> {
        if !self.is_closed() {
            return None;
        }
        Some((2 * self.components as i64 - self.euler_characteristic) / 2)
    }
}

impl TriMesh {
    /// A mesh from its parts.
    pub fn new(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Self {
        TriMesh { positions, triangles }
    }

    /// Bounds of the vertices.
    pub fn aabb(&self) -> Aabb {
        Aabb::from_points(&self.positions)
    }

    /// The corners of triangle `t`.
    ///
    /// # Panics
    /// If `t` or one of its indices is out of range; call [`TriMesh::validate`] first.
    pub fn corners(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[t];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }

    /// Checks that indices are in range and coordinates are finite.
    pub fn validate(&self) -> Result<(), GeometryError> {
        let n = self.positions.len();
        for (triangle, tri) in self.triangles.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(GeometryError::IndexOutOfRange { triangle, index, vertex_count: n });
            }
        }
        crate::cloud::check_finite("vertex", &self.positions)
    }

    /// Signed enclosed volume, cubic metres (positive when triangles face outward), computed in
    /// double precision. Meaningful for closed meshes.
    pub fn signed_volume(&self) -> f64 {
        let mut v = 0.0;
        for t in 0..self.triangles.len() {
            let [a, b, c] = self.corners(t).map(|p| p.as_dvec3());
            v += a.dot(b.cross(c));
        }
        v / 6.0
    }

    /// Total surface area, square metres.
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.corners(t).map(|p| p.as_dvec3());
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }

    /// Area-weighted vertex normals (unit length; zero for unused vertices).
    pub fn vertex_normals(&self) -> Vec<Vec3> {
        let mut acc = vec![DVec3::ZERO; self.positions.len()];
        for (t, tri) in self.triangles.iter().enumerate() {
            let [a, b, c] = self.corners(t).map(|p| p.as_dvec3());
            let n = (b - a).cross(c - a);
            for &i in tri {
                acc[i as usize] += n;
            }
        }
        acc.into_iter().map(|n| n.normalize_or_zero().as_vec3()).collect()
    }

    /// The same surface with every triangle wound the other way.
    pub fn flipped(&self) -> TriMesh {
        TriMesh {
            positions: self.positions.clone(),
            triangles: self.triangles.iter().map(|&[a, b, c]| [a, c, b]).collect(),
        }
    }

    /// Merges vertices closer than `tolerance` (metres) and drops triangles that collapse.
    /// Returns the merged mesh and, for every old vertex, its new index.
    ///
    /// glTF and OBJ files split vertices along UV seams; merging by position gives back the
    /// closed surface.
    pub fn merge_by_position(&self, tolerance: f32) -> (TriMesh, Vec<u32>) {
        let cell = tolerance.max(f32::MIN_POSITIVE);
        // Grid cells of the tolerance's size, keyed by integers; a point too far out for an
        // integer key (past about 4e18 tolerances, or not finite) merges only with points of
        // exactly its coordinates, so neither the keys overflow nor one saturated cell
        // collects every far point (a quadratic search).
        const MAX_KEY: f32 = 4.0e18;
        let key = |p: Vec3| {
            let q = (p / cell).floor();
            (q.abs().max_element() < MAX_KEY).then_some((q.x as i64, q.y as i64, q.z as i64))
        };
        let mut grid: HashMap<(i64, i64, i64), Vec<u32>> = HashMap::new();
        let mut far: HashMap<[u32; 3], u32> = HashMap::new();
        let mut positions: Vec<Vec3> = Vec::new();
        let mut remap = Vec::with_capacity(self.positions.len());
        for &p in &self.positions {
            let Some((kx, ky, kz)) = key(p) else {
                let next = positions.len() as u32;
                let j = *far.entry([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]).or_insert(next);
                if j == next {
                    positions.push(p);
                }
                remap.push(j);
                continue;
            };
            let mut found = None;
            'search: for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        if let Some(list) = grid.get(&(kx + dx, ky + dy, kz + dz)) {
                            for &j in list {
                                if positions[j as usize].distance(p) <= tolerance {
                                    found = Some(j);
                                    break 'search;
                                }
                            }
                        }
                    }
                }
            }
            let j = match found {
                Some(j) => j,
                None => {
                    let j = positions.len() as u32;
                    positions.push(p);
                    grid.entry((kx, ky, kz)).or_default().push(j);
                    j
                }
            };
            remap.push(j);
        }
        let triangles = self
            .triangles
            .iter()
            .map(|t| t.map(|i| remap.get(i as usize).copied().unwrap_or(u32::MAX)))
            .filter(|&[a, b, c]| a != b && b != c && a != c && a != u32::MAX)
            .collect();
        (TriMesh { positions, triangles }, remap)
    }

    /// Counts boundary, non-manifold and misoriented edges, degenerate triangles, components
    /// and the Euler characteristic. Out-of-range indices are ignored (see
    /// [`TriMesh::validate`]).
    pub fn topology(&self) -> MeshTopology {
        let n = self.positions.len();
        let mut topo = MeshTopology::default();
        // Directed half-edges keyed by (min, max) with the direction as the lowest bit, sorted
        // so that the uses of one undirected edge are adjacent.
        let mut half: Vec<(u64, u32)> = Vec::with_capacity(self.triangles.len() * 3);
        let mut used = vec![false; n];
        for (t, tri) in self.triangles.iter().enumerate() {
            if tri.iter().any(|&i| i as usize >= n) {
                continue;
            }
            let [a, b, c] = *tri;
            let [pa, pb, pc] = self.corners(t);
            if a == b || b == c || a == c || (pb - pa).cross(pc - pa).length_squared() == 0.0 {
                topo.degenerate_triangles += 1;
            }
            for (u, v) in [(a, b), (b, c), (c, a)] {
                let (lo, hi, dir) = if u < v { (u, v, 0) } else { (v, u, 1) };
                half.push((((lo as u64) << 32 | hi as u64) << 1 | dir, t as u32));
            }
            for i in [a, b, c] {
                used[i as usize] = true;
            }
        }
        half.sort_unstable();
        let mut parent: Vec<u32> = (0..self.triangles.len() as u32).collect();
        let mut i = 0;
        while i < half.len() {
            let edge = half[i].0 >> 1;
            let mut j = i;
            while j < half.len() && half[j].0 >> 1 == edge {
                j += 1;
            }
            let uses = j - i;
            topo.edges += 1;
            let pair = [(edge >> 32) as u32, edge as u32];
            match uses {
                1 => {
                    topo.boundary_edges += 1;
                    topo.first_boundary_edge.get_or_insert(pair);
                }
                2 => {
                    if half[i].0 & 1 == half[i + 1].0 & 1 {
                        topo.misoriented_edges += 1;
                    }
                }
                _ => {
                    topo.nonmanifold_edges += 1;
                    topo.first_nonmanifold_edge.get_or_insert(pair);
                }
            }
            for k in i + 1..j {
                union(&mut parent, half[i].1, half[k].1);
            }
            i = j;
        }
        let faces = half.len() / 3;
        let mut roots = 0;
        for (t, tri) in self.triangles.iter().enumerate() {
            if tri.iter().all(|&i| (i as usize) < n) && find(&mut parent, t as u32) == t as u32 {
                roots += 1;
            }
        }
        topo.components = roots;
        topo.used_vertices = used.iter().filter(|&&u| u).count();
        topo.euler_characteristic = topo.used_vertices as i64 - topo.edges as i64 + faces as i64;
        topo
    }
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let p = parent[x as usize];
        parent[x as usize] = parent[p as usize];
        x = p;
    }
    x
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        parent[ra.max(rb) as usize] = ra.min(rb);
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A unit cube from (0,0,0) to (1,1,1), triangles facing outward.
    pub(crate) fn cube() -> TriMesh {
        let positions = (0..8)
            .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
            .collect();
        let quads = [
            [0, 2, 3, 1], // z = 0
            [4, 5, 7, 6], // z = 1
            [0, 1, 5, 4], // y = 0
            [2, 6, 7, 3], // y = 1
            [0, 4, 6, 2], // x = 0
            [1, 3, 7, 5], // x = 1
        ];
        let triangles = quads.iter().flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]]).collect();
        TriMesh { positions, triangles }
    }

    #[test]
    fn cube_is_closed_genus_zero_with_unit_volume() {
        let m = cube();
        let t = m.topology();
        assert!(t.is_watertight(), "{t:?}");
        assert_eq!(t.genus(), Some(0));
        assert_eq!(t.components, 1);
        assert!((m.signed_volume() - 1.0).abs() < 1e-12);
        assert!((m.flipped().signed_volume() + 1.0).abs() < 1e-12);
        assert!((m.area() - 6.0).abs() < 1e-12);
    }

    #[test]
    fn open_and_nonmanifold_meshes_are_reported() {
        let mut m = cube();
        m.triangles.pop();
        let t = m.topology();
        assert!(!t.is_closed());
        assert_eq!(t.boundary_edges, 3);
        assert!(t.first_boundary_edge.is_some());
        let mut m = cube();
        m.triangles.push([0, 2, 7]);
        let t = m.topology();
        assert!(t.nonmanifold_edges > 0, "{t:?}");
        let mut m = cube();
        m.triangles[0] = [0, 3, 2];
        assert!(m.topology().misoriented_edges > 0);
    }

    #[test]
    fn merge_by_position_takes_coordinates_of_any_size() {
        // 1e30 / 1e-6 is past any integer key; the neighbours' keys overflowed before. Far
        // points merge only when equal, near ones as usual.
        let far = Vec3::splat(1e30);
        let m = TriMesh {
            positions: vec![far, Vec3::splat(-1e30), far, Vec3::ZERO, Vec3::splat(1e-7)],
            triangles: vec![[0, 1, 3], [2, 1, 4]],
        };
        let (merged, remap) = m.merge_by_position(1e-6);
        assert_eq!(remap, vec![0, 1, 0, 2, 2]);
        assert_eq!(merged.positions.len(), 3);
    }

    #[test]
    fn merge_by_position_closes_a_split_cube() {
        let m = cube();
        // Split every triangle into its own three vertices, as a UV-seamed export does.
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for t in 0..m.triangles.len() {
            let base = positions.len() as u32;
            positions.extend(m.corners(t));
            triangles.push([base, base + 1, base + 2]);
        }
        let split = TriMesh { positions, triangles };
        assert_eq!(split.topology().boundary_edges, 36);
        let (merged, remap) = split.merge_by_position(1e-6);
        assert_eq!(merged.positions.len(), 8);
        assert_eq!(remap.len(), 36);
        assert!(merged.topology().is_watertight());
    }

    #[test]
    fn validate_catches_bad_indices() {
        let mut m = cube();
        m.triangles[3] = [0, 1, 99];
        assert!(matches!(
            m.validate(),
            Err(GeometryError::IndexOutOfRange { triangle: 3, index: 99, vertex_count: 8 })
        ));
    }
}
