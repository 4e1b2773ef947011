//! Normals for clouds that have none: principal component analysis of each point's nearest
//! neighbours, oriented consistently over a minimum spanning tree of the neighbour graph
//! (Hoppe et al. 1992), then turned outward.
//!
//! A plane fitted to a point's `k` nearest neighbours gives its normal up to sign. Signs are
//! made to agree along the minimum spanning tree of the neighbour graph with edge cost
//! `1 - |n_i . n_j|` (Kruskal's algorithm over the edges sorted by cost, ties broken by the
//! endpoints, so the tree is unique): the tree links nearly parallel normals, and each normal
//! is flipped to agree with its parent's. Each connected part starts from its
//! point of largest x, whose outward normal has a positive x component, and is flipped as a
//! whole if it then encloses a negative volume (the divergence theorem: the sum of
//! `area_i n_i . (p_i - c)` over a closed surface is three times its volume), which also
//! handles shapes like a torus where normals near the hole point at the centroid.

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use tessera_core::Aabb;

use crate::SurfaceError;
use crate::knn::{PointGrid, estimate_spacing};

/// Most points accepted, here and by the reconstruction that builds on these normals: point
/// indices are 32-bit.
pub(crate) const MAX_POINTS: usize = u32::MAX as usize;

/// Neighbours per point in the orientation graph (at most; fewer when `neighbours` is less).
const GRAPH_NEIGHBOURS: usize = 10;

/// Settings of [`estimate_normals`].
#[derive(Debug, Clone, PartialEq)]
pub struct NormalSettings {
    /// Neighbours per point for the plane fit and the orientation graph. Default 20; at least
    /// 3. More neighbours smooth noise, fewer keep thin parts apart.
    pub neighbours: usize,
}

impl Default for NormalSettings {
    fn default() -> Self {
        NormalSettings { neighbours: 20 }
    }
}

/// Normals estimated by [`estimate_normals`].
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatedNormals {
    /// One unit normal per input point, pointing outward.
    pub normals: Vec<Vec3>,
    /// Connected parts of the neighbour graph (one for a single closed shape).
    pub components: usize,
    /// Parts whose normals were flipped after the walk to point outward.
    pub flipped_components: usize,
    /// What the caller should know, the first saying that normals were estimated.
    pub warnings: Vec<String>,
}

/// Estimates outward unit normals of a surface sample without normals.
///
/// ```
/// use tessera_surface::{estimate_normals, NormalSettings, glam::Vec3};
/// // A cube's corners and face centres are too few; a sphere sample works.
/// let mut rng = tessera_core::Rng::new(1);
/// let pts: Vec<Vec3> = (0..2000).map(|_| rng.unit_vec3()).collect();
/// let est = estimate_normals(&pts, &NormalSettings::default()).unwrap();
/// assert!(pts.iter().zip(&est.normals).all(|(p, n)| p.dot(*n) > 0.9));
/// ```
///
/// # Errors
/// [`SurfaceError::EmptyCloud`], [`SurfaceError::NonFinite`] naming the first bad point,
/// [`SurfaceError::TooFewPoints`] with fewer points than `neighbours + 1`,
/// [`SurfaceError::InvalidSetting`] for fewer than 3 neighbours.
pub fn estimate_normals(
    positions: &[Vec3],
    settings: &NormalSettings,
) -> Result<EstimatedNormals, SurfaceError> {
    let k = settings.neighbours;
    if k < 3 {
        return Err(SurfaceError::InvalidSetting {
            name: "neighbours",
            value: k.to_string(),
            reason: "at least 3 neighbours are needed to fit a plane",
        });
    }
    if positions.is_empty() {
        return Err(SurfaceError::EmptyCloud);
    }
    if let Some(index) = positions.iter().position(|p| !p.is_finite()) {
        return Err(SurfaceError::NonFinite {
            what: "point",
            index,
            value: format!("{:?}", positions[index]),
        });
    }
    let n = positions.len();
    if n > MAX_POINTS {
        return Err(SurfaceError::TooManyPoints { found: n, max: MAX_POINTS });
    }
    if n < k + 1 {
        return Err(SurfaceError::TooFewPoints {
            found: n,
            needed: k + 1,
            reason: format!(": normals are fitted to each point's {k} neighbours"),
        });
    }
    let bounds = Aabb::from_points(positions);
    let (spacing, _) = estimate_spacing(positions, &bounds);
    // Buckets about the size of the k-neighbourhood: one ring of buckets usually suffices.
    let grid =
        PointGrid::new(positions, &bounds, spacing * (k as f32 / std::f32::consts::PI).sqrt());

    // Neighbours and the plane fit, per point.
    let fits: Vec<(Vec<u32>, Vec3, f32)> = (0..n)
        .into_par_iter()
        .map_init(Vec::new, |buf, i| {
            grid.knn(positions, i, k, buf);
            let ids: Vec<u32> = buf.iter().map(|&(_, j)| j).collect();
            let normal = fit_normal(positions, i, &ids);
            let radius2 = buf.last().map_or(0.0, |&(d2, _)| d2);
            (ids, normal, radius2)
        })
        .collect();

    let mut normals: Vec<Vec3> = fits.iter().map(|f| f.1).collect();
    let area: Vec<f32> = fits.iter().map(|f| f.2).collect();

    // The neighbour graph's edges, each once, sorted by cost (ties by endpoints), then the
    // minimum spanning forest by Kruskal's algorithm.
    // The graph only needs the nearest few neighbours (Hoppe used about eight).
    let graph_k = k.min(GRAPH_NEIGHBOURS);
    let mut edges: Vec<u128> = fits
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, (ids, _, _))| {
            let normals = &normals;
            ids.iter().take(graph_k).map(move |&j| {
                let (a, b) = if (i as u32) < j { (i as u32, j) } else { (j, i as u32) };
                let cost = 1.0 - normals[a as usize].dot(normals[b as usize]).abs();
                // Non-negative floats order as their bits.
                (cost.max(0.0).to_bits() as u128) << 64 | (a as u128) << 32 | b as u128
            })
        })
        .collect();
    drop(fits);
    edges.par_sort_unstable();
    edges.dedup();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let mut tree: Vec<(u32, u32)> = Vec::with_capacity(n);
    for &e in &edges {
        let (a, b) = ((e >> 32) as u32, e as u32);
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent[ra.max(rb) as usize] = ra.min(rb);
            tree.push((a, b));
        }
    }
    drop(edges);
    let mut deg = vec![0u32; n + 1];
    for &(a, b) in &tree {
        deg[a as usize + 1] += 1;
        deg[b as usize + 1] += 1;
    }
    for i in 1..=n {
        deg[i] += deg[i - 1];
    }
    let mut fill = deg.clone();
    let mut adj = vec![0u32; deg[n] as usize];
    for &(a, b) in &tree {
        adj[fill[a as usize] as usize] = b;
        fill[a as usize] += 1;
        adj[fill[b as usize] as usize] = a;
        fill[b as usize] += 1;
    }

    // Components (roots of the forest) with their members, in order of their lowest index.
    let mut members: Vec<Vec<u32>> = Vec::new();
    let mut slot = vec![u32::MAX; n];
    for i in 0..n as u32 {
        let r = find(&mut parent, i) as usize;
        if slot[r] == u32::MAX {
            slot[r] = members.len() as u32;
            members.push(Vec::new());
        }
        members[slot[r] as usize].push(i);
    }

    // Orientation: from each part's point of largest x, along the tree.
    let mut visited = vec![false; n];
    let mut stack = Vec::new();
    let mut flipped_components = 0;
    for list in &members {
        let seed = list
            .iter()
            .copied()
            .max_by(|&a, &b| {
                positions[a as usize].x.total_cmp(&positions[b as usize].x).then(b.cmp(&a))
            })
            .expect("components are not empty") as usize;
        if normals[seed].x < 0.0 {
            normals[seed] = -normals[seed];
        }
        visited[seed] = true;
        stack.push(seed as u32);
        while let Some(i) = stack.pop() {
            let i = i as usize;
            for &j in &adj[deg[i] as usize..deg[i + 1] as usize] {
                let j = j as usize;
                if !visited[j] {
                    visited[j] = true;
                    if normals[j].dot(normals[i]) < 0.0 {
                        normals[j] = -normals[j];
                    }
                    stack.push(j as u32);
                }
            }
        }
        // Outward: the enclosed volume must be positive.
        let centre = list.iter().map(|&i| positions[i as usize].as_dvec3()).sum::<DVec3>()
            / list.len() as f64;
        let volume: f64 = list
            .iter()
            .map(|&i| {
                let i = i as usize;
                area[i] as f64 * normals[i].as_dvec3().dot(positions[i].as_dvec3() - centre)
            })
            .sum();
        if volume < 0.0 {
            flipped_components += 1;
            for &i in list {
                normals[i as usize] = -normals[i as usize];
            }
        }
    }

    let mut warnings = vec![format!(
        "the cloud has no normals: they were estimated (plane fit to {k} nearest neighbours, \
         oriented over a minimum spanning tree and turned outward); check the surface"
    )];
    if members.len() > 1 {
        let small = members.iter().filter(|m| m.len() < 4 * k).count();
        warnings.push(format!(
            "the neighbour graph has {} separate parts ({small} of fewer than {} points); each \
             was oriented on its own",
            members.len(),
            4 * k
        ));
    }
    Ok(EstimatedNormals { normals, components: members.len(), flipped_components, warnings })
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let p = parent[x as usize];
        parent[x as usize] = parent[p as usize];
        x = p;
    }
    x
}

/// The unit normal of the plane fitted to point `i` and its neighbours.
fn fit_normal(positions: &[Vec3], i: usize, ids: &[u32]) -> Vec3 {
    let pts = std::iter::once(positions[i]).chain(ids.iter().map(|&j| positions[j as usize]));
    let m = ids.len() as f64 + 1.0;
    let centre = pts.clone().map(Vec3::as_dvec3).sum::<DVec3>() / m;
    let mut c = [[0.0f64; 3]; 3];
    for p in pts {
        let d = p.as_dvec3() - centre;
        let d = [d.x, d.y, d.z];
        for (r, row) in c.iter_mut().enumerate() {
            for (s, v) in row.iter_mut().enumerate() {
                *v += d[r] * d[s];
            }
        }
    }
    smallest_eigenvector(c).as_vec3()
}

/// Unit eigenvector of the smallest eigenvalue of a symmetric 3x3 matrix.
pub(crate) fn smallest_eigenvector(a: [[f64; 3]; 3]) -> DVec3 {
    symmetric_eigen(a).1[0]
}

/// Eigenvalues (ascending) and unit eigenvectors of a symmetric 3x3 matrix, by cyclic Jacobi
/// rotations.
pub(crate) fn symmetric_eigen(mut a: [[f64; 3]; 3]) -> ([f64; 3], [DVec3; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..32 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let scale = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-30 * scale || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = if theta == 0.0 {
                1.0
            } else {
                theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
            };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // a = J^T a J with J the rotation in the (p, q) plane.
            for row in &mut a {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
            a[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0, 1, 2];
    order.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let values = order.map(|k| a[k][k]);
    let vectors = order.map(|k| DVec3::new(v[0][k], v[1][k], v[2][k]).normalize_or(DVec3::Z));
    (values, vectors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvector_of_a_known_matrix() {
        // Eigenvalues 1, 2, 5 along rotated axes.
        let r =
            glam::DMat3::from_quat(glam::DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -0.7, 1.1));
        let d = glam::DMat3::from_diagonal(DVec3::new(2.0, 1.0, 5.0));
        let m = r * d * r.transpose();
        let a = [
            [m.x_axis.x, m.y_axis.x, m.z_axis.x],
            [m.x_axis.y, m.y_axis.y, m.z_axis.y],
            [m.x_axis.z, m.y_axis.z, m.z_axis.z],
        ];
        let v = smallest_eigenvector(a);
        assert!((v.dot(r.y_axis).abs() - 1.0).abs() < 1e-12, "{v:?}");
        let (values, vectors) = symmetric_eigen(a);
        for (k, (want, axis)) in
            [(1.0, r.y_axis), (2.0, r.x_axis), (5.0, r.z_axis)].into_iter().enumerate()
        {
            assert!((values[k] - want).abs() < 1e-12, "{values:?}");
            assert!((vectors[k].dot(axis).abs() - 1.0).abs() < 1e-12);
        }
    }
}
