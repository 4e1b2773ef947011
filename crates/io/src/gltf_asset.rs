//! glTF 2.0 and GLB: static meshes, and skinned meshes posed at any time of any clip.
//!
//! [`GltfAsset`] loads a file once (JSON, buffers, skins, animation samplers; images are not
//! decoded) and then poses it as often as asked. Posing follows the glTF specification:
//!
//! - every mesh primitive of the default scene (or the first scene) in depth-first scene
//!   order, each node's world transform applied; the vertices of all primitives are
//!   concatenated, unmerged (glTF splits vertices along UV seams; see
//!   [`GltfAsset::posed_mesh_merged`]);
//! - animation samplers with `LINEAR` (lerp of translations and scales, slerp of rotations),
//!   `STEP` and `CUBICSPLINE` (Hermite with the in and out tangents, rotations normalised)
//!   interpolation; times before a sampler's first key hold the first key and times after its
//!   last key hold the last;
//! - linear blend skinning with the joints' world matrices times the inverse bind matrices,
//!   weights normalised to sum to one (a vertex with no weight follows its node). As the
//!   specification says, a skinned mesh ignores its own node's transform.
//!
//! Morph targets are not applied.
//!
//! Reading is strict where a lenient reader would be silently wrong or unsafe: every accessor
//! is checked against its buffer view and buffer before it is read (type, count, stride,
//! bounds), so one that overruns is an error naming it rather than a shorter mesh; buffers in
//! external files are read only from the glTF file's folder (a URI that leads out of it,
//! absolute or through `..` or a symbolic link, is an error) and only from regular files.

use std::path::{Component, Path, PathBuf};

use glam::{Mat4, Quat, Vec3, Vec4};
use gltf::accessor::{DataType, Dimensions};
use gltf::animation::{Interpolation, Property};
use gltf::mesh::{Mode, Semantic};
use tessera_core::TriMesh;

use crate::error::{IoError, excerpt};
use crate::files::read_file;

/// One animation clip of an asset.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipInfo {
    /// Index of the animation in the file.
    pub index: usize,
    /// The clip's name, or "" when it has none.
    pub name: String,
    /// End of the clip, seconds: the largest key time of its samplers. Clips play from
    /// t = 0; times before a sampler's first key hold that key.
    pub duration: f32,
    /// The smallest key time of the clip, seconds (usually 0).
    pub start: f32,
    /// Sorted union of every sampler's key times, seconds (without duplicates).
    pub key_times: Vec<f32>,
}

/// The local transform of a node when no animation touches it.
#[derive(Debug, Clone, Copy)]
struct Trs {
    translation: Vec3,
    rotation: Quat,
    scale: Vec3,
}

impl Trs {
    fn matrix(&self) -> Mat4 {
        Mat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }
}

#[derive(Debug, Clone)]
struct NodeData {
    /// The rest transform as decomposed TRS (what animation channels override).
    trs: Trs,
    /// The node's matrix when the file gives one (used as is when no channel targets it).
    matrix: Option<Mat4>,
}

#[derive(Debug, Clone)]
struct SkinData {
    /// Node index of each joint.
    joints: Vec<usize>,
    /// One inverse bind matrix per joint.
    inverse_bind: Vec<Mat4>,
}

#[derive(Debug, Clone)]
struct PrimitiveData {
    /// The node that instantiates the mesh.
    node: usize,
    /// Skin of that node, if any (and the primitive has joints and weights).
    skin: Option<usize>,
    /// Positions in the mesh's own frame.
    positions: Vec<Vec3>,
    /// Triangles, indices local to this primitive.
    triangles: Vec<[u32; 3]>,
    /// Influences per vertex (4 per JOINTS_n / WEIGHTS_n set).
    stride: usize,
    /// Skin joint index of each influence.
    joints: Vec<u16>,
    /// Normalised weight of each influence (all zero: the vertex follows its node).
    weights: Vec<f32>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    Translation,
    Rotation,
    Scale,
}

#[derive(Debug, Clone)]
struct Channel {
    node: usize,
    target: Target,
    interpolation: Interpolation,
    times: Vec<f32>,
    /// Values: 3 (translation, scale) or 4 (rotation, x y z w) floats per key, three keys'
    /// worth per time for cubic splines (in-tangent, value, out-tangent).
    values: Vec<f32>,
}

/// A loaded glTF or GLB file, ready to be posed.
#[derive(Debug, Clone)]
pub struct GltfAsset {
    path: PathBuf,
    nodes: Vec<NodeData>,
    /// Parent of each node.
    parents: Vec<Option<usize>>,
    /// Every node, parents before children.
    order: Vec<usize>,
    skins: Vec<SkinData>,
    primitives: Vec<PrimitiveData>,
    clips: Vec<ClipInfo>,
    channels: Vec<Vec<Channel>>,
    /// Per vertex of the concatenated mesh, the inverse of its rest-pose skinning matrix
    /// (`None` where that matrix is singular).
    rest_inverse: Vec<Option<Mat4>>,
    /// The rest-pose mesh.
    rest: TriMesh,
}

fn gltf_err(path: &Path, message: impl Into<String>) -> IoError {
    IoError::Gltf { path: path.to_path_buf(), message: message.into() }
}

impl GltfAsset {
    /// Loads a `.gltf` (external buffers are read from beside it) or `.glb` file.
    pub fn open(path: &Path) -> Result<GltfAsset, IoError> {
        let bytes = read_file(path)?;
        let base = path.parent().map(|p| if p.as_os_str().is_empty() { Path::new(".") } else { p });
        Self::load(&bytes, path, base)
    }

    /// Loads a GLB, or a glTF whose buffers are embedded (data URIs), from memory; `name`
    /// stands for the file in errors.
    pub fn from_slice(bytes: &[u8], name: &str) -> Result<GltfAsset, IoError> {
        Self::load(bytes, Path::new(name), None)
    }

    fn load(bytes: &[u8], path: &Path, base: Option<&Path>) -> Result<GltfAsset, IoError> {
        // The gltf crate subtracts the header's 12 bytes from the length a GLB header gives
        // (a panic with overflow checks on when it is less; found by cargo fuzz).
        if let Some(length) = bytes.strip_prefix(b"glTF").and_then(|b| b.get(4..8))
            && u32::from_le_bytes([length[0], length[1], length[2], length[3]]) < 12
        {
            return Err(gltf_err(path, "the GLB header gives a length shorter than itself"));
        }
        let gltf::Gltf { document, blob } = gltf::Gltf::from_slice_without_validation(bytes)
            .map_err(|e| gltf_err(path, e.to_string()))?;
        let json = document.into_json();
        check_before_validation(&json, path)?;
        let document =
            gltf::Document::from_json(json).map_err(|e| gltf_err(path, e.to_string()))?;
        let buffers = load_buffers(&document, blob, path, base)?;
        let data = |b: gltf::Buffer<'_>| buffers.get(b.index()).map(Vec::as_slice);

        let node_count = document.nodes().len();
        let mut nodes = Vec::with_capacity(node_count);
        let mut parents: Vec<Option<usize>> = vec![None; node_count];
        for node in document.nodes() {
            let (t, r, s) = node.transform().decomposed();
            let trs = Trs {
                translation: Vec3::from_array(t),
                rotation: Quat::from_array(r).normalize(),
                scale: Vec3::from_array(s),
            };
            let matrix = match node.transform() {
                gltf::scene::Transform::Matrix { matrix } => {
                    Some(Mat4::from_cols_array_2d(&matrix))
                }
                gltf::scene::Transform::Decomposed { .. } => None,
            };
            nodes.push(NodeData { trs, matrix });
            for child in node.children() {
                if let Some(slot) = parents.get_mut(child.index())
                    && child.index() != node.index()
                    && slot.is_none()
                {
                    *slot = Some(node.index());
                }
            }
        }
        let order = parents_first(&parents);

        let mut skins = Vec::new();
        for skin in document.skins() {
            let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
            let reader = skin.reader(data);
            let mut inverse_bind: Vec<Mat4> = match skin.inverse_bind_matrices() {
                Some(acc) => {
                    let what = format!("inverse bind matrices of skin {}", skin.index());
                    check_accessor(
                        &acc,
                        &buffers,
                        &[DataType::F32],
                        Dimensions::Mat4,
                        &what,
                        path,
                    )?;
                    reader
                        .read_inverse_bind_matrices()
                        .ok_or_else(|| unreadable(path, &acc, &what))?
                        .map(|m| Mat4::from_cols_array_2d(&m))
                        .collect()
                }
                None => vec![Mat4::IDENTITY; joints.len()],
            };
            if inverse_bind.len() < joints.len() {
                return Err(gltf_err(
                    path,
                    format!(
                        "skin {} has {} joints but {} inverse bind matrices",
                        skin.index(),
                        joints.len(),
                        inverse_bind.len()
                    ),
                ));
            }
            inverse_bind.truncate(joints.len());
            skins.push(SkinData { joints, inverse_bind });
        }

        // Scene traversal: depth first, children in order, each node once.
        let scene = document.default_scene().or_else(|| document.scenes().next());
        let mut roots: Vec<usize> = match &scene {
            Some(s) => s.nodes().map(|n| n.index()).collect(),
            None => (0..node_count).filter(|&n| parents[n].is_none()).collect(),
        };
        roots.reverse();
        let mut stack = roots;
        let all_nodes: Vec<gltf::Node<'_>> = document.nodes().collect();
        let mut seen = vec![false; node_count];
        let mut primitives = Vec::new();
        let mut vertex_total = 0usize;
        while let Some(n) = stack.pop() {
            if n >= node_count || std::mem::replace(&mut seen[n], true) {
                continue;
            }
            let Some(node) = all_nodes.get(n) else { continue };
            if let Some(mesh) = node.mesh() {
                let skin = node.skin().map(|s| s.index());
                for prim in mesh.primitives() {
                    let p = load_primitive(
                        prim,
                        n,
                        skin,
                        &skins,
                        (data, &buffers),
                        path,
                        vertex_total,
                    )?;
                    vertex_total += p.positions.len();
                    primitives.push(p);
                }
            }
            let children: Vec<usize> = node.children().map(|c| c.index()).collect();
            stack.extend(children.into_iter().rev());
        }

        let mut clips = Vec::new();
        let mut channels = Vec::new();
        for anim in document.animations() {
            let mut list = Vec::new();
            for ch in anim.channels() {
                let target = match ch.target().property() {
                    Property::Translation => Target::Translation,
                    Property::Rotation => Target::Rotation,
                    Property::Scale => Target::Scale,
                    Property::MorphTargetWeights => continue,
                };
                let reader = ch.reader(data);
                let where_ = || format!("animation {} channel {}", anim.index(), ch.index());
                let (input, output) = (ch.sampler().input(), ch.sampler().output());
                let what = format!("key times of {}", where_());
                check_accessor(
                    &input,
                    &buffers,
                    &[DataType::F32],
                    Dimensions::Scalar,
                    &what,
                    path,
                )?;
                let times: Vec<f32> =
                    reader.read_inputs().ok_or_else(|| unreadable(path, &input, &what))?.collect();
                let what = format!("key values of {}", where_());
                match target {
                    Target::Rotation => {
                        use DataType::{F32, I8, I16, U8, U16};
                        let types = [F32, I8, U8, I16, U16];
                        check_accessor(&output, &buffers, &types, Dimensions::Vec4, &what, path)?
                    }
                    _ => check_accessor(
                        &output,
                        &buffers,
                        &[DataType::F32],
                        Dimensions::Vec3,
                        &what,
                        path,
                    )?,
                }
                let values: Vec<f32> = match reader.read_outputs() {
                    Some(gltf::animation::util::ReadOutputs::Translations(it))
                    | Some(gltf::animation::util::ReadOutputs::Scales(it)) => {
                        it.flatten().collect()
                    }
                    Some(gltf::animation::util::ReadOutputs::Rotations(r)) => {
                        r.into_f32().flatten().collect()
                    }
                    _ => return Err(gltf_err(path, format!("{}: no key values", where_()))),
                };
                let comps = if target == Target::Rotation { 4 } else { 3 };
                let per_key =
                    if ch.sampler().interpolation() == Interpolation::CubicSpline { 3 } else { 1 };
                if values.len() != times.len() * comps * per_key {
                    return Err(gltf_err(
                        path,
                        format!(
                            "{}: {} key times but {} values",
                            where_(),
                            times.len(),
                            values.len() / comps
                        ),
                    ));
                }
                if times.iter().any(|t| !t.is_finite()) || values.iter().any(|v| !v.is_finite()) {
                    return Err(gltf_err(path, format!("{}: non-finite keys", where_())));
                }
                if times.windows(2).any(|w| w[0] > w[1]) {
                    return Err(gltf_err(path, format!("{}: key times decrease", where_())));
                }
                if times.is_empty() {
                    continue;
                }
                list.push(Channel {
                    node: ch.target().node().index(),
                    target,
                    interpolation: ch.sampler().interpolation(),
                    times,
                    values,
                });
            }
            let mut key_times: Vec<f32> =
                list.iter().flat_map(|c| c.times.iter().copied()).collect();
            key_times.sort_by(f32::total_cmp);
            key_times.dedup();
            clips.push(ClipInfo {
                index: anim.index(),
                name: anim.name().unwrap_or("").to_string(),
                duration: key_times.last().copied().unwrap_or(0.0),
                start: key_times.first().copied().unwrap_or(0.0),
                key_times,
            });
            channels.push(list);
        }

        let mut asset = GltfAsset {
            path: path.to_path_buf(),
            nodes,
            parents,
            order,
            skins,
            primitives,
            clips,
            channels,
            rest_inverse: Vec::new(),
            rest: TriMesh::default(),
        };
        let rest_matrices = asset.skin_matrices(None, 0.0);
        asset.rest = asset.apply(&rest_matrices);
        // Finite positions can still overflow through the node transforms (a scale of 1e30
        // on a scale of 1e30): the rest pose is then no shape.
        if let Some(i) = asset.rest.positions.iter().position(|p| !p.is_finite()) {
            return Err(IoError::NonFinite {
                path: path.to_path_buf(),
                location: crate::error::Location::Unknown,
                element: "vertex (in the rest pose, after the node transforms)".into(),
                index: i,
                value: format!("{:?}", asset.rest.positions[i]),
            });
        }
        asset.rest_inverse = rest_matrices
            .iter()
            .map(|m| {
                let det = m.determinant();
                (det.is_finite() && det.abs() > 1e-12).then(|| m.inverse())
            })
            .collect();
        Ok(asset)
    }

    /// The file (or name) the asset came from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The animation clips, in file order.
    pub fn clips(&self) -> &[ClipInfo] {
        &self.clips
    }

    /// Number of vertices of the concatenated (unmerged) scene mesh.
    pub fn vertex_count(&self) -> usize {
        self.rest.positions.len()
    }

    /// Number of triangles of the scene mesh.
    pub fn triangle_count(&self) -> usize {
        self.rest.triangles.len()
    }

    /// Number of mesh primitives in the scene.
    pub fn primitive_count(&self) -> usize {
        self.primitives.len()
    }

    /// Number of joints of all skins used by the scene's meshes.
    pub fn joint_count(&self) -> usize {
        let mut used: Vec<usize> = self.primitives.iter().filter_map(|p| p.skin).collect();
        used.sort_unstable();
        used.dedup();
        used.iter().map(|&s| self.skins[s].joints.len()).sum()
    }

    /// Whether some primitive of the scene is skinned.
    pub fn is_skinned(&self) -> bool {
        self.primitives.iter().any(|p| p.skin.is_some())
    }

    /// The clip with this name, or else with this decimal index. The error lists the clips.
    pub fn find_clip(&self, name_or_index: &str) -> Result<usize, IoError> {
        if let Some(c) = self.clips.iter().position(|c| c.name == name_or_index) {
            return Ok(c);
        }
        if let Ok(i) = name_or_index.trim().parse::<usize>()
            && i < self.clips.len()
        {
            return Ok(i);
        }
        let available = if self.clips.is_empty() {
            "none (the file has no animation)".to_string()
        } else {
            self.clips
                .iter()
                .map(|c| format!("{} '{}' ({:.3} s)", c.index, c.name, c.duration))
                .collect::<Vec<_>>()
                .join(", ")
        };
        Err(IoError::UnknownClip {
            path: self.path.clone(),
            requested: name_or_index.to_string(),
            available,
        })
    }

    fn check_clip(&self, clip: Option<usize>) -> Result<(), IoError> {
        match clip {
            Some(c) if c >= self.clips.len() => Err(IoError::UnknownClip {
                path: self.path.clone(),
                requested: c.to_string(),
                available: format!("{} clips, indices 0..{}", self.clips.len(), self.clips.len()),
            }),
            _ => Ok(()),
        }
    }

    /// Every mesh primitive of the scene posed at time `t` (seconds) of `clip` (`None`: the
    /// rest pose, no animation applied), in world space, concatenated in scene order and
    /// unmerged: vertex `v` is index `v` of the concatenated POSITION arrays.
    pub fn posed_mesh(&self, clip: Option<usize>, t: f32) -> Result<TriMesh, IoError> {
        self.check_clip(clip)?;
        if clip.is_none() {
            return Ok(self.rest.clone());
        }
        Ok(self.apply(&self.skin_matrices(clip, t)))
    }

    /// For each vertex of [`GltfAsset::posed_mesh`], the world-space matrix `M` that maps its
    /// rest-pose world position to its posed world position:
    /// `posed_mesh(clip, t).positions[v] == M[v].transform_point3(posed_mesh(None, 0.0).positions[v])`
    /// up to rounding. Where a vertex's rest skinning matrix is singular (a joint scaled to
    /// zero at rest), `M` is the translation between the two positions.
    pub fn vertex_transforms(&self, clip: Option<usize>, t: f32) -> Result<Vec<Mat4>, IoError> {
        self.check_clip(clip)?;
        let posed = self.skin_matrices(clip, t);
        Ok(posed
            .iter()
            .zip(&self.rest_inverse)
            .enumerate()
            .map(|(v, (m, inv))| match inv {
                Some(inv) => *m * *inv,
                None => {
                    let rest = self.rest.positions[v];
                    Mat4::from_translation(m.transform_point3(self.local_position(v)) - rest)
                }
            })
            .collect())
    }

    /// The posed mesh with vertices merged by position (within `tolerance`, metres), which
    /// gives back the closed surface that glTF splits along UV seams. The merge is decided on
    /// the rest pose, so the triangles and the map are the same at every `t`. Returns the
    /// mesh and, for every unmerged vertex, its index in the merged mesh.
    pub fn posed_mesh_merged(
        &self,
        clip: Option<usize>,
        t: f32,
        tolerance: f32,
    ) -> Result<(TriMesh, Vec<u32>), IoError> {
        let posed = self.posed_mesh(clip, t)?;
        let (mut merged, remap) = self.rest.merge_by_position(tolerance);
        // Each merged vertex takes the posed position of the first vertex mapped to it, as
        // merge_by_position keeps the first vertex's rest position.
        let mut set = vec![false; merged.positions.len()];
        for (v, &m) in remap.iter().enumerate() {
            let m = m as usize;
            if !set[m] {
                set[m] = true;
                merged.positions[m] = posed.positions[v];
            }
        }
        Ok((merged, remap))
    }

    /// The position of concatenated vertex `v` in its mesh's own frame.
    fn local_position(&self, mut v: usize) -> Vec3 {
        for p in &self.primitives {
            if v < p.positions.len() {
                return p.positions[v];
            }
            v -= p.positions.len();
        }
        Vec3::ZERO
    }

    /// Local matrices of every node at time `t` of `clip`.
    fn local_matrices(&self, clip: Option<usize>, t: f32) -> Vec<Mat4> {
        let mut trs: Vec<Trs> = self.nodes.iter().map(|n| n.trs).collect();
        let mut animated = vec![false; self.nodes.len()];
        if let Some(c) = clip {
            for ch in &self.channels[c] {
                let (Some(node), Some(flag)) = (trs.get_mut(ch.node), animated.get_mut(ch.node))
                else {
                    continue;
                };
                *flag = true;
                let v = sample(ch, t);
                match ch.target {
                    Target::Translation => node.translation = v.truncate(),
                    Target::Scale => node.scale = v.truncate(),
                    Target::Rotation => node.rotation = Quat::from_vec4(v).normalize(),
                }
            }
        }
        self.nodes
            .iter()
            .zip(&trs)
            .zip(&animated)
            .map(|((n, trs), &anim)| match n.matrix {
                Some(m) if !anim => m,
                _ => trs.matrix(),
            })
            .collect()
    }

    /// World matrices of every node.
    fn world_matrices(&self, clip: Option<usize>, t: f32) -> Vec<Mat4> {
        let local = self.local_matrices(clip, t);
        let mut world = local.clone();
        for &n in &self.order {
            if let Some(p) = self.parents[n] {
                world[n] = world[p] * local[n];
            }
        }
        world
    }

    /// The matrix taking each concatenated vertex from its mesh frame to world space.
    fn skin_matrices(&self, clip: Option<usize>, t: f32) -> Vec<Mat4> {
        let world = self.world_matrices(clip, t);
        let joint_mats: Vec<Vec<Mat4>> = self
            .skins
            .iter()
            .map(|s| {
                let joint_world = |j: usize| world.get(j).copied().unwrap_or(Mat4::IDENTITY);
                s.joints.iter().zip(&s.inverse_bind).map(|(&j, ib)| joint_world(j) * *ib).collect()
            })
            .collect();
        let mut out = Vec::with_capacity(self.rest.positions.len());
        for p in &self.primitives {
            let node = world[p.node];
            match p.skin {
                None => out.extend(std::iter::repeat_n(node, p.positions.len())),
                Some(s) => {
                    let joints = &joint_mats[s];
                    for v in 0..p.positions.len() {
                        let (js, ws) = (
                            &p.joints[v * p.stride..(v + 1) * p.stride],
                            &p.weights[v * p.stride..(v + 1) * p.stride],
                        );
                        let mut m = Mat4::ZERO;
                        let mut any = false;
                        for (&j, &w) in js.iter().zip(ws) {
                            if w != 0.0 {
                                m += joints[j as usize] * w;
                                any = true;
                            }
                        }
                        out.push(if any { m } else { node });
                    }
                }
            }
        }
        out
    }

    /// The concatenated mesh with each vertex transformed by its matrix.
    fn apply(&self, matrices: &[Mat4]) -> TriMesh {
        let mut positions = Vec::with_capacity(matrices.len());
        let mut triangles = Vec::new();
        for p in &self.primitives {
            let base = positions.len() as u32;
            let start = positions.len();
            positions.extend(
                p.positions.iter().zip(&matrices[start..]).map(|(&x, m)| m.transform_point3(x)),
            );
            triangles.extend(p.triangles.iter().map(|t| t.map(|i| i + base)));
        }
        TriMesh { positions, triangles }
    }
}

/// Every node index, parents before their children (nodes in a cycle come last, as roots).
fn parents_first(parents: &[Option<usize>]) -> Vec<usize> {
    let n = parents.len();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (c, p) in parents.iter().enumerate() {
        if let Some(p) = *p {
            children[p].push(c);
        }
    }
    let mut order = Vec::with_capacity(n);
    let mut seen = vec![false; n];
    let mut stack: Vec<usize> = (0..n).filter(|&c| parents[c].is_none()).rev().collect();
    while let Some(x) = stack.pop() {
        if std::mem::replace(&mut seen[x], true) {
            continue;
        }
        order.push(x);
        stack.extend(children[x].iter().rev());
    }
    order
}

/// One JOINTS_n / WEIGHTS_n pair of attributes, per vertex.
type WeightSet = (Vec<[u16; 4]>, Vec<[f32; 4]>);

fn load_primitive<'s, F>(
    prim: gltf::Primitive<'_>,
    node: usize,
    skin: Option<usize>,
    skins: &[SkinData],
    (data, buffers): (F, &[Vec<u8>]),
    path: &Path,
    first_vertex: usize,
) -> Result<PrimitiveData, IoError>
where
    F: Clone + for<'b> Fn(gltf::Buffer<'b>) -> Option<&'s [u8]>,
{
    let reader = prim.reader(data);
    let where_ = || format!("mesh primitive {} of node {node}", prim.index());
    let Some(position_accessor) = prim.get(&Semantic::Positions) else {
        return Err(gltf_err(path, format!("{} has no POSITION", where_())));
    };
    let what = format!("POSITION of {}", where_());
    let (f32s, vec3, vec4) = (&[DataType::F32], Dimensions::Vec3, Dimensions::Vec4);
    check_accessor(&position_accessor, buffers, f32s, vec3, &what, path)?;
    let positions: Vec<Vec3> = reader
        .read_positions()
        .ok_or_else(|| unreadable(path, &position_accessor, &what))?
        .map(Vec3::from_array)
        .collect();
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(IoError::NonFinite {
            path: path.to_path_buf(),
            location: crate::error::Location::Unknown,
            element: "vertex".into(),
            index: first_vertex + i,
            value: format!("{:?}", positions[i]),
        });
    }
    let n = positions.len();
    // A primitive without indices draws its vertices in order. One whose index accessor
    // cannot be read is an error, not that: it would draw other triangles than the file's.
    let indices: Vec<u32> = match prim.indices() {
        Some(acc) => {
            let what = format!("indices of {}", where_());
            let types = [DataType::U8, DataType::U16, DataType::U32];
            check_accessor(&acc, buffers, &types, Dimensions::Scalar, &what, path)?;
            let read = reader.read_indices().ok_or_else(|| unreadable(path, &acc, &what))?;
            read.into_u32().collect()
        }
        None => (0..n as u32).collect(),
    };
    if let Some(&bad) = indices.iter().find(|&&i| i as usize >= n) {
        return Err(gltf_err(path, format!("{} has index {bad} but only {n} vertices", where_())));
    }
    let mut triangles = Vec::new();
    match prim.mode() {
        Mode::Triangles => {
            if !indices.len().is_multiple_of(3) {
                return Err(gltf_err(
                    path,
                    format!(
                        "{} draws triangles from {} indices, not a multiple of 3",
                        where_(),
                        indices.len()
                    ),
                ));
            }
            triangles.extend(indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        }
        Mode::TriangleStrip => {
            for k in 0..indices.len().saturating_sub(2) {
                let (a, b, c) = (indices[k], indices[k + 1], indices[k + 2]);
                triangles.push(if k % 2 == 0 { [a, b, c] } else { [b, a, c] });
            }
        }
        Mode::TriangleFan => {
            for k in 1..indices.len().saturating_sub(1) {
                triangles.push([indices[0], indices[k], indices[k + 1]]);
            }
        }
        // Points and lines bound no surface; their vertices still count, to keep the
        // concatenated vertex numbering of the file.
        Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip => {}
    }

    let mut stride = 0;
    let mut joints = Vec::new();
    let mut weights = Vec::new();
    if let Some(s) = skin {
        let mut sets: Vec<WeightSet> = Vec::new();
        for set in 0.. {
            let (Some(ja), Some(wa)) =
                (prim.get(&Semantic::Joints(set)), prim.get(&Semantic::Weights(set)))
            else {
                break;
            };
            let (jw, ww) = (format!("JOINTS_{set}"), format!("WEIGHTS_{set}"));
            let (jw, ww) = (format!("{jw} of {}", where_()), format!("{ww} of {}", where_()));
            let (u8s, u16s) = (DataType::U8, DataType::U16);
            check_accessor(&ja, buffers, &[u8s, u16s], vec4, &jw, path)?;
            check_accessor(&wa, buffers, &[DataType::F32, u8s, u16s], vec4, &ww, path)?;
            match (reader.read_joints(set), reader.read_weights(set)) {
                (Some(j), Some(w)) => {
                    let j: Vec<[u16; 4]> = j.into_u16().collect();
                    let w: Vec<[f32; 4]> = w.into_f32().collect();
                    if j.len() != n || w.len() != n {
                        return Err(gltf_err(
                            path,
                            format!(
                                "{}: JOINTS_{set} or WEIGHTS_{set} count differs from POSITION",
                                where_()
                            ),
                        ));
                    }
                    sets.push((j, w));
                }
                (None, _) => return Err(unreadable(path, &ja, &jw)),
                (_, None) => return Err(unreadable(path, &wa, &ww)),
            }
        }
        let joint_count = skins.get(s).map_or(0, |s| s.joints.len());
        if !sets.is_empty() {
            stride = 4 * sets.len();
            joints.reserve(n * stride);
            weights.reserve(n * stride);
            for v in 0..n {
                let start = weights.len();
                for (j, w) in &sets {
                    for k in 0..4 {
                        let (jk, wk) = (j[v][k], w[v][k]);
                        if !(wk.is_finite() && wk >= 0.0) {
                            return Err(gltf_err(
                                path,
                                format!("{}: vertex {v} has weight {wk}", where_()),
                            ));
                        }
                        if wk > 0.0 && jk as usize >= joint_count {
                            return Err(gltf_err(
                                path,
                                format!(
                                    "{}: vertex {v} uses joint {jk} but the skin has {joint_count}",
                                    where_()
                                ),
                            ));
                        }
                        joints.push(if (jk as usize) < joint_count { jk } else { 0 });
                        weights.push(wk);
                    }
                }
                let sum: f32 = weights[start..].iter().sum();
                if sum > 0.0 {
                    weights[start..].iter_mut().for_each(|w| *w /= sum);
                }
            }
        }
    }
    Ok(PrimitiveData {
        node,
        skin: if stride > 0 { skin } else { None },
        positions,
        triangles,
        stride,
        joints,
        weights,
    })
}

/// Checks what the `gltf` crate's own validation takes for granted (each a panic, found by
/// fuzzing): it looks up each mesh primitive's POSITION accessor without checking its index,
/// and does not check animation channels' targets at all (node index and path).
fn check_before_validation(json: &gltf::json::Root, path: &Path) -> Result<(), IoError> {
    use gltf::json::validation::Checked;
    for (a, anim) in json.animations.iter().enumerate() {
        for (c, ch) in anim.channels.iter().enumerate() {
            let fail = |what: String| {
                gltf_err(path, format!("animation {a} channel {c}: its target {what}"))
            };
            if ch.target.node.value() >= json.nodes.len() {
                return Err(fail(format!(
                    "is node {} but the file has {}",
                    ch.target.node.value(),
                    json.nodes.len()
                )));
            }
            if !matches!(ch.target.path, Checked::Valid(_)) {
                return Err(fail(
                    "path is none of translation, rotation, scale and weights".into(),
                ));
            }
        }
    }
    let accessors = json.accessors.len();
    for (m, mesh) in json.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let position =
                prim.attributes.get(&Checked::Valid(gltf::json::mesh::Semantic::Positions));
            if let Some(index) = position
                && index.value() >= accessors
            {
                return Err(gltf_err(
                    path,
                    format!(
                        "mesh {m} primitive {p}: POSITION is accessor {} but the file has \
                         {accessors}",
                        index.value()
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Most elements of an accessor without a buffer view (zeros but for its sparse values): the
/// file does not bound their number, so this does.
const MAX_ZERO_FILLED: usize = 1 << 24;

/// Checks, before the `gltf` crate reads it, that an accessor holds what this use of it needs
/// (`types` of `dims`) and lies inside its buffer view, and the view inside its buffer: the
/// crate reads an accessor that overruns its view as absent, and one with a zero count, a
/// short stride or another element type than asked makes it panic.
fn check_accessor(
    acc: &gltf::Accessor<'_>,
    buffers: &[Vec<u8>],
    types: &[DataType],
    dims: Dimensions,
    what: &str,
    path: &Path,
) -> Result<(), IoError> {
    let fail =
        |message: String| gltf_err(path, format!("accessor {} ({what}): {message}", acc.index()));
    let count = acc.count();
    if count == 0 {
        return Err(fail("its count is 0 (at least 1)".into()));
    }
    if !types.contains(&acc.data_type()) || acc.dimensions() != dims {
        return Err(fail(format!(
            "holds {:?} of {:?}, expected {dims:?} of {}",
            acc.dimensions(),
            acc.data_type(),
            types.iter().map(|t| format!("{t:?}")).collect::<Vec<_>>().join(" or ")
        )));
    }
    let size = acc.size();
    match acc.view() {
        Some(view) => check_range(&view, acc.offset(), count, size, buffers).map_err(fail)?,
        None if count > MAX_ZERO_FILLED => {
            return Err(fail(format!(
                "{count} elements without a buffer view (at most {MAX_ZERO_FILLED})"
            )));
        }
        None => {}
    }
    if let Some(sparse) = acc.sparse() {
        let n = sparse.count();
        if n == 0 || n > count {
            return Err(fail(format!("{n} sparse values for {count} elements")));
        }
        let (indices, values) = (sparse.indices(), sparse.values());
        let index_size = indices.index_type().size();
        check_range(&indices.view(), indices.offset(), n, index_size, buffers)
            .map_err(|m| fail(format!("sparse indices: {m}")))?;
        check_range(&values.view(), values.offset(), n, size, buffers)
            .map_err(|m| fail(format!("sparse values: {m}")))?;
    }
    Ok(())
}

/// Checks that `count` elements of `size` bytes from byte `offset` of a buffer view lie
/// inside it (with its stride), and the view inside its buffer.
fn check_range(
    view: &gltf::buffer::View<'_>,
    offset: usize,
    count: usize,
    size: usize,
    buffers: &[Vec<u8>],
) -> Result<(), String> {
    let (v, b) = (view.index(), view.buffer().index());
    let buffer_len = buffers.get(b).map_or(0, Vec::len);
    let view_end = view.offset().checked_add(view.length());
    if view_end.is_none_or(|end| end > buffer_len) {
        return Err(format!(
            "buffer view {v} (bytes {} to {}) overruns buffer {b} ({buffer_len} bytes)",
            view.offset(),
            view_end.map_or_else(|| "overflow".into(), |e| e.to_string())
        ));
    }
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(format!(
            "buffer view {v} has a stride of {stride} bytes, less than the {size} of an element"
        ));
    }
    let end = stride
        .checked_mul(count - 1)
        .and_then(|x| x.checked_add(size))
        .and_then(|x| x.checked_add(offset));
    if end.is_none_or(|end| end > view.length()) {
        return Err(format!(
            "{count} elements of {size} bytes (stride {stride}) from byte {offset} overrun \
             buffer view {v} ({} bytes)",
            view.length()
        ));
    }
    Ok(())
}

/// An accessor that passed [`check_accessor`] and still could not be read.
fn unreadable(path: &Path, acc: &gltf::Accessor<'_>, what: &str) -> IoError {
    gltf_err(path, format!("accessor {} ({what}) cannot be read", acc.index()))
}

/// The data of every buffer: the GLB's binary chunk, a base64 data URI, or a file in the
/// glTF file's `folder` (`None`: the asset came from memory and has no folder).
fn load_buffers(
    document: &gltf::Document,
    mut blob: Option<Vec<u8>>,
    path: &Path,
    folder: Option<&Path>,
) -> Result<Vec<Vec<u8>>, IoError> {
    let mut out = Vec::with_capacity(document.buffers().len());
    for buffer in document.buffers() {
        let i = buffer.index();
        let fail = |message: String| gltf_err(path, format!("buffer {i}: {message}"));
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob
                .take()
                .ok_or_else(|| fail("the GLB binary chunk it refers to is missing".into()))?,
            gltf::buffer::Source::Uri(uri) => match uri.strip_prefix("data:") {
                Some(rest) => {
                    let Some((_, text)) = rest.split_once(";base64,") else {
                        return Err(fail("a data URI that is not base64".into()));
                    };
                    decode_base64(text).map_err(fail)?
                }
                None => {
                    let Some(folder) = folder else {
                        return Err(fail(format!(
                            "the external file {} cannot be read for an asset in memory (open \
                             the file, or embed the buffer)",
                            excerpt(uri)
                        )));
                    };
                    read_file(&confined(folder, uri).map_err(fail)?)?
                }
            },
        };
        if data.len() < buffer.length() {
            return Err(fail(format!(
                "{} bytes where the file declares {}",
                data.len(),
                buffer.length()
            )));
        }
        out.push(data);
    }
    Ok(out)
}

/// The path of a buffer's relative URI inside `folder`, or why it is refused: a scheme
/// (`file:`, `http:`), an absolute path, `..` past the folder, or a symbolic link out of it.
fn confined(folder: &Path, uri: &str) -> Result<PathBuf, String> {
    let quoted = excerpt(uri);
    let decoded = percent_decode(uri).map_err(|m| format!("URI {quoted}: {m}"))?;
    let outside = || {
        format!(
            "URI {quoted} leads out of the glTF file's folder; buffers are read only from files \
             in that folder, by relative URI"
        )
    };
    if decoded.contains(':') {
        return Err(outside());
    }
    let mut inside = PathBuf::new();
    for part in Path::new(&decoded).components() {
        match part {
            Component::Normal(p) => inside.push(p),
            Component::CurDir => {}
            Component::ParentDir => {
                if !inside.pop() {
                    return Err(outside());
                }
            }
            Component::RootDir | Component::Prefix(_) => return Err(outside()),
        }
    }
    if inside.as_os_str().is_empty() {
        return Err(format!("URI {quoted} names no file"));
    }
    let full = folder.join(&inside);
    // A symbolic link inside the folder may still lead out of it. A path that does not
    // resolve is left to the read, whose error names it.
    if let (Ok(root), Ok(real)) = (folder.canonicalize(), full.canonicalize()) {
        if !real.starts_with(&root) {
            return Err(outside());
        }
        return Ok(real);
    }
    Ok(full)
}

/// A URI with its `%XX` escapes decoded.
fn percent_decode(uri: &str) -> Result<String, String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
            let Some(b) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) else {
                return Err(format!("a '%' at byte {i} is not followed by two hex digits"));
            };
            out.push(b);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| "its escapes decode to bytes that are not UTF-8".into())
}

/// Standard (or URL-safe) base64, padding optional.
fn decode_base64(text: &str) -> Result<Vec<u8>, String> {
    let body = text.trim_end_matches('=');
    let mut out = Vec::with_capacity(body.len() / 4 * 3 + 3);
    let (mut acc, mut bits) = (0u32, 0u32);
    for (i, c) in body.bytes().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => {
                return Err(format!(
                    "character {i} of its base64 data is {}",
                    crate::error::excerpt_bytes(&[c])
                ));
            }
        };
        acc = (acc << 6) | v as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    if body.len() % 4 == 1 {
        return Err("its base64 data is cut short".into());
    }
    Ok(out)
}

/// The value of a channel at time `t` (x y z [w]).
fn sample(ch: &Channel, t: f32) -> Vec4 {
    let comps = if ch.target == Target::Rotation { 4 } else { 3 };
    let cubic = ch.interpolation == Interpolation::CubicSpline;
    let per_key = if cubic { 3 } else { 1 };
    // The value (not the tangents) of key k, and a tangent (0: in, 2: out) for splines.
    let get = |k: usize, part: usize| -> Vec4 {
        let base = (k * per_key + if cubic { part } else { 0 }) * comps;
        let v = &ch.values[base..base + comps];
        if comps == 4 {
            Vec4::new(v[0], v[1], v[2], v[3])
        } else {
            Vec4::new(v[0], v[1], v[2], 0.0)
        }
    };
    let times = &ch.times;
    let last = times.len() - 1;
    // NaN times hold the first key, like times before the clip.
    if t <= times[0] || t.is_nan() {
        return get(0, 1);
    }
    if t >= times[last] {
        return get(last, 1);
    }
    // times[i] <= t < times[i + 1]
    let i = times.partition_point(|&x| x <= t).saturating_sub(1).min(last - 1);
    let dt = times[i + 1] - times[i];
    let s = if dt > 0.0 { ((t - times[i]) / dt).clamp(0.0, 1.0) } else { 0.0 };
    match ch.interpolation {
        Interpolation::Step => get(i, 1),
        Interpolation::Linear => {
            let (a, b) = (get(i, 1), get(i + 1, 1));
            if ch.target == Target::Rotation { slerp(a, b, s) } else { a.lerp(b, s) }
        }
        Interpolation::CubicSpline => {
            let (v0, b0) = (get(i, 1), get(i, 2));
            let (v1, a1) = (get(i + 1, 1), get(i + 1, 0));
            let (s2, s3) = (s * s, s * s * s);
            let v = v0 * (2.0 * s3 - 3.0 * s2 + 1.0)
                + b0 * (dt * (s3 - 2.0 * s2 + s))
                + v1 * (-2.0 * s3 + 3.0 * s2)
                + a1 * (dt * (s3 - s2));
            if ch.target == Target::Rotation { v.normalize_or(Vec4::W) } else { v }
        }
    }
}

/// Spherical linear interpolation of unit quaternions (x y z w), along the shorter arc.
fn slerp(a: Vec4, b: Vec4, s: f32) -> Vec4 {
    let a = a.normalize_or(Vec4::W);
    let mut b = b.normalize_or(Vec4::W);
    let mut d = a.dot(b);
    if d < 0.0 {
        b = -b;
        d = -d;
    }
    if d > 0.9995 {
        return a.lerp(b, s).normalize_or(Vec4::W);
    }
    let theta = d.min(1.0).acos();
    let sin = theta.sin();
    (a * ((1.0 - s) * theta).sin() / sin + b * (s * theta).sin() / sin).normalize_or(Vec4::W)
}

/// Reads a glTF or GLB file's default scene in its rest pose, vertices unmerged.
pub fn read_gltf_mesh(path: &Path) -> Result<TriMesh, IoError> {
    GltfAsset::open(path)?.posed_mesh(None, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(
        interpolation: Interpolation,
        target: Target,
        times: Vec<f32>,
        values: Vec<f32>,
    ) -> Channel {
        Channel { node: 0, target, interpolation, times, values }
    }

    #[test]
    fn linear_step_and_clamping() {
        let ch = channel(
            Interpolation::Linear,
            Target::Translation,
            vec![1.0, 3.0],
            vec![0.0, 0.0, 0.0, 2.0, 4.0, 6.0],
        );
        assert_eq!(sample(&ch, 0.0), Vec4::ZERO);
        assert_eq!(sample(&ch, 2.0), Vec4::new(1.0, 2.0, 3.0, 0.0));
        assert_eq!(sample(&ch, 9.0), Vec4::new(2.0, 4.0, 6.0, 0.0));
        let st = Channel { interpolation: Interpolation::Step, ..ch };
        assert_eq!(sample(&st, 2.9), Vec4::ZERO);
        assert_eq!(sample(&st, 3.0), Vec4::new(2.0, 4.0, 6.0, 0.0));
    }

    #[test]
    fn slerp_halfway_is_half_the_angle() {
        let a = Quat::IDENTITY;
        let b = Quat::from_rotation_y(1.0);
        let ch = channel(
            Interpolation::Linear,
            Target::Rotation,
            vec![0.0, 1.0],
            [a.to_array(), b.to_array()].concat(),
        );
        let q = Quat::from_vec4(sample(&ch, 0.25));
        assert!(q.angle_between(Quat::from_rotation_y(0.25)) < 1e-5);
    }

    #[test]
    fn cubic_spline_matches_hermite_of_a_cubic() {
        // x(t) = t^3 on [0, 2]: values 0, 8; tangents (dx/dt) 0 and 12.
        let values = vec![
            0.0, 0.0, 0.0, /* in */ 0.0, 0.0, 0.0, /* value */ 0.0, 0.0,
            0.0, /* out */
            12.0, 0.0, 0.0, 8.0, 0.0, 0.0, 12.0, 0.0, 0.0,
        ];
        let ch = channel(Interpolation::CubicSpline, Target::Translation, vec![0.0, 2.0], values);
        for t in [0.0f32, 0.5, 1.0, 1.5, 2.0] {
            assert!((sample(&ch, t).x - t * t * t).abs() < 1e-4, "t = {t}");
        }
    }
}
