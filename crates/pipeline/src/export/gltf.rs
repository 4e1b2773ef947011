//! glTF 2.0 binary (`.glb`): one node per body with its cell mesh and a TRS animation.
//!
//! Layout of the file:
//!
//! - a parent node `cells` whose children are one node per body, named as [`body_names`];
//! - one mesh per template cell used (shared by the bodies of that cell, and per colour when
//!   [`BodyAttributes`](super::BodyAttributes) give colours), positions relative to the
//!   cell's rest centroid, so that the node's translation is the centroid's world position;
//! - flat normals: every face has its own vertices. Cells are convex polyhedra whose sharp
//!   facets are what makes them read as cells; smooth (averaged) normals would shade each one
//!   like a pebble and hide the facets. The price is about three times the vertices of a
//!   shared-vertex mesh (each corner belongs to three faces);
//! - optionally ([`GltfSettings::planar_uvs`]) `TEXCOORD_0`: a planar projection of each face
//!   on the plane of its dominant axis, one unit per metre, for tiling materials;
//! - one animation `simulation`: per body a LINEAR translation and rotation channel keyed at
//!   the stamps' times (seconds), and, for bodies hidden at some exported frame, a STEP scale
//!   channel that is 0 while hidden and 1 otherwise (glTF has no visibility property; a zero
//!   scale is what three.js, Blender and the engines all play);
//! - node `extras`: `{"body", "cell", "released_frame", "released_time", "attached",
//!   "hidden"}` where `attached` and `hidden` are inclusive runs `[first, last]` of frame
//!   numbers during which the state holds, and `released_*` the first exported frame at which
//!   the body is not attached (`null` if it stays attached);
//! - the scene's `extras`: `{"fps", "frames"}` with the exported frame numbers;
//! - in a morph (nodes layout), each morphing body's node has a mesh of its own with five
//!   morph targets and a LINEAR `weights` channel that give its changing shape (see
//!   [`push_morph_meshes`]); the skinned layout keeps every cell's own shape.
//!
//! Buffers are packed into the GLB `BIN` chunk, every view 4-byte aligned; POSITION accessors
//! and the animation input carry `min`/`max` as the specification requires.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use gltf::json;
use json::validation::{Checked::Valid, USize64};
use tessera_core::CellState;
use tessera_core::glam::DVec3;

use super::common::{self, Checked, FlatMesh, body_names, flag_runs, release};
use super::morph::BodyShapes;
use super::{ExportError, ExportInput, ExportSummary, FrameRange, Progress};

/// Settings of [`export_gltf`].
#[derive(Debug, Clone, PartialEq)]
pub struct GltfSettings {
    /// Frames to export. Default: all.
    pub frames: FrameRange,
    /// Add a STEP scale channel (0 while hidden) to bodies hidden at some exported frame.
    /// Default: `true`. When `false`, hidden bodies stay visible.
    pub hidden_as_scale: bool,
    /// Write the per-body state runs (`attached`, `hidden`, `released_*`) into node
    /// `extras`. Default: `true`.
    pub state_extras: bool,
    /// Base colour (linear RGB, \[0, 1\]) of the material used when no per-body colours are
    /// given. Default: `[0.8, 0.8, 0.8]`.
    pub base_color: [f32; 3],
    /// How cells become glTF objects. Default: [`GltfLayout::Nodes`].
    pub layout: GltfLayout,
    /// Roughness of the materials, \[0, 1\]. Default: 0.7.
    pub roughness: f32,
    /// Add `TEXCOORD_0`, a planar projection of each face on the plane of its dominant axis
    /// (one unit per metre), for tiling textures. Default: `false` (the materials use no
    /// texture, and the validator reports unused coordinates).
    pub planar_uvs: bool,
}

impl Default for GltfSettings {
    fn default() -> Self {
        GltfSettings {
            frames: FrameRange::ALL,
            hidden_as_scale: true,
            state_extras: true,
            base_color: [0.8, 0.8, 0.8],
            layout: GltfLayout::Nodes,
            roughness: 0.7,
            planar_uvs: false,
        }
    }
}

/// How the cells of a glTF file are laid out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GltfLayout {
    /// One node per cell with its own mesh, animated (the default): every cell is an object
    /// in every program.
    #[default]
    Nodes,
    /// Skinned meshes of [`SKIN_CELLS`] cells each, one joint per cell: the joints carry the
    /// cells' names and animation, and each cell's vertices follow its joint. The same
    /// animation in every player, and what Blender's glTF importer reads fastest (the demo's
    /// 5000 cells as 20 armatures of 250 bones); cells are bones there, not objects.
    Skinned,
}

/// Cells per skinned mesh in [`GltfLayout::Skinned`]: Blender's importer slows down with
/// both many bones per armature and many armatures, and is fastest near this size.
pub const SKIN_CELLS: usize = 250;

/// Writes the recording as a GLB file at `path` (through a temporary file renamed into
/// place). Progress counts bodies.
pub fn export_gltf(
    input: &ExportInput<'_>,
    settings: &GltfSettings,
    path: &Path,
    progress: Progress<'_>,
) -> Result<ExportSummary, ExportError> {
    let mut summary = ExportSummary::default();
    let written = common::write_file_atomic(path, |out| {
        summary = write_gltf_to(input, settings, out, path, progress)?;
        Ok(())
    })?;
    // The file's bytes, counted once by `add_file`.
    summary.bytes = 0;
    summary.add_file(path, written);
    Ok(summary)
}

/// Writes the recording as GLB bytes to `out`. Progress counts bodies.
pub fn write_gltf<W: Write>(
    input: &ExportInput<'_>,
    settings: &GltfSettings,
    mut out: W,
    progress: Progress<'_>,
) -> Result<ExportSummary, ExportError> {
    write_gltf_to(input, settings, &mut out, Path::new("<writer>"), progress)
}

fn write_gltf_to(
    input: &ExportInput<'_>,
    settings: &GltfSettings,
    out: &mut dyn Write,
    path: &Path,
    mut progress: Progress<'_>,
) -> Result<ExportSummary, ExportError> {
    if !(0.0..=1.0).contains(&settings.roughness) {
        return Err(ExportError::BadSetting {
            name: "roughness",
            value: settings.roughness.to_string(),
            reason: "must be in [0, 1]",
        });
    }
    let c = common::check(input, settings.frames)?;
    for &f in &c.frames {
        let time = c.time(f);
        if time < 0.0 {
            return Err(ExportError::BadTime { frame: c.number(f), time, format: "glTF" });
        }
    }
    // The order of the sections below is the order of the file's materials, meshes, views
    // and accessors.
    let mut glb = GlbBuilder::new();
    let material_of_body = push_materials(&mut glb, &c, settings);
    if settings.layout == GltfLayout::Skinned {
        return write_skinned(glb, &c, settings, &material_of_body, out, path, progress);
    }
    let shapes = BodyShapes::new(c.tess, input.morph.as_ref(), c.bodies)?;
    let rigid: Vec<bool> = (0..c.bodies).map(|b| shapes.of(b).is_none()).collect();
    let meshes = push_meshes(&mut glb, &c, settings, &material_of_body, &rigid);
    let morphs = push_morph_meshes(&mut glb, &c, &shapes, &material_of_body);
    let keys = push_keys(&mut glb, &c, settings);
    let names = body_names(c.rec);
    let mut animation = new_animation();
    let mut children = Vec::with_capacity(c.bodies);
    let mut hidden_rank = 0usize;
    for b in 0..c.bodies {
        let node = json::Index::<json::Node>::new(glb.root.nodes.len() as u32);
        children.push(node);
        let morph = morphs.of_body.get(&b);
        let mesh = morph.map_or_else(|| meshes.mesh_of[&(c.cell(b), material_of_body[b])], |m| m.0);
        glb.root.nodes.push(body_node(&c, settings, &keys, b, Some(mesh), names[b].clone())?);
        hidden_rank += keys.push_channels(&mut glb, &mut animation, node, b, hidden_rank);
        if let Some(&(_, weights)) = morph {
            push_weights_channel(&mut animation, keys.time_acc, weights, node);
        }
        if let Some(p) = progress.as_mut()
            && (b % 256 == 255 || b + 1 == c.bodies)
        {
            p(b + 1, c.bodies);
        }
    }
    let done = Cells {
        children,
        roots: Vec::new(),
        animation,
        vertices: meshes.vertices + morphs.vertices,
        triangles: meshes.triangles + morphs.triangles,
    };
    finish_file(glb, &c, done, out, path)
}

/// Morph targets of a morphing body's mesh ([`push_morph_meshes`]).
const MORPH_TARGETS: usize = 5;

/// The morphing bodies' meshes ([`push_morph_meshes`]).
struct MorphMeshes {
    /// Per morphing body: its mesh and the accessor of its weights (five per frame).
    of_body: HashMap<usize, (json::Index<json::Mesh>, json::Index<json::Accessor>)>,
    vertices: usize,
    triangles: usize,
}

/// A mesh of its own for every morphing body: its morph shape's triangles, positions at the
/// start (its cell, relative to the cell's rest centroid), no normals (glTF readers then
/// shade flat from the positions, which is right for every blend), and five morph targets
/// whose weights give the shape exactly at every frame (see tessera-effects'
/// `MorphShape::vertices_at`; `s` is the blend, `k` the volume's scale, `c0`, `c1` the two
/// cells' centroids): `to - from` weighted `s`; for `k < 1` `c0 - from` and `c1 - to`
/// weighted `(1 - k)(1 - s)` and `(1 - k) s`; for `k > 1` `from - c0` and `to - c1` weighted
/// `(k - 1)(1 - s)` and `(k - 1) s`. So no weight is negative: Blender 5.2's importer widens a
/// shape key's slider range from the first key's weight only and clamps later keys to it
/// (measured: three signed targets came out at the raw Minkowski volume there). Between
/// frames the weights are interpolated linearly.
fn push_morph_meshes(
    glb: &mut GlbBuilder,
    c: &Checked<'_>,
    shapes: &BodyShapes,
    material_of_body: &[usize],
) -> MorphMeshes {
    use json::accessor::{ComponentType, Type};
    use json::buffer::Target;
    use json::mesh::Semantic;
    let bodies: Vec<usize> = (0..c.bodies).filter(|&b| shapes.of(b).is_some()).collect();
    let mut out = MorphMeshes { of_body: HashMap::new(), vertices: 0, triangles: 0 };
    if bodies.is_empty() {
        return out;
    }
    // Every body's arrays, packed: base positions, the five targets, indices, weights.
    let mut arrays: [Vec<f32>; 6] = Default::default();
    let (mut indices, mut weights) = (Vec::new(), Vec::new());
    let mut ranges = Vec::with_capacity(bodies.len());
    for &b in &bodies {
        let Some(m) = shapes.of(b) else { continue };
        let shape = &m.shape;
        let origin = c.centroid(b);
        let [c0, c1] = shape.end_centroids;
        let start = arrays[0].len() / 3;
        for (&from, &to) in shape.from.iter().zip(&shape.to) {
            let vectors = [from - origin, to - from, c0 - from, c1 - to, from - c0, to - c1];
            for (array, v) in arrays.iter_mut().zip(vectors) {
                array.extend_from_slice(&v.as_vec3().to_array());
            }
        }
        let first_index = indices.len();
        indices.extend(shape.triangles.iter().flatten().copied());
        let first_weight = weights.len();
        for &f in &c.frames {
            let s = shapes.blend(b, c.time(f)).unwrap_or(0.0);
            let k = shape.scale_at(s);
            let (shrink, grow) = ((1.0 - k).max(0.0), (k - 1.0).max(0.0));
            let w = [s, shrink * (1.0 - s), shrink * s, grow * (1.0 - s), grow * s];
            weights.extend(w.map(|x| x as f32));
        }
        ranges.push((b, start, shape.from.len(), first_index, shape.triangles.len(), first_weight));
    }
    let views: Vec<json::Index<json::buffer::View>> = arrays
        .iter()
        .map(|a| glb.strided_view(&f32_bytes(a), Some(Target::ArrayBuffer), Some(12)))
        .collect();
    let mut index_bytes = Vec::with_capacity(indices.len() * 4);
    for i in &indices {
        index_bytes.extend_from_slice(&i.to_le_bytes());
    }
    let index_view = glb.view(&index_bytes, Some(Target::ElementArrayBuffer));
    let weight_view = glb.view(&f32_bytes(&weights), None);
    let names = body_names(c.rec);
    for (b, start, count, first_index, triangles, first_weight) in ranges {
        let bounds = |a: &[f32]| {
            let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
            for p in a[3 * start..3 * (start + count)].chunks_exact(3) {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            (serde_json::json!(lo), serde_json::json!(hi))
        };
        let vec3 = |glb: &mut GlbBuilder, k: usize| {
            let (min, max) = bounds(&arrays[k]);
            glb.accessor(Acc {
                view: views[k],
                offset: start * 12,
                count,
                component: ComponentType::F32,
                kind: Type::Vec3,
                min: Some(min),
                max: Some(max),
            })
        };
        let position = vec3(glb, 0);
        let targets: Vec<json::mesh::MorphTarget> = (1..6)
            .map(|k| json::mesh::MorphTarget {
                positions: Some(vec3(glb, k)),
                normals: None,
                tangents: None,
            })
            .collect();
        let index = glb.accessor(Acc {
            view: index_view,
            offset: first_index * 4,
            count: triangles * 3,
            component: ComponentType::U32,
            kind: Type::Scalar,
            min: None,
            max: None,
        });
        let weight = glb.accessor(Acc {
            view: weight_view,
            offset: first_weight * 4,
            count: c.frames.len() * MORPH_TARGETS,
            component: ComponentType::F32,
            kind: Type::Scalar,
            min: None,
            max: None,
        });
        let mesh = json::Index::new(glb.root.meshes.len() as u32);
        glb.root.meshes.push(json::Mesh {
            extensions: None,
            extras: None,
            name: Some(format!("{}_morph", names[b])),
            primitives: vec![json::mesh::Primitive {
                attributes: [(Valid(Semantic::Positions), position)].into_iter().collect(),
                extensions: None,
                extras: None,
                indices: Some(index),
                material: Some(json::Index::new(material_of_body[b] as u32)),
                mode: Valid(json::mesh::Mode::Triangles),
                targets: Some(targets),
            }],
            weights: Some(vec![0.0; MORPH_TARGETS]),
        });
        out.of_body.insert(b, (mesh, weight));
        out.vertices += count;
        out.triangles += triangles;
    }
    out
}

/// A morphing body's LINEAR weights channel ([`MORPH_TARGETS`] weights per key).
fn push_weights_channel(
    animation: &mut json::Animation,
    times: json::Index<json::Accessor>,
    output: json::Index<json::Accessor>,
    node: json::Index<json::Node>,
) {
    use json::animation::{Interpolation, Property};
    let path = Property::MorphTargetWeights;
    push_channel(animation, times, output, node, path, Interpolation::Linear);
}

/// A sampler of `output` keyed at `times`, and the channel that drives `node`'s `path` with it.
fn push_channel(
    animation: &mut json::Animation,
    times: json::Index<json::Accessor>,
    output: json::Index<json::Accessor>,
    node: json::Index<json::Node>,
    path: json::animation::Property,
    interpolation: json::animation::Interpolation,
) {
    let sampler = json::Index::new(animation.samplers.len() as u32);
    animation.samplers.push(json::animation::Sampler {
        extensions: None,
        extras: None,
        input: times,
        interpolation: Valid(interpolation),
        output,
    });
    animation.channels.push(json::animation::Channel {
        sampler,
        target: json::animation::Target { extensions: None, extras: None, node, path: Valid(path) },
        extensions: None,
        extras: None,
    });
}

/// What a layout made: the children of the `cells` node, other root nodes, the animation, and
/// the vertices and triangles of its meshes.
struct Cells {
    children: Vec<json::Index<json::Node>>,
    roots: Vec<json::Index<json::Node>>,
    animation: json::Animation,
    vertices: usize,
    triangles: usize,
}

/// Adds the `cells` node, the animation and the scene, and writes the file.
fn finish_file(
    mut glb: GlbBuilder,
    c: &Checked<'_>,
    cells: Cells,
    out: &mut dyn Write,
    path: &Path,
) -> Result<ExportSummary, ExportError> {
    let parent = json::Index::<json::Node>::new(glb.root.nodes.len() as u32);
    glb.root.nodes.push(json::Node {
        name: Some("cells".into()),
        children: Some(cells.children),
        ..Default::default()
    });
    glb.root.animations.push(cells.animation);
    let mut nodes = vec![parent];
    nodes.extend(cells.roots);
    push_scene(&mut glb, c, nodes)?;
    let bytes = glb.finish(out, path)?;
    Ok(ExportSummary {
        bytes,
        frames: c.frames.len(),
        bodies: c.bodies,
        vertices: cells.vertices,
        faces: cells.triangles,
        ..Default::default()
    })
}

/// The animation all cells' channels go into.
fn new_animation() -> json::Animation {
    json::Animation {
        extensions: None,
        extras: None,
        channels: Vec::new(),
        name: Some("simulation".into()),
        samplers: Vec::new(),
    }
}

/// The scene, with `nodes` at its root and the frame rate and frame numbers as extras.
fn push_scene(
    glb: &mut GlbBuilder,
    c: &Checked<'_>,
    nodes: Vec<json::Index<json::Node>>,
) -> Result<(), ExportError> {
    let frames: Vec<i64> = c.frames.iter().map(|&f| c.number(f)).collect();
    glb.root.scenes.push(json::Scene {
        extensions: None,
        extras: Some(raw_json(&serde_json::json!({ "fps": c.rec.fps, "frames": frames }))?),
        name: Some("tessera".into()),
        nodes,
    });
    glb.root.scene = Some(json::Index::new(0));
    Ok(())
}

/// [`GltfLayout::Skinned`]: per group of [`SKIN_CELLS`] bodies, a root node `cells_GGG` whose
/// children are the bodies' joints (named, animated and with extras as the nodes of the
/// other layout), a skin over them (inverse bind matrices: minus each rest centroid), and a
/// node `cells_GGG_mesh` at the scene's root with the group's mesh: every body's cell at
/// rest (corners shared, no normals, so shaded flat; with planar UVs, a corner per face and
/// its normal), one primitive per material, each vertex weighted 1 on its body's joint.
fn write_skinned(
    mut glb: GlbBuilder,
    c: &Checked<'_>,
    settings: &GltfSettings,
    material_of_body: &[usize],
    out: &mut dyn Write,
    path: &Path,
    mut progress: Progress<'_>,
) -> Result<ExportSummary, ExportError> {
    use json::accessor::{ComponentType, Type};
    use json::buffer::Target;
    use json::mesh::Semantic;
    let keys = push_keys(&mut glb, c, settings);
    let names = body_names(c.rec);
    let mut cell_mesh: HashMap<usize, FlatMesh> = HashMap::new();
    let mut animation = new_animation();
    let (mut vertices, mut triangles) = (0usize, 0usize);
    let (mut roots, mut mesh_nodes) = (Vec::new(), Vec::new());
    let mut hidden_rank = 0usize;
    for (g, start) in (0..c.bodies).step_by(SKIN_CELLS).enumerate() {
        let bodies = start..(start + SKIN_CELLS).min(c.bodies);
        // The joints, animated.
        let mut joints = Vec::with_capacity(bodies.len());
        let mut bind = Vec::with_capacity(bodies.len() * 16);
        for b in bodies.clone() {
            let node = json::Index::<json::Node>::new(glb.root.nodes.len() as u32);
            joints.push(node);
            glb.root.nodes.push(body_node(c, settings, &keys, b, None, names[b].clone())?);
            hidden_rank += keys.push_channels(&mut glb, &mut animation, node, b, hidden_rank);
            let o = c.centroid(b).as_vec3();
            bind.extend_from_slice(&[
                1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -o.x, -o.y, -o.z, 1.0,
            ]);
        }
        let root = json::Index::<json::Node>::new(glb.root.nodes.len() as u32);
        glb.root.nodes.push(json::Node {
            name: Some(format!("cells_{g:03}")),
            children: Some(joints.clone()),
            ..Default::default()
        });
        roots.push(root);
        let bind_view = glb.view(&f32_bytes(&bind), None);
        let ibm = glb.accessor(Acc {
            view: bind_view,
            offset: 0,
            count: joints.len(),
            component: ComponentType::F32,
            kind: Type::Mat4,
            min: None,
            max: None,
        });
        let skin = json::Index::<json::Skin>::new(glb.root.skins.len() as u32);
        glb.root.skins.push(json::Skin {
            extensions: None,
            extras: None,
            inverse_bind_matrices: Some(ibm),
            joints,
            name: Some(format!("cells_{g:03}")),
            skeleton: Some(root),
        });
        // The group's mesh: per material, every body's cell at rest and its joint.
        let mut materials: Vec<usize> = bodies.clone().map(|b| material_of_body[b]).collect();
        materials.sort_unstable();
        materials.dedup();
        let mut parts = Vec::with_capacity(materials.len());
        for &material in &materials {
            let mut part = FlatMesh::default();
            let mut joint_of_vertex: Vec<u16> = Vec::new();
            for (j, b) in bodies.clone().enumerate() {
                if material_of_body[b] != material {
                    continue;
                }
                let cell = c.cell(b);
                let m = cell_mesh.entry(cell).or_insert_with(|| {
                    if settings.planar_uvs {
                        common::flat_mesh(c.tess, cell, DVec3::ZERO)
                    } else {
                        shared_mesh(c, cell)
                    }
                });
                let base = part.positions.len() as u32;
                part.positions.extend_from_slice(&m.positions);
                part.normals.extend_from_slice(&m.normals);
                part.uvs.extend_from_slice(&m.uvs);
                part.indices.extend(m.indices.iter().map(|i| i + base));
                joint_of_vertex.extend(std::iter::repeat_n(j as u16, m.positions.len()));
            }
            parts.push((material, part, joint_of_vertex));
        }
        let packed: Vec<(&FlatMesh, Vec<&[[f32; 2]]>)> = parts
            .iter()
            .map(|(_, m, _)| {
                (m, if settings.planar_uvs { vec![m.uvs.as_slice()] } else { Vec::new() })
            })
            .collect();
        let accessors = glb.pack_meshes(&packed);
        let mut primitives = Vec::with_capacity(parts.len());
        for ((material, part, joint_of_vertex), mut acc) in parts.iter().zip(accessors) {
            let n = part.positions.len();
            vertices += n;
            triangles += part.indices.len() / 3;
            let mut joint_bytes = Vec::with_capacity(n * 8);
            let mut weight_bytes = Vec::with_capacity(n * 16);
            for &j in joint_of_vertex {
                for k in [j, 0, 0, 0] {
                    joint_bytes.extend_from_slice(&k.to_le_bytes());
                }
                weight_bytes.extend_from_slice(&f32_bytes(&[1.0, 0.0, 0.0, 0.0]));
            }
            let jv = glb.strided_view(&joint_bytes, Some(Target::ArrayBuffer), Some(8));
            let wv = glb.strided_view(&weight_bytes, Some(Target::ArrayBuffer), Some(16));
            let vertex_acc = |view, component| Acc {
                view,
                offset: 0,
                count: n,
                component,
                kind: Type::Vec4,
                min: None,
                max: None,
            };
            let joints = glb.accessor(vertex_acc(jv, ComponentType::U16));
            let weights = glb.accessor(vertex_acc(wv, ComponentType::F32));
            acc.attributes.push((Semantic::Joints(0), joints));
            acc.attributes.push((Semantic::Weights(0), weights));
            primitives.push(acc.primitive(json::Index::new(*material as u32)));
        }
        let mesh = json::Index::<json::Mesh>::new(glb.root.meshes.len() as u32);
        glb.root.meshes.push(json::Mesh {
            extensions: None,
            extras: None,
            name: Some(format!("cells_{g:03}")),
            primitives,
            weights: None,
        });
        mesh_nodes.push(json::Index::<json::Node>::new(glb.root.nodes.len() as u32));
        glb.root.nodes.push(json::Node {
            name: Some(format!("cells_{g:03}_mesh")),
            mesh: Some(mesh),
            skin: Some(skin),
            ..Default::default()
        });
        if let Some(p) = progress.as_mut() {
            p(bodies.end, c.bodies);
        }
    }
    let done = Cells { children: roots, roots: mesh_nodes, animation, vertices, triangles };
    finish_file(glb, c, done, out, path)
}

/// Cell `cell` at rest with each corner shared by its faces and no normals: the players
/// shade a primitive without normals flat (as the glTF specification requires), so it looks
/// like [`common::flat_mesh`] with about a third of the vertices, which is what the skinned
/// layout's import time in Blender grows with.
fn shared_mesh(c: &Checked<'_>, cell: usize) -> FlatMesh {
    let poly = c.tess.polyhedra.cell(cell);
    let mut m = FlatMesh {
        positions: poly.vertices.iter().map(|v| v.as_vec3().to_array()).collect(),
        ..Default::default()
    };
    for face in poly.faces() {
        if face.len() < 3 || common::face_normal(poly.vertices, face).is_none() {
            continue;
        }
        for k in 1..face.len() - 1 {
            m.indices.extend_from_slice(&[face[0], face[k], face[k + 1]]);
        }
    }
    m
}

/// Materials: one, or one per distinct body colour in order of first use. Returns each
/// body's material.
fn push_materials(glb: &mut GlbBuilder, c: &Checked<'_>, settings: &GltfSettings) -> Vec<usize> {
    let mut material_of_body = vec![0usize; c.bodies];
    let mut colors: Vec<[f32; 3]> = Vec::new();
    match c.colors {
        None => colors.push(settings.base_color),
        Some(list) => {
            let mut index: HashMap<[u32; 3], usize> = HashMap::new();
            for (b, col) in list.iter().enumerate() {
                let col = col.map(|x| if x.is_finite() { x.clamp(0.0, 1.0) } else { 0.0 });
                let key = col.map(f32::to_bits);
                material_of_body[b] = *index.entry(key).or_insert_with(|| {
                    colors.push(col);
                    colors.len() - 1
                });
            }
        }
    }
    for (i, col) in colors.iter().enumerate() {
        glb.root.materials.push(json::Material {
            name: Some(format!("cells_{i}")),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor([
                    col[0], col[1], col[2], 1.0,
                ]),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(settings.roughness),
                ..Default::default()
            },
            ..Default::default()
        });
    }
    material_of_body
}

/// The meshes of a file and what they hold.
struct Meshes {
    /// The mesh of each (cell, material).
    mesh_of: HashMap<(usize, usize), json::Index<json::Mesh>>,
    vertices: usize,
    triangles: usize,
}

/// Meshes: one per (cell, material) in order of first use by a body (of the bodies marked
/// in `uses`); the geometry once per cell, packed into shared views.
fn push_meshes(
    glb: &mut GlbBuilder,
    c: &Checked<'_>,
    settings: &GltfSettings,
    material_of_body: &[usize],
    uses: &[bool],
) -> Meshes {
    let mut mesh_of: HashMap<(usize, usize), json::Index<json::Mesh>> = HashMap::new();
    let mut order: Vec<(usize, usize)> = Vec::new();
    for (b, &material) in material_of_body.iter().enumerate() {
        if !uses[b] {
            continue;
        }
        let key = (c.cell(b), material);
        if let std::collections::hash_map::Entry::Vacant(e) = mesh_of.entry(key) {
            e.insert(json::Index::new(order.len() as u32));
            order.push(key);
        }
    }
    let mut cells: Vec<usize> = Vec::new();
    let mut slot_of_cell: HashMap<usize, usize> = HashMap::new();
    for &(cell, _) in &order {
        slot_of_cell.entry(cell).or_insert_with(|| {
            cells.push(cell);
            cells.len() - 1
        });
    }
    let meshes: Vec<FlatMesh> =
        cells.iter().map(|&cell| common::flat_mesh(c.tess, cell, c.tess.centroids[cell])).collect();
    let vertices: usize = meshes.iter().map(|m| m.positions.len()).sum();
    let triangles: usize = meshes.iter().map(|m| m.indices.len() / 3).sum();
    let packed: Vec<(&FlatMesh, Vec<&[[f32; 2]]>)> = meshes
        .iter()
        .map(|m| (m, if settings.planar_uvs { vec![m.uvs.as_slice()] } else { Vec::new() }))
        .collect();
    let accessors = glb.pack_meshes(&packed);
    for &(cell, material) in &order {
        let acc = &accessors[slot_of_cell[&cell]];
        glb.root.meshes.push(json::Mesh {
            extensions: None,
            extras: None,
            name: Some(format!("cell_{cell:05}")),
            primitives: vec![acc.primitive(json::Index::new(material as u32))],
            weights: None,
        });
    }
    Meshes { mesh_of, vertices, triangles }
}

/// The animation's keys: the times and one view per path, each body's keys contiguous.
struct Keys {
    frames: usize,
    time_acc: json::Index<json::Accessor>,
    translations: json::Index<json::buffer::View>,
    rotations: json::Index<json::buffer::View>,
    /// Only when some body is hidden at some frame.
    scales: Option<json::Index<json::buffer::View>>,
    /// Per body, whether it has a scale channel.
    hidden: Vec<bool>,
}

fn push_keys(glb: &mut GlbBuilder, c: &Checked<'_>, settings: &GltfSettings) -> Keys {
    let nf = c.frames.len();
    let times: Vec<f32> = c.frames.iter().map(|&f| c.time(f) as f32).collect();
    let (tmin, tmax) = (times[0], times[nf - 1]);
    let time_view = glb.view(&f32_bytes(&times), None);
    let time_acc = glb.accessor(Acc {
        view: time_view,
        offset: 0,
        count: nf,
        component: json::accessor::ComponentType::F32,
        kind: json::accessor::Type::Scalar,
        min: Some(serde_json::json!([tmin])),
        max: Some(serde_json::json!([tmax])),
    });
    let hidden: Vec<bool> = (0..c.bodies)
        .map(|b| {
            settings.hidden_as_scale
                && c.frames.iter().any(|&f| c.state(f, b).contains(CellState::HIDDEN))
        })
        .collect();
    let mut translations = Vec::with_capacity(c.bodies * nf * 3);
    let mut rotations = Vec::with_capacity(c.bodies * nf * 4);
    let mut scales = Vec::new();
    for (b, &ever_hidden) in hidden.iter().enumerate() {
        for &f in &c.frames {
            let (t, q) = c.centred_pose(f, b);
            translations.extend_from_slice(&t.to_array());
            rotations.extend_from_slice(&q.to_array());
            if ever_hidden {
                let s = if c.state(f, b).contains(CellState::HIDDEN) { 0.0 } else { 1.0 };
                scales.extend_from_slice(&[s, s, s]);
            }
        }
    }
    Keys {
        frames: nf,
        time_acc,
        translations: glb.view(&f32_bytes(&translations), None),
        rotations: glb.view(&f32_bytes(&rotations), None),
        scales: (!scales.is_empty()).then(|| glb.view(&f32_bytes(&scales), None)),
        hidden,
    }
}

impl Keys {
    /// Body `b`'s channels (translation, rotation and, for a body with hidden frames, scale,
    /// `hidden_rank` being the number of such bodies before it); returns 1 when it has a
    /// scale channel.
    fn push_channels(
        &self,
        glb: &mut GlbBuilder,
        animation: &mut json::Animation,
        node: json::Index<json::Node>,
        b: usize,
        hidden_rank: usize,
    ) -> usize {
        use json::accessor::Type;
        use json::animation::{Interpolation, Property};
        let nf = self.frames;
        let mut channel = |view, offset, kind, path, interpolation| {
            let output = glb.accessor(Acc {
                view,
                offset,
                count: nf,
                component: json::accessor::ComponentType::F32,
                kind,
                min: None,
                max: None,
            });
            push_channel(animation, self.time_acc, output, node, path, interpolation);
        };
        let (t, r) = (self.translations, self.rotations);
        channel(t, b * nf * 12, Type::Vec3, Property::Translation, Interpolation::Linear);
        channel(r, b * nf * 16, Type::Vec4, Property::Rotation, Interpolation::Linear);
        match (self.hidden[b], self.scales) {
            (true, Some(view)) => {
                let offset = hidden_rank * nf * 12;
                channel(view, offset, Type::Vec3, Property::Scale, Interpolation::Step);
                1
            }
            _ => 0,
        }
    }
}

/// Body `b`'s node, posed at the first frame, with its state runs as extras.
fn body_node(
    c: &Checked<'_>,
    settings: &GltfSettings,
    keys: &Keys,
    b: usize,
    mesh: Option<json::Index<json::Mesh>>,
    name: String,
) -> Result<json::Node, ExportError> {
    let first = c.frames[0];
    let (t0, q0) = c.centred_pose(first, b);
    let hidden0 = keys.hidden[b] && c.state(first, b).contains(CellState::HIDDEN);
    let extras = if settings.state_extras {
        let released = release(c, b);
        let value = serde_json::json!({
            "body": b,
            "cell": c.cell(b),
            "released_frame": released.map(|r| r.0),
            "released_time": released.map(|r| r.1),
            "attached": flag_runs(c, b, CellState::ATTACHED),
            "hidden": flag_runs(c, b, CellState::HIDDEN),
        });
        Some(raw_json(&value)?)
    } else {
        None
    };
    Ok(json::Node {
        mesh,
        name: Some(name),
        translation: Some(t0.to_array()),
        rotation: Some(json::scene::UnitQuaternion(q0.to_array())),
        scale: hidden0.then_some([0.0; 3]),
        extras,
        ..Default::default()
    })
}

fn raw_json(value: &serde_json::Value) -> Result<Box<serde_json::value::RawValue>, ExportError> {
    serde_json::value::to_raw_value(value)
        .map_err(|source| ExportError::Json { what: "glTF extras", source })
}

/// Little-endian bytes of a float slice.
pub(crate) fn f32_bytes(values: &[f32]) -> Vec<u8> {
    let mut out = Vec::with_capacity(values.len() * 4);
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// One accessor to add.
pub(crate) struct Acc {
    pub view: json::Index<json::buffer::View>,
    pub offset: usize,
    pub count: usize,
    pub component: json::accessor::ComponentType,
    pub kind: json::accessor::Type,
    pub min: Option<serde_json::Value>,
    pub max: Option<serde_json::Value>,
}

/// Accessors of one mesh primitive.
#[derive(Debug, Clone)]
pub(crate) struct MeshAccessors {
    pub attributes: Vec<(json::mesh::Semantic, json::Index<json::Accessor>)>,
    pub indices: json::Index<json::Accessor>,
}

impl MeshAccessors {
    pub fn primitive(&self, material: json::Index<json::Material>) -> json::mesh::Primitive {
        json::mesh::Primitive {
            attributes: self.attributes.iter().map(|(s, a)| (Valid(s.clone()), *a)).collect(),
            extensions: None,
            extras: None,
            indices: Some(self.indices),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        }
    }
}

/// Builds a GLB: the JSON root and the BIN chunk it points into.
pub(crate) struct GlbBuilder {
    pub root: json::Root,
    bin: Vec<u8>,
}

impl GlbBuilder {
    pub fn new() -> Self {
        let root = json::Root {
            asset: json::Asset {
                generator: Some(concat!("tessera ", env!("CARGO_PKG_VERSION")).into()),
                ..Default::default()
            },
            ..Default::default()
        };
        GlbBuilder { root, bin: Vec::new() }
    }

    /// Appends a buffer view (4-byte aligned) holding `data`.
    pub fn view(
        &mut self,
        data: &[u8],
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        self.strided_view(data, target, None)
    }

    /// Appends a buffer view with a byte stride (required for vertex attributes when several
    /// accessors share the view).
    pub fn strided_view(
        &mut self,
        data: &[u8],
        target: Option<json::buffer::Target>,
        stride: Option<usize>,
    ) -> json::Index<json::buffer::View> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(data);
        let index = json::Index::new(self.root.buffer_views.len() as u32);
        self.root.buffer_views.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(data.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: stride.map(json::buffer::Stride),
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: None,
        });
        index
    }

    pub fn accessor(&mut self, a: Acc) -> json::Index<json::Accessor> {
        let index = json::Index::new(self.root.accessors.len() as u32);
        self.root.accessors.push(json::Accessor {
            buffer_view: Some(a.view),
            byte_offset: (a.offset > 0).then(|| USize64::from(a.offset)),
            count: USize64::from(a.count),
            component_type: Valid(json::accessor::GenericComponentType(a.component)),
            extensions: None,
            extras: None,
            type_: Valid(a.kind),
            min: a.min,
            max: a.max,
            name: None,
            normalized: false,
            sparse: None,
        });
        index
    }

    /// Views and accessors of flat meshes, packed into one view per attribute (and one for
    /// 16-bit, one for 32-bit indices): POSITION (with min/max), NORMAL (unless no mesh has
    /// normals), the given texture
    /// coordinate sets (TEXCOORD_0, TEXCOORD_1, ...; every mesh must give as many), indices
    /// (16-bit when the mesh has at most 65535 vertices).
    pub fn pack_meshes(&mut self, meshes: &[(&FlatMesh, Vec<&[[f32; 2]]>)]) -> Vec<MeshAccessors> {
        use json::accessor::{ComponentType, Type};
        use json::buffer::Target;
        use json::mesh::Semantic;
        if meshes.is_empty() {
            // No view at all: glTF refuses empty ones (every body of a morph has its own mesh).
            return Vec::new();
        }
        let sets = meshes.first().map_or(0, |m| m.1.len());
        let (mut pos, mut nrm) = (Vec::new(), Vec::new());
        let mut uvs: Vec<Vec<u8>> = vec![Vec::new(); sets];
        let (mut short, mut long) = (Vec::new(), Vec::new());
        // Per mesh: vertex base, index offset in its index view, whether 16-bit.
        let mut places = Vec::with_capacity(meshes.len());
        for (m, sets_of) in meshes {
            let small = m.positions.len() <= u16::MAX as usize;
            places.push((pos.len() / 12, if small { short.len() } else { long.len() }, small));
            pos.extend_from_slice(&f32_bytes(m.positions.as_flattened()));
            nrm.extend_from_slice(&f32_bytes(m.normals.as_flattened()));
            for (k, set) in sets_of.iter().enumerate().take(sets) {
                uvs[k].extend_from_slice(&f32_bytes(set.as_flattened()));
            }
            for &i in &m.indices {
                if small {
                    short.extend_from_slice(&(i as u16).to_le_bytes());
                } else {
                    long.extend_from_slice(&i.to_le_bytes());
                }
            }
            if small && short.len() % 4 != 0 {
                // Keep every index accessor 4-byte aligned as well.
                short.extend_from_slice(&[0, 0]);
            }
        }
        let pos_view = self.strided_view(&pos, Some(Target::ArrayBuffer), Some(12));
        // Meshes without normals (flat shading by the glTF specification's rule) have none.
        let nrm_view =
            (!nrm.is_empty()).then(|| self.strided_view(&nrm, Some(Target::ArrayBuffer), Some(12)));
        let uv_views: Vec<_> =
            uvs.iter().map(|u| self.strided_view(u, Some(Target::ArrayBuffer), Some(8))).collect();
        let short_view =
            (!short.is_empty()).then(|| self.view(&short, Some(Target::ElementArrayBuffer)));
        let long_view =
            (!long.is_empty()).then(|| self.view(&long, Some(Target::ElementArrayBuffer)));
        let mut out = Vec::with_capacity(meshes.len());
        for ((m, _), &(base, index_offset, small)) in meshes.iter().zip(&places) {
            let n = m.positions.len();
            let mut lo = [0f32; 3];
            let mut hi = [0f32; 3];
            if let Some(first) = m.positions.first() {
                (lo, hi) = (*first, *first);
            }
            for p in &m.positions {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            let acc = |view, size: usize, kind, min, max| Acc {
                view,
                offset: base * size,
                count: n,
                component: ComponentType::F32,
                kind,
                min,
                max,
            };
            let mut attributes = Vec::with_capacity(2 + sets);
            let (min, max) = (Some(serde_json::json!(lo)), Some(serde_json::json!(hi)));
            attributes.push((
                Semantic::Positions,
                self.accessor(acc(pos_view, 12, Type::Vec3, min, max)),
            ));
            if let Some(nrm_view) = nrm_view {
                attributes.push((
                    Semantic::Normals,
                    self.accessor(acc(nrm_view, 12, Type::Vec3, None, None)),
                ));
            }
            for (k, &view) in uv_views.iter().enumerate() {
                let a = self.accessor(acc(view, 8, Type::Vec2, None, None));
                attributes.push((Semantic::TexCoords(k as u32), a));
            }
            let (view, component) = if small {
                (short_view, ComponentType::U16)
            } else {
                (long_view, ComponentType::U32)
            };
            let indices = self.accessor(Acc {
                view: view.expect("an index view exists for every kind of index used"),
                offset: index_offset,
                count: m.indices.len(),
                component,
                kind: Type::Scalar,
                min: None,
                max: None,
            });
            out.push(MeshAccessors { attributes, indices });
        }
        out
    }

    /// Writes the GLB container: header, JSON chunk (space-padded), BIN chunk (zero-padded).
    pub fn finish(mut self, out: &mut dyn Write, path: &Path) -> Result<u64, ExportError> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.root.buffers.push(json::Buffer {
            byte_length: USize64::from(self.bin.len()),
            name: None,
            uri: None,
            extensions: None,
            extras: None,
        });
        let mut text = serde_json::to_vec(&self.root)
            .map_err(|source| ExportError::Json { what: "glTF", source })?;
        while !text.len().is_multiple_of(4) {
            text.push(b' ');
        }
        let total = 12 + 8 + text.len() as u64 + 8 + self.bin.len() as u64;
        if total > u32::MAX as u64 {
            return Err(ExportError::TooLarge {
                what: "the GLB file",
                size: total,
                limit: u32::MAX as u64,
            });
        }
        let io = common::io_at(path);
        out.write_all(b"glTF").map_err(&io)?;
        out.write_all(&2u32.to_le_bytes()).map_err(&io)?;
        out.write_all(&(total as u32).to_le_bytes()).map_err(&io)?;
        out.write_all(&(text.len() as u32).to_le_bytes()).map_err(&io)?;
        out.write_all(b"JSON").map_err(&io)?;
        out.write_all(&text).map_err(&io)?;
        out.write_all(&(self.bin.len() as u32).to_le_bytes()).map_err(&io)?;
        out.write_all(b"BIN\0").map_err(&io)?;
        out.write_all(&self.bin).map_err(&io)?;
        Ok(total)
    }
}
