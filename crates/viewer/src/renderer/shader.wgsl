// The renderer's shaders: cells, props, the ground plane and the point overlay, plus the
// depth-only variants that fill the shadow map. One module, several entry points, so one
// naga validation covers everything (see `renderer::tests`).
//
// Colours arrive in linear RGB. When the colour target is not an sRGB format, the fragment
// shaders encode sRGB themselves (`globals.params.w`).

struct Globals {
    view_proj: mat4x4<f32>,
    light_view_proj: mat4x4<f32>,
    // xyz: unit vector towards the light; w: ambient fraction in [0, 1].
    light_dir: vec4<f32>,
    // x: shrink factor; y: point diameter, pixels; z: 1 when shadows are on;
    // w: 1 when the shader must encode sRGB.
    params: vec4<f32>,
    // xy: viewport size, pixels; z: one shadow-map texel in uv units; w: receiver offset
    // towards the light, metres.
    viewport: vec4<f32>,
    // xy: ground centre (world x, z); z: ground half extent, metres; w: checker size, metres.
    ground: vec4<f32>,
    ground_color_a: vec4<f32>,
    ground_color_b: vec4<f32>,
    background: vec4<f32>,
    point_color: vec4<f32>,
    // x: cells per layer (slot = layer * x + cell).
    counts: vec4<u32>,
    // Contact map: xy its centre (world x, z), z its half extent, metres; w strength (0 off).
    contact: vec4<f32>,
};

// One drawn body: where its cell is and how it looks.
struct Slot {
    // Unit quaternion (x, y, z, w).
    rotation: vec4<f32>,
    // xyz: world position of the cell's rest centroid; w: scale (0 hides the body).
    translation_scale: vec4<f32>,
    // Linear RGB, alpha unused.
    color: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;
@group(0) @binding(1) var<storage, read> slots: array<Slot>;
@group(1) @binding(0) var shadow_map: texture_depth_2d;
@group(1) @binding(1) var shadow_sampler: sampler_comparison;
// Occlusion of the ground by bodies just above it, 0 to 1, over the square of `contact`.
@group(1) @binding(2) var contact_map: texture_2d<f32>;
@group(1) @binding(3) var contact_sampler: sampler;

struct CellVertex {
    // Rest-frame position relative to the cell's centroid, metres.
    @location(0) position: vec3<f32>,
    @location(1) cell: u32,
};

struct PropVertex {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

struct PropInstance {
    @location(2) rotation: vec4<f32>,
    @location(3) translation: vec4<f32>,
    // xyz: scale of the unit shape; w unused.
    @location(4) scale: vec4<f32>,
    @location(5) color: vec4<f32>,
};

// `light` is the shadow-map position (uv-ready clip xyz of the orthographic light, w = 1):
// affine in the world position, so it is computed per vertex and interpolated exactly.
struct LitVarying {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec3<f32>,
    @location(2) light: vec3<f32>,
};

// Cells carry no normals: vertices are shared between faces (three times fewer to shade)
// and the fragment shader takes the face normal from screen-space derivatives.
struct CellVarying {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) color: vec3<f32>,
    @location(2) light: vec3<f32>,
};

// The cells without a shadow map (the shadow pass off, the default on a CPU adapter): no
// light-space position to interpolate, and the colour, the same at every corner, flat. Each
// interpolated value costs a CPU adapter set-up work per triangle.
struct PlainCellVarying {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) @interpolate(flat) color: vec3<f32>,
};

struct GroundVarying {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) light: vec3<f32>,
};

struct PointVarying {
    @builtin(position) clip: vec4<f32>,
    @location(0) corner: vec2<f32>,
};

// Beyond the far plane: every triangle made of such vertices is clipped away.
const HIDDEN_CLIP: vec4<f32> = vec4<f32>(0.0, 0.0, 2.0, 1.0);

// Corner `i` of two triangles covering [-1, 1]^2, counter-clockwise seen from +y (ground) or
// from the viewer (points).
fn quad_corner(i: u32) -> vec2<f32> {
    var quad = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0),
        vec2<f32>(-1.0, 1.0),
        vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0),
        vec2<f32>(1.0, 1.0),
        vec2<f32>(1.0, -1.0),
    );
    return quad[i % 6u];
}

fn quat_rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let t = 2.0 * cross(q.xyz, v);
    return v + q.w * t + cross(q.xyz, t);
}

fn cell_slot(cell: u32, layer: u32) -> Slot {
    return slots[layer * globals.counts.x + cell];
}

fn cell_world(v: CellVertex, slot: Slot) -> vec3<f32> {
    let scale = slot.translation_scale.w * globals.params.x;
    return quat_rotate(slot.rotation, v.position * scale) + slot.translation_scale.xyz;
}

// Where a world point falls in the shadow map, moved towards the light by the receiver
// offset (against shadow acne). The light's projection is orthographic: w stays 1.
fn light_position(world: vec3<f32>) -> vec3<f32> {
    let p = globals.light_view_proj * vec4<f32>(world + globals.light_dir.xyz * globals.viewport.w, 1.0);
    return p.xyz;
}

fn shadow_factor(ndc: vec3<f32>) -> f32 {
    if (globals.params.z < 0.5) {
        return 1.0;
    }
    let uv = vec2<f32>(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
    if (any(uv < vec2<f32>(0.0)) || any(uv > vec2<f32>(1.0))) {
        return 1.0;
    }
    // Receivers beyond the light frustum's far side are behind every caster.
    let depth = min(ndc.z, 1.0);
    // One bilinear comparison tap: a one-texel soft edge. More taps would soften further,
    // but each costs as much as the rest of the shading on a CPU adapter.
    return textureSampleCompareLevel(shadow_map, shadow_sampler, uv, depth);
}

fn shade(albedo: vec3<f32>, normal: vec3<f32>, light: vec3<f32>) -> vec3<f32> {
    let n = normalize(normal);
    let diffuse = max(dot(n, globals.light_dir.xyz), 0.0);
    var direct = 0.0;
    if (diffuse > 0.0) {
        direct = diffuse * shadow_factor(light);
    }
    return lit(albedo, n, direct);
}

// `direct`: the light's diffuse term after shadowing, for unit normal `n`.
fn lit(albedo: vec3<f32>, n: vec3<f32>, direct: f32) -> vec3<f32> {
    let ambient = globals.light_dir.w;
    // Hemisphere ambient: faces turned to the ground get less sky, which reads as depth.
    let sky = mix(0.45, 1.0, 0.5 + 0.5 * n.y);
    return albedo * (ambient * sky + (1.0 - ambient) * direct);
}

fn linear_to_srgb(c: vec3<f32>) -> vec3<f32> {
    let lo = c * 12.92;
    let hi = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(hi, lo, c <= vec3<f32>(0.0031308));
}

fn finish(c: vec3<f32>) -> vec4<f32> {
    let clamped = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    if (globals.params.w > 0.5) {
        return vec4<f32>(linear_to_srgb(clamped), 1.0);
    }
    return vec4<f32>(clamped, 1.0);
}

// A cell vertex posed by its slot (beyond the far plane when the body is hidden).
fn plain_cell(v: CellVertex, layer: u32) -> PlainCellVarying {
    let slot = cell_slot(v.cell, layer);
    var out: PlainCellVarying;
    out.color = slot.color.rgb;
    if (slot.translation_scale.w <= 0.0) {
        out.clip = HIDDEN_CLIP;
        out.world = vec3<f32>(0.0);
        return out;
    }
    let world = cell_world(v, slot);
    out.world = world;
    out.clip = globals.view_proj * vec4<f32>(world, 1.0);
    return out;
}

@vertex
fn vs_cell(v: CellVertex, @builtin(instance_index) layer: u32) -> CellVarying {
    let plain = plain_cell(v, layer);
    var out: CellVarying;
    out.clip = plain.clip;
    out.world = plain.world;
    out.color = plain.color;
    out.light = light_position(plain.world);
    return out;
}

@vertex
fn vs_cell_unshadowed(v: CellVertex, @builtin(instance_index) layer: u32) -> PlainCellVarying {
    return plain_cell(v, layer);
}

@vertex
fn vs_cell_shadow(v: CellVertex, @builtin(instance_index) layer: u32) -> @builtin(position) vec4<f32> {
    let slot = cell_slot(v.cell, layer);
    if (slot.translation_scale.w <= 0.0) {
        return HIDDEN_CLIP;
    }
    return globals.light_view_proj * vec4<f32>(cell_world(v, slot), 1.0);
}

@vertex
fn vs_prop(v: PropVertex, p: PropInstance) -> LitVarying {
    let world = quat_rotate(p.rotation, v.position * p.scale.xyz) + p.translation.xyz;
    var out: LitVarying;
    out.clip = globals.view_proj * vec4<f32>(world, 1.0);
    // Normals of a scaled shape scale by the inverse (the CPU keeps scales positive).
    out.normal = normalize(quat_rotate(p.rotation, v.normal / p.scale.xyz));
    out.color = p.color.rgb;
    out.light = light_position(world);
    return out;
}

@vertex
fn vs_prop_shadow(v: PropVertex, p: PropInstance) -> @builtin(position) vec4<f32> {
    let world = quat_rotate(p.rotation, v.position * p.scale.xyz) + p.translation.xyz;
    return globals.light_view_proj * vec4<f32>(world, 1.0);
}

@fragment
fn fs_lit(in: LitVarying) -> @location(0) vec4<f32> {
    return finish(shade(in.color, in.normal, in.light));
}

@fragment
fn fs_cell(in: CellVarying) -> @location(0) vec4<f32> {
    // Framebuffer x runs right and y down, so dpdy x dpdx points towards the viewer on the
    // front faces that survive culling. Taken first, in uniform control flow.
    let normal = cross(dpdy(in.world), dpdx(in.world));
    return finish(shade(in.color, normal, in.light));
}

@fragment
fn fs_cell_unshadowed(in: PlainCellVarying) -> @location(0) vec4<f32> {
    // As `fs_cell`, with every face fully lit where it faces the light.
    let n = normalize(cross(dpdy(in.world), dpdx(in.world)));
    return finish(lit(in.color, n, max(dot(n, globals.light_dir.xyz), 0.0)));
}

@vertex
fn vs_ground(@builtin(vertex_index) i: u32) -> GroundVarying {
    let corner = quad_corner(i);
    let xz = globals.ground.xy + corner * globals.ground.z;
    let world = vec3<f32>(xz.x, 0.0, xz.y);
    var out: GroundVarying;
    out.world = world;
    out.clip = globals.view_proj * vec4<f32>(world, 1.0);
    out.light = light_position(world);
    return out;
}

@fragment
fn fs_ground(in: GroundVarying) -> @location(0) vec4<f32> {
    let d = length(in.world.xz - globals.ground.xy) / globals.ground.z;
    if (d > 1.0) {
        // Beyond the disc the background shows (it is the clear colour: nothing to draw).
        discard;
    }
    let square = floor(in.world.xz / globals.ground.w);
    let odd = ((i32(square.x) + i32(square.y)) & 1) == 1;
    let albedo = select(globals.ground_color_a.rgb, globals.ground_color_b.rgb, odd);
    let l = globals.light_dir.xyz;
    let ambient = globals.light_dir.w;
    let direct = max(l.y, 0.0) * shadow_factor(in.light);
    // Contact occlusion darkens the sky light and, less, the direct light, so the ground
    // under a foot reads as touched even where the shadow map says "lit" (or is off).
    let uv = (in.world.xz - globals.contact.xy) / (2.0 * globals.contact.z) + vec2<f32>(0.5);
    let inside = all(uv >= vec2<f32>(0.0)) && all(uv <= vec2<f32>(1.0));
    let occlusion = select(0.0, textureSampleLevel(contact_map, contact_sampler, uv, 0.0).r, inside)
        * globals.contact.w;
    let lit = albedo * (ambient * (1.0 - occlusion) + (1.0 - ambient) * direct * (1.0 - 0.6 * occlusion));
    // Fade into the background towards the edge so the plane has no hard border.
    let fade = smoothstep(0.55, 1.0, d);
    return finish(mix(lit, globals.background.rgb, fade));
}

@vertex
fn vs_point(@location(0) center: vec3<f32>, @builtin(vertex_index) i: u32) -> PointVarying {
    let corner = quad_corner(i);
    let c = globals.view_proj * vec4<f32>(center, 1.0);
    // A diameter of params.y pixels: half of it per side, 2 / viewport NDC units per pixel.
    let offset = corner * globals.params.y / globals.viewport.xy * c.w;
    var out: PointVarying;
    out.clip = vec4<f32>(c.xy + offset, c.zw);
    out.corner = corner;
    return out;
}

@fragment
fn fs_point(in: PointVarying) -> @location(0) vec4<f32> {
    if (dot(in.corner, in.corner) > 1.0) {
        discard;
    }
    return finish(globals.point_color.rgb);
}
