//! Headless rendering on a real adapter (Mesa lavapipe on CI), checked against a CPU
//! projection of the same cells.
//!
//! These tests FAIL when no adapter is found. Set `TESSERA_ALLOW_NO_GPU=1` to skip them
//! knowingly on a machine without one.
// Helpers outside `#[test]` functions unwrap too: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

use std::sync::OnceLock;

use image::RgbaImage;
use tessera_core::glam::{DVec3, Mat4, Quat, Vec3, Vec4Swizzles};
use tessera_core::{CellState, RigidPose, Tessellation};
use tessera_test_support::gpu::adapter_or_skip;
use tessera_viewer::ViewerError;
use tessera_viewer::renderer::{
    AdapterPreference, AdapterSettings, BodyShape, Camera, ColorInputs, ColorMode, ColorSettings,
    Frame, GpuContext, Prop, PropShape, RenderSettings, Renderer, body_colors, save_png,
};

const W: u32 = 320;
const H: u32 = 240;
const BACKGROUND: [u8; 4] = [10, 200, 30, 255];

fn gpu() -> Option<&'static GpuContext> {
    static GPU: OnceLock<Result<GpuContext, String>> = OnceLock::new();
    let ctx = GPU.get_or_init(|| {
        GpuContext::new(&AdapterSettings { preference: AdapterPreference::PreferCpu })
            .map_err(|e| e.to_string())
    });
    let g = adapter_or_skip(ctx.as_ref(), "The renderer tests")?;
    eprintln!("adapter: {}", g.describe());
    Some(g)
}

/// The built-in runner (the demo's actor, at rest) cut into 400 CVT cells: what the viewer
/// shows after the pipeline's first stages, at a test-sized cell count.
fn tessellation() -> &'static Tessellation {
    static TESS: OnceLock<Tessellation> = OnceLock::new();
    TESS.get_or_init(|| {
        use tessera_capture::{ActorSettings, Motion, ProceduralActor};
        use tessera_cvt::{CvtSettings, OptimizeSettings, Shape, ShapeSettings, tessellate};
        let actor_settings = ActorSettings { resolution: 0.03, ..ActorSettings::default() };
        let actor = ProceduralActor::new(Motion::Run, &actor_settings).unwrap();
        let shape = Shape::from_mesh(actor.rest_mesh(), &ShapeSettings::default()).unwrap();
        let settings = CvtSettings {
            cells: 400,
            optimizer: OptimizeSettings { iterations: 5, ..OptimizeSettings::default() },
            ..CvtSettings::default()
        };
        let start = std::time::Instant::now();
        let tess = tessellate(&shape, &settings).unwrap().tessellation;
        eprintln!(
            "runner tessellation: {} cells in {:.2} s",
            tess.len(),
            start.elapsed().as_secs_f64()
        );
        tess
    })
}

/// A renderer for silhouette tests: no ground, a background no cell colour is near.
fn renderer(gpu: &GpuContext, format: wgpu::TextureFormat) -> Renderer {
    let mut r = Renderer::new(&gpu.device, &gpu.queue, format).unwrap();
    r.set_tessellation(tessellation()).unwrap();
    r.settings =
        RenderSettings { ground: false, background: BACKGROUND, ..RenderSettings::default() };
    r
}

/// Every cell moved a little and turned about its centroid, as a simulation frame would.
fn scattered_poses(tess: &Tessellation) -> Vec<RigidPose> {
    tess.centroids
        .iter()
        .enumerate()
        .map(|(c, centroid)| {
            let k = c as f32;
            let turn = Quat::from_axis_angle(
                Vec3::new(1.0, k.sin(), 0.3).normalize(),
                (k * 0.9).sin() * 0.6,
            );
            let shift = Vec3::new((k * 0.37).sin(), (k * 0.11).cos(), (k * 0.73).sin()) * 0.01;
            let centroid = centroid.as_vec3();
            RigidPose::new(centroid + shift - turn * centroid, turn)
        })
        .collect()
}

/// The cell id seen at each pixel centre, by z-buffered rasterisation on the CPU of every
/// visible body's triangles with the renderer's camera matrices.
struct Raster {
    ids: Vec<u32>,
}

impl Raster {
    /// `drawn`: when given, only these bodies (the renderer's own choice, enclosed cells
    /// left out); else every body not hidden, independently of the renderer.
    fn new(
        tess: &Tessellation,
        frame: &Frame<'_>,
        drawn: Option<&[bool]>,
        shrink: f32,
        camera: &Camera,
        w: u32,
        h: u32,
    ) -> Raster {
        let vp: Mat4 = camera.view_projection(w as f32 / h as f32);
        let mut ids = vec![u32::MAX; (w * h) as usize];
        let mut depth = vec![f32::INFINITY; (w * h) as usize];
        for (b, pose) in frame.poses.iter().enumerate() {
            if frame.states.get(b).is_some_and(|s| s.contains(CellState::HIDDEN))
                || drawn.is_some_and(|d| !d[b])
            {
                continue;
            }
            let c = frame.body_cell.get(b).map_or(b, |&c| c as usize);
            let centroid: DVec3 = tess.centroids[c];
            tess.polyhedra.cell(c).for_each_triangle(|p0, p1, p2, _| {
                let screen = [p0, p1, p2].map(|p| {
                    let rest = (centroid + (p - centroid) * shrink as f64).as_vec3();
                    let clip = vp * pose.transform_point(rest).extend(1.0);
                    let ndc = clip.xyz() / clip.w;
                    Vec3::new((ndc.x + 1.0) * 0.5 * w as f32, (1.0 - ndc.y) * 0.5 * h as f32, ndc.z)
                });
                let [a, bb, cc] = screen;
                let area = (bb.x - a.x) * (cc.y - a.y) - (bb.y - a.y) * (cc.x - a.x);
                if area.abs() < 1e-12 {
                    return;
                }
                let x0 = a.x.min(bb.x).min(cc.x).floor().max(0.0) as u32;
                let x1 = (a.x.max(bb.x).max(cc.x).ceil() as u32).min(w);
                let y0 = a.y.min(bb.y).min(cc.y).floor().max(0.0) as u32;
                let y1 = (a.y.max(bb.y).max(cc.y).ceil() as u32).min(h);
                for y in y0..y1 {
                    for x in x0..x1 {
                        let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                        let e = |p: Vec3, q: Vec3| {
                            ((q.x - p.x) * (py - p.y) - (q.y - p.y) * (px - p.x)) / area
                        };
                        let (l0, l1, l2) = (e(bb, cc), e(cc, a), e(a, bb));
                        if l0 < 0.0 || l1 < 0.0 || l2 < 0.0 {
                            continue;
                        }
                        let z = l0 * a.z + l1 * bb.z + l2 * cc.z;
                        let i = (y * w + x) as usize;
                        if z < depth[i] {
                            depth[i] = z;
                            ids[i] = b as u32;
                        }
                    }
                }
            });
        }
        Raster { ids }
    }

    fn coverage(&self) -> usize {
        self.ids.iter().filter(|&&i| i != u32::MAX).count()
    }

    /// Whether pixel `i` and its 8 neighbours all show body `id` (away from any edge).
    fn interior(&self, x: u32, y: u32, w: u32, h: u32) -> Option<u32> {
        if x == 0 || y == 0 || x + 1 >= w || y + 1 >= h {
            return None;
        }
        let id = self.ids[(y * w + x) as usize];
        let all = (-1i32..=1).all(|dy| {
            (-1i32..=1).all(|dx| {
                self.ids[((y as i32 + dy) as u32 * w + (x as i32 + dx) as u32) as usize] == id
            })
        });
        (all && id != u32::MAX).then_some(id)
    }
}

fn foreground(img: &RgbaImage) -> Vec<bool> {
    img.pixels().map(|p| p.0 != BACKGROUND).collect()
}

/// Fraction of pixels where the GPU and CPU silhouettes disagree, over the CPU silhouette.
fn mismatch(img: &RgbaImage, raster: &Raster) -> f64 {
    let fg = foreground(img);
    let diff = fg.iter().zip(&raster.ids).filter(|(g, id)| **g != (**id != u32::MAX)).count();
    diff as f64 / raster.coverage().max(1) as f64
}

fn save_on_failure(name: &str, img: &RgbaImage) {
    let dir = std::env::temp_dir().join("tessera-viewer-tests");
    if std::fs::create_dir_all(&dir).is_ok() {
        let path = dir.join(format!("{name}.png"));
        if save_png(img, &path).is_ok() {
            eprintln!("image saved to {}", path.display());
        }
    }
}

#[test]
fn silhouette_matches_a_cpu_projection_of_the_cells() {
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let mut r = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    let poses = scattered_poses(tess);
    let frame = Frame { poses: &poses, ..Frame::default() };
    let home = Camera::frame_bounds(&r.scene_bounds(&frame).unwrap());
    let mut side = home;
    side.orbit(1.3, 0.4);
    side.zoom(0.7);
    for (name, camera) in [("front", home), ("side", side)] {
        let img = r.render_to_image(&frame, &camera, W, H).unwrap();
        let raster = Raster::new(tess, &frame, None, r.settings.shrink, &camera, W, H);
        let m = mismatch(&img, &raster);
        let drawn = r.drawn_bodies(&frame).unwrap();
        let own = Raster::new(tess, &frame, Some(&drawn), r.settings.shrink, &camera, W, H);
        let m_own = mismatch(&img, &own);
        let cover = raster.coverage() as f64 / (W * H) as f64;
        eprintln!(
            "{name}: silhouette covers {:.1}% of the image; GPU/CPU mismatch {:.3}% against \
             every cell, {:.3}% against the cells drawn",
            cover * 100.0,
            m * 100.0,
            m_own * 100.0
        );
        assert!(m_own < 0.005, "{name}: {:.2}% against the cells drawn", m_own * 100.0);
        if m >= 0.01 {
            save_on_failure(&format!("silhouette-{name}"), &img);
        }
        assert!(cover > 0.05, "the figure covers only {:.2}% of the view", cover * 100.0);
        assert!(m < 0.01, "{name}: silhouettes differ on {:.2}% of the figure's pixels", m * 100.0);
    }
}

#[test]
fn shrink_and_hidden_bodies_follow_the_cpu_projection() {
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let mut r = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    let poses = vec![RigidPose::IDENTITY; tess.len()];
    let states: Vec<CellState> = (0..tess.len())
        .map(|c| if c % 3 == 0 { CellState::HIDDEN } else { CellState::ATTACHED })
        .collect();
    let camera = Camera::frame_bounds(
        &r.scene_bounds(&Frame { poses: &poses, ..Frame::default() }).unwrap(),
    );
    let mut covers = Vec::new();
    for shrink in [1.0, 0.5] {
        r.settings.shrink = shrink;
        let frame = Frame { poses: &poses, states: &states, ..Frame::default() };
        let img = r.render_to_image(&frame, &camera, W, H).unwrap();
        let raster = Raster::new(tess, &frame, None, shrink, &camera, W, H);
        let m = mismatch(&img, &raster);
        eprintln!("shrink {shrink}, a third hidden: mismatch {:.3}%", m * 100.0);
        assert!(m < 0.01, "shrink {shrink}: mismatch {:.2}%", m * 100.0);
        covers.push(raster.coverage());
    }
    assert!(covers[1] * 10 < covers[0] * 7, "shrinking did not open gaps: {covers:?}");
    // Everything hidden: nothing but background.
    let all_hidden = vec![CellState::HIDDEN; tess.len()];
    let frame = Frame { poses: &poses, states: &all_hidden, ..Frame::default() };
    let img = r.render_to_image(&frame, &camera, W, H).unwrap();
    assert!(img.pixels().all(|p| p.0 == BACKGROUND));
}

#[test]
fn copies_of_cells_draw_as_layers() {
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let n = tess.len();
    let mut r = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    // Two copies of the figure, the second a metre to the right: bodies n..2n reuse cells.
    let body_cell: Vec<u32> = (0..2 * n as u32).map(|b| b % n as u32).collect();
    let poses: Vec<RigidPose> = (0..2 * n)
        .map(|b| RigidPose::from_translation(Vec3::X * if b < n { 0.0 } else { 1.0 }))
        .collect();
    let frame = Frame { poses: &poses, body_cell: &body_cell, ..Frame::default() };
    let bounds = r.scene_bounds(&frame).unwrap();
    assert!(bounds.size().x > 1.3, "{bounds:?}");
    let camera = Camera::frame_bounds(&bounds);
    let img = r.render_to_image(&frame, &camera, W, H).unwrap();
    let raster = Raster::new(tess, &frame, None, r.settings.shrink, &camera, W, H);
    let m = mismatch(&img, &raster);
    eprintln!("two layers: mismatch {:.3}%", m * 100.0);
    assert!(m < 0.01);
    let stats = r
        .render(
            &frame,
            &camera,
            &tessera_viewer::renderer::OffscreenTarget::new(&gpu.device, W, H, r.format())
                .unwrap()
                .view,
        )
        .unwrap();
    assert_eq!(stats.layers, 2);
    assert_eq!(stats.bodies_drawn + stats.bodies_enclosed, 2 * n);
    let interior = tess.boundary.iter().filter(|b| !**b).count();
    assert_eq!(stats.bodies_enclosed, 2 * interior);
}

/// Chromaticity (r, g, b over their sum): unchanged by how much light a face gets.
fn chroma(p: [u8; 4]) -> Vec3 {
    let v = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) + Vec3::splat(1.0);
    v / (v.x + v.y + v.z)
}

#[test]
fn state_colour_mode_paints_released_cells_in_the_released_colour() {
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let n = tess.len();
    let mut r = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    r.settings.shadows = false;
    let poses = vec![RigidPose::IDENTITY; n];
    // Cells of the upper body are released.
    let states: Vec<CellState> = tess
        .sites
        .iter()
        .map(|s| if s.y > 1.0 { CellState::default() } else { CellState::ATTACHED })
        .collect();
    let cs = ColorSettings::default();
    let inputs = ColorInputs { states: &states, ..ColorInputs::default() };
    let colors = body_colors(ColorMode::State, n, &inputs, &cs).unwrap();
    let frame = Frame { poses: &poses, states: &states, colors: &colors, ..Frame::default() };
    let camera = Camera::frame_bounds(&r.scene_bounds(&frame).unwrap());
    let img = r.render_to_image(&frame, &camera, W, H).unwrap();
    let drawn = r.drawn_bodies(&frame).unwrap();
    let raster = Raster::new(tess, &frame, Some(&drawn), r.settings.shrink, &camera, W, H);
    let (released, attached) = (chroma(cs.released), chroma(cs.attached));
    let (mut right, mut total) = ([0usize; 2], [0usize; 2]);
    for y in 0..H {
        for x in 0..W {
            let Some(id) = raster.interior(x, y, W, H) else { continue };
            let k = usize::from(states[id as usize].contains(CellState::ATTACHED));
            let c = chroma(img.get_pixel(x, y).0);
            let closer_to_released = c.distance(released) < c.distance(attached);
            total[k] += 1;
            right[k] += usize::from(closer_to_released == (k == 0));
        }
    }
    eprintln!(
        "released pixels right {}/{}, attached right {}/{}",
        right[0], total[0], right[1], total[1]
    );
    assert!(total[0] > 200 && total[1] > 200, "{total:?}");
    for k in 0..2 {
        assert!(right[k] as f64 > 0.98 * total[k] as f64, "{right:?} of {total:?}");
    }
    // Another mode gives other pixels inside the figure.
    let depth_colors = body_colors(
        ColorMode::Depth,
        n,
        &ColorInputs { depth_of_cell: &tess.depth, ..Default::default() },
        &cs,
    )
    .unwrap();
    let depth_img =
        r.render_to_image(&Frame { colors: &depth_colors, ..frame }, &camera, W, H).unwrap();
    let changed = img.pixels().zip(depth_img.pixels()).filter(|(a, b)| a != b).count();
    assert!(changed as f64 > 0.8 * raster.coverage() as f64, "{changed} of {}", raster.coverage());
}

fn project_px(camera: &Camera, p: Vec3) -> (u32, u32) {
    let px = camera.project(p, W, H).unwrap();
    (px.x as u32, px.y as u32)
}

#[test]
fn points_props_and_ground_shadow() {
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let mut r = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    r.settings.ground = true;
    r.settings.ground_colors = [[180, 180, 180, 255]; 2];
    r.settings.light_direction = Vec3::new(0.0, 1.0, 0.0);
    r.settings.point_size = 5.0;
    let poses = vec![RigidPose::IDENTITY; tess.len()];
    let point = Vec3::new(-0.5, 1.0, 0.4);
    let points = [point];
    let ball = Vec3::new(0.7, 0.6, 0.0);
    let props = [Prop {
        shape: PropShape::Sphere { radius: 0.15 },
        pose: RigidPose::from_translation(ball),
        color: [20, 40, 230, 255],
    }];
    let frame = Frame { poses: &poses, points: &points, props: &props, ..Frame::default() };
    let mut camera = Camera::frame_bounds(&r.scene_bounds(&frame).unwrap());
    camera.pitch = 0.5;
    camera.zoom(1.4);
    let img = r.render_to_image(&frame, &camera, W, H).unwrap();

    let (x, y) = project_px(&camera, point);
    let p = img.get_pixel(x, y).0;
    assert!(
        p.iter().zip(r.settings.point_color).all(|(a, b)| a.abs_diff(b) <= 1),
        "point pixel {p:?}"
    );

    let (x, y) = project_px(&camera, ball + Vec3::Y * 0.1);
    let c = chroma(img.get_pixel(x, y).0);
    assert!(c.z > 0.6, "the ball is not blue at its centre: {:?}", img.get_pixel(x, y));

    // Straight overhead light: the ground right under the torso is in shadow, the ground a
    // metre in front is lit; without shadows both are equally lit.
    let under = project_px(&camera, Vec3::new(0.0, 0.0, 0.0));
    let lit = project_px(&camera, Vec3::new(0.0, 0.0, 1.0));
    let luma = |img: &RgbaImage, (x, y): (u32, u32)| {
        img.get_pixel(x, y).0[..3].iter().map(|&v| v as u32).sum::<u32>()
    };
    // The point under the figure may be hidden by the legs: take the ground between them,
    // in front of the feet, which the torso shades.
    let under_front = project_px(&camera, Vec3::new(0.0, 0.0, 0.16));
    let shadowed = luma(&img, under).min(luma(&img, under_front));
    eprintln!("ground luma: lit {}, shadow {}", luma(&img, lit), shadowed);
    assert!((shadowed as f32) < 0.8 * luma(&img, lit) as f32);
    r.settings.shadows = false;
    // The contact term darkens the ground near the feet on purpose; off, the ground is flat.
    r.settings.contact_shadow = false;
    let flat = r.render_to_image(&frame, &camera, W, H).unwrap();
    let d = luma(&flat, under_front).abs_diff(luma(&flat, lit));
    assert!(d <= 6, "without shadows the ground differs by {d}");
    if std::env::var_os("TESSERA_KEEP_IMAGES").is_some() {
        save_on_failure("points-props-ground", &img);
    }
}

#[test]
fn non_srgb_targets_get_the_same_image() {
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let poses = scattered_poses(tess);
    let frame = Frame { poses: &poses, ..Frame::default() };
    let mut a = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    let mut b = renderer(gpu, wgpu::TextureFormat::Bgra8Unorm);
    a.settings.ground = true;
    b.settings.ground = true;
    let camera = Camera::frame_bounds(&a.scene_bounds(&frame).unwrap());
    let ia = a.render_to_image(&frame, &camera, W, H).unwrap();
    let ib = b.render_to_image(&frame, &camera, W, H).unwrap();
    let far = ia
        .pixels()
        .zip(ib.pixels())
        .filter(|(p, q)| p.0.iter().zip(q.0).any(|(x, y)| x.abs_diff(y) > 2))
        .count();
    assert!(far < (W * H / 200) as usize, "{far} pixels differ by more than 2");
}

#[test]
fn renders_repeat_bit_for_bit() {
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let mut r = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    r.settings.ground = true;
    let poses = scattered_poses(tess);
    let frame = Frame { poses: &poses, ..Frame::default() };
    let camera = Camera::frame_bounds(&r.scene_bounds(&frame).unwrap());
    let first = r.render_to_image(&frame, &camera, W, H).unwrap();
    let second = r.render_to_image(&frame, &camera, W, H).unwrap();
    assert!(first == second);
    // A PNG round trip keeps every byte.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frame.png");
    save_png(&first, &path).unwrap();
    let back = image::open(&path).unwrap().to_rgba8();
    assert!(back == first);
}

#[test]
fn inconsistent_frames_are_errors() {
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let n = tess.len();
    let mut r = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    let camera = Camera::default();
    let poses = vec![RigidPose::IDENTITY; n];
    let short = vec![CellState::ATTACHED; n - 1];
    let err = r
        .render_to_image(
            &Frame { poses: &poses, states: &short, ..Frame::default() },
            &camera,
            8,
            8,
        )
        .unwrap_err();
    assert!(matches!(err, ViewerError::LengthMismatch { what: "frame.states", .. }), "{err}");
    let too_many = vec![RigidPose::IDENTITY; n + 1];
    assert!(matches!(
        r.render_to_image(&Frame { poses: &too_many, ..Frame::default() }, &camera, 8, 8),
        Err(ViewerError::CellOutOfRange { .. })
    ));
    let body_cell = vec![n as u32; n];
    assert!(matches!(
        r.render_to_image(
            &Frame { poses: &poses, body_cell: &body_cell, ..Frame::default() },
            &camera,
            8,
            8
        ),
        Err(ViewerError::CellOutOfRange { body: 0, .. })
    ));
    assert!(matches!(
        r.render_to_image(&Frame::default(), &camera, 0, 8),
        Err(ViewerError::BadTargetSize { .. })
    ));
    let other = tessera_viewer::renderer::OffscreenTarget::new(
        &gpu.device,
        8,
        8,
        wgpu::TextureFormat::Bgra8Unorm,
    )
    .unwrap();
    assert!(matches!(
        r.render(&Frame::default(), &camera, &other.view),
        Err(ViewerError::FormatMismatch { .. })
    ));
    // Bodies piled on one cell beyond what the slot table can hold.
    let limit = gpu.device.limits().max_storage_buffer_binding_size;
    let layers = limit / (48 * n as u64) + 1;
    eprintln!("storage limit {limit} bytes: {layers} bodies on one cell");
    if layers < 5_000_000 {
        let piled = vec![RigidPose::IDENTITY; layers as usize];
        let zero = vec![0u32; layers as usize];
        let frame = Frame { poses: &piled, body_cell: &zero, ..Frame::default() };
        assert!(matches!(
            r.render_to_image(&frame, &camera, 8, 8),
            Err(ViewerError::TooManyLayers { .. })
        ));
    }
    // NaN poses hide their body instead of poisoning the frame.
    let mut nan = poses.clone();
    nan[0].translation.x = f32::NAN;
    let frame = Frame { poses: &nan, ..Frame::default() };
    assert!(r.scene_bounds(&frame).unwrap().min.is_finite());
}

fn srgb_encode(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    255.0 * if x <= 0.003_130_8 { x * 12.92 } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 }
}

#[test]
fn faces_are_lit_by_their_own_normal() {
    let Some(gpu) = gpu() else { return };
    // One cube from y = 0 to 0.5 under a light straight above, no shadows: the top face gets
    // full light, a side face only the ambient share of the hemisphere sky.
    let cube = tessera_viewer::sample::block_tessellation(Vec3::splat(0.5), 0.5);
    let mut r =
        Renderer::new(&gpu.device, &gpu.queue, wgpu::TextureFormat::Rgba8UnormSrgb).unwrap();
    r.set_tessellation(&cube).unwrap();
    r.settings = RenderSettings {
        ground: false,
        shadows: false,
        shrink: 1.0,
        ambient: 0.35,
        light_direction: Vec3::Y,
        background: BACKGROUND,
        default_color: [200, 200, 200, 255],
        ..RenderSettings::default()
    };
    let poses = [RigidPose::IDENTITY];
    let frame = Frame { poses: &poses, ..Frame::default() };
    let mut camera = Camera::frame_bounds(&r.scene_bounds(&frame).unwrap());
    camera.pitch = 0.6;
    let img = r.render_to_image(&frame, &camera, W, H).unwrap();
    let albedo = tessera_viewer::renderer::color::srgb_to_linear([200, 200, 200, 255])[0];
    let expect_top = srgb_encode(albedo);
    let expect_side = srgb_encode(albedo * 0.35 * (0.45 + 0.55 * 0.5));
    let (tx, ty) = project_px(&camera, Vec3::new(0.0, 0.5, 0.0));
    let top = img.get_pixel(tx, ty).0;
    let (sx, sy) = project_px(&camera, Vec3::new(0.0, 0.25, 0.25));
    let side = img.get_pixel(sx, sy).0;
    eprintln!("top {top:?} (expect {expect_top:.1}), side {side:?} (expect {expect_side:.1})");
    assert!((top[0] as f32 - expect_top).abs() <= 2.0, "top face {top:?}, expected {expect_top}");
    assert!(
        (side[0] as f32 - expect_side).abs() <= 2.0,
        "side face {side:?}, expected {expect_side}"
    );
}

#[test]
fn enclosed_cells_are_skipped_without_changing_the_picture() {
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let n = tess.len();
    let mut r = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    r.settings.ground = true;
    let poses = vec![RigidPose::IDENTITY; n];
    let mut states = vec![CellState::ATTACHED; n];
    let frame = Frame { poses: &poses, states: &states, ..Frame::default() };
    let camera = Camera::frame_bounds(&r.scene_bounds(&frame).unwrap());
    let drawn = r.drawn_bodies(&frame).unwrap();
    let interior = (0..n).filter(|&c| !tess.boundary[c]).count();
    assert!(interior > n / 10, "{interior} interior cells of {n}");
    assert_eq!(drawn.iter().filter(|d| !**d).count(), interior);
    // Cells that touch: the skipped cells were fully covered, so the image is the same.
    r.settings.shrink = 1.0;
    let culled = r.render_to_image(&frame, &camera, W, H).unwrap();
    r.settings.cull_enclosed = false;
    let full = r.render_to_image(&frame, &camera, W, H).unwrap();
    let differ = culled.pixels().zip(full.pixels()).filter(|(a, b)| a != b).count();
    eprintln!("{interior} of {n} cells enclosed; {differ} pixels differ at shrink 1");
    assert!(differ <= (W * H / 2000) as usize, "{differ} pixels differ");
    // Releasing a neighbour exposes an enclosed cell.
    r.settings.cull_enclosed = true;
    let c = (0..n).find(|&c| !tess.boundary[c]).unwrap();
    let neighbour = tess.polyhedra.cell(c).face_neighbor[0] as usize;
    states[neighbour] = CellState::default();
    let frame = Frame { poses: &poses, states: &states, ..Frame::default() };
    let drawn = r.drawn_bodies(&frame).unwrap();
    assert!(drawn[c] && drawn[neighbour]);
}

#[test]
fn faces_turned_away_are_left_out_without_changing_the_picture() {
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let n = tess.len();
    let mut r = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    r.settings.ground = true;
    // Turned and moved cells, some released (never enclosed): every cell's pose counts.
    let poses = scattered_poses(tess);
    let states: Vec<CellState> = (0..n)
        .map(|c| if c % 3 == 0 { CellState::default() } else { CellState::ATTACHED })
        .collect();
    let frame = Frame { poses: &poses, states: &states, ..Frame::default() };
    let bounds = r.scene_bounds(&frame).unwrap();
    let target =
        tessera_viewer::renderer::OffscreenTarget::new(&gpu.device, W, H, r.format()).unwrap();
    for (view, camera) in [
        ("framed", Camera::frame_bounds(&bounds)),
        ("close, from above", {
            let mut c = Camera::frame_bounds(&bounds);
            c.orbit(0.7, 0.5);
            c.zoom(0.4);
            c
        }),
    ] {
        for shadows in [false, true] {
            r.settings.shadows = shadows;
            r.settings.cull_turned_away = true;
            let culled = r.render_to_image(&frame, &camera, W, H).unwrap();
            let stats = r.render(&frame, &camera, &target.view).unwrap();
            r.settings.cull_turned_away = false;
            let full = r.render_to_image(&frame, &camera, W, H).unwrap();
            let all = r.render(&frame, &camera, &target.view).unwrap();
            let differ = culled.pixels().zip(full.pixels()).filter(|(a, b)| a != b).count();
            eprintln!(
                "{view}, shadows {shadows}: {} of {} triangles turned away; {differ} pixels differ",
                stats.cell_triangles_turned_away, all.cell_triangles
            );
            assert_eq!(stats.cell_triangles + stats.cell_triangles_turned_away, all.cell_triangles);
            assert_eq!(all.cell_triangles_turned_away, 0);
            // About half of a closed convex cell faces away from any eye outside it.
            assert!(
                stats.cell_triangles_turned_away * 10 > all.cell_triangles * 3,
                "{} of {}",
                stats.cell_triangles_turned_away,
                all.cell_triangles
            );
            // The rasteriser culls the same faces: only triangles seen exactly edge-on may
            // differ, and those cover no pixel centre.
            assert_eq!(differ, 0, "{view}, shadows {shadows}");
        }
    }
}

#[test]
fn contact_shadow_darkens_the_ground_under_a_low_body_only() {
    let Some(gpu) = gpu() else { return };
    let tess = tessera_viewer::sample::block_tessellation(Vec3::splat(0.3), 0.1);
    let mut r =
        Renderer::new(&gpu.device, &gpu.queue, wgpu::TextureFormat::Rgba8UnormSrgb).unwrap();
    r.set_tessellation(&tess).unwrap();
    r.settings = RenderSettings {
        shadows: false,
        ground_colors: [[180, 180, 180, 255]; 2],
        background: BACKGROUND,
        ..RenderSettings::default()
    };
    let luma = |p: &image::Rgba<u8>| p.0[..3].iter().map(|&v| v as i32).sum::<i32>();
    // Pixels the contact term darkens by more than a few levels.
    let darkened = |r: &mut Renderer, lift: f32| {
        let poses = vec![RigidPose::from_translation(Vec3::Y * lift); tess.len()];
        let frame = Frame { poses: &poses, ..Frame::default() };
        let mut bounds = r.scene_bounds(&frame).unwrap();
        bounds.extend(Vec3::new(0.0, 0.0, 0.0));
        let camera = Camera { pitch: 0.6, ..Camera::frame_bounds(&bounds) };
        r.settings.contact_shadow = true;
        let on = r.render_to_image(&frame, &camera, W, H).unwrap();
        r.settings.contact_shadow = false;
        let off = r.render_to_image(&frame, &camera, W, H).unwrap();
        on.pixels().zip(off.pixels()).filter(|(a, b)| luma(a) + 12 < luma(b)).count()
    };
    let resting = darkened(&mut r, 0.0);
    let raised = darkened(&mut r, 1.0);
    eprintln!("contact-darkened pixels: resting {resting}, raised 1 m {raised}");
    assert!(resting > 100, "a box on the ground darkens only {resting} pixels around it");
    assert_eq!(raised, 0, "a box a metre up still darkens the ground");
}

/// Body `b`'s cell as a [`BodyShape`]: its polyhedron's faces fanned into triangles, relative
/// to the rest centroid, scaled by `scale`.
fn cell_shape(tess: &Tessellation, b: usize, scale: f32) -> BodyShape {
    let cell = tess.polyhedra.cell(b);
    let c = tess.centroids[b];
    let vertices = cell.vertices.iter().map(|&v| (v - c).as_vec3() * scale).collect();
    let mut triangles = Vec::new();
    for f in 0..cell.face_count() {
        let face = cell.face(f);
        for k in 1..face.len().saturating_sub(1) {
            triangles.push([face[0], face[k], face[k + 1]]);
        }
    }
    BodyShape { body: b as u32, vertices, triangles }
}

#[test]
fn bodies_with_shapes_of_their_own_draw_those_shapes() {
    // A morphing cell is drawn from its own shape: given its own cell, the image is the
    // same; given its cell at half size, its silhouette shrinks to about a quarter.
    let Some(gpu) = gpu() else { return };
    let tess = tessellation();
    let mut r = renderer(gpu, wgpu::TextureFormat::Rgba8UnormSrgb);
    let poses = scattered_poses(tess);
    let plain = Frame { poses: &poses, ..Frame::default() };
    let camera = Camera::frame_bounds(&r.scene_bounds(&plain).unwrap());
    let reference = r.render_to_image(&plain, &camera, W, H).unwrap();
    let same: Vec<BodyShape> =
        (0..tess.len()).step_by(2).map(|b| cell_shape(tess, b, 1.0)).collect();
    let img = r.render_to_image(&Frame { shapes: &same, ..plain }, &camera, W, H).unwrap();
    let differ = reference.pixels().zip(img.pixels()).filter(|(a, b)| a != b).count();
    eprintln!("own cells as shapes: {differ} of {} pixels differ", W * H);
    // Edge pixels only (draw order and depth ties between the two draws).
    assert!(differ * 200 <= (W * H) as usize, "{differ} pixels differ");
    // Every body at half size: the same picture as the plain cells at half the shrink (with
    // no enclosed cell left out: shaped bodies never are, and through the gaps between
    // half-size cells the inner ones show).
    r.settings.cull_enclosed = false;
    let half: Vec<BodyShape> = (0..tess.len()).map(|b| cell_shape(tess, b, 0.5)).collect();
    let small = r.render_to_image(&Frame { shapes: &half, ..plain }, &camera, W, H).unwrap();
    let shrink = r.settings.shrink;
    r.settings.shrink = 0.5 * shrink;
    let shrunk = r.render_to_image(&plain, &camera, W, H).unwrap();
    r.settings.shrink = shrink;
    let (fs, fh) = (foreground(&small), foreground(&shrunk));
    let differ = fs.iter().zip(&fh).filter(|(a, b)| a != b).count();
    let area = fh.iter().filter(|&&f| f).count();
    let full = foreground(&reference).iter().filter(|&&f| f).count();
    eprintln!(
        "half-size shapes: {differ} silhouette pixels differ from half shrink ({area} of {full})"
    );
    assert!(area * 10 < full * 8, "half size covers {area} of {full}");
    assert!(differ * 100 <= area, "{differ} of {area}");
    // Triangles of shapes turned away from the camera are left out as cells' faces are,
    // without changing the picture (with the shadow pass off: it needs every triangle).
    r.settings.shadows = false;
    r.settings.cull_turned_away = false;
    let all = r.render_to_image(&Frame { shapes: &half, ..plain }, &camera, W, H).unwrap();
    r.settings.cull_turned_away = true;
    let culled = r.render_to_image(&Frame { shapes: &half, ..plain }, &camera, W, H).unwrap();
    let differ = culled.pixels().zip(all.pixels()).filter(|(a, b)| a != b).count();
    assert_eq!(differ, 0, "culling shapes' triangles changed {differ} pixels");
    let target =
        tessera_viewer::renderer::OffscreenTarget::new(&gpu.device, W, H, r.format()).unwrap();
    let stats = r.render(&Frame { shapes: &half, ..plain }, &camera, &target.view).unwrap();
    assert!(
        stats.cell_triangles_turned_away * 10 > stats.cell_triangles * 3,
        "{} turned away, {} drawn",
        stats.cell_triangles_turned_away,
        stats.cell_triangles
    );
    // A shape naming a vertex it lacks is skipped, not drawn and not a panic.
    let bad = [BodyShape { body: 0, vertices: vec![Vec3::ZERO], triangles: vec![[0, 1, 2]] }];
    r.render_to_image(&Frame { shapes: &bad, ..plain }, &camera, W, H).unwrap();
}
