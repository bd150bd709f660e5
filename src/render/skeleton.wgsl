// The skeleton player's scene: lit instanced bones and joints, a ground grid, and
// the blit that puts the offscreen picture into egui's render pass.

struct Scene {
    view_proj: mat4x4<f32>,
    // xyz: direction towards the light (world), w: ambient term.
    light: vec4<f32>,
    // xyz: camera position (world), w: distance at which the grid fades out.
    eye: vec4<f32>,
};

@group(0) @binding(0) var<uniform> scene: Scene;

struct MeshIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

// One bone (a prism from `a` to `b`) or one joint (a sphere at `a`, when a == b).
struct InstanceIn {
    @location(2) a: vec4<f32>, // xyz start, w radius
    @location(3) b: vec4<f32>, // xyz end
    @location(4) colour: vec4<f32>,
};

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) colour: vec4<f32>,
};

@vertex
fn vs_mesh(v: MeshIn, i: InstanceIn) -> MeshOut {
    let axis = i.b.xyz - i.a.xyz;
    let len = length(axis);
    var z = vec3<f32>(0.0, 1.0, 0.0);
    if (len > 1e-6) {
        z = axis / len;
    }
    // Any two unit vectors perpendicular to the bone.
    var helper = vec3<f32>(1.0, 0.0, 0.0);
    if (abs(z.x) > 0.9) {
        helper = vec3<f32>(0.0, 0.0, 1.0);
    }
    let x = normalize(cross(helper, z));
    let y = cross(z, x);
    let r = i.a.w;
    // Mesh z in [0, 1] runs along the bone; a sphere mesh (len = 0) is centred.
    let local = v.position;
    let world = i.a.xyz + x * (local.x * r) + y * (local.y * r) + z * (local.z * max(len, r));
    var out: MeshOut;
    out.clip = scene.view_proj * vec4<f32>(world, 1.0);
    out.normal = normalize(x * v.normal.x + y * v.normal.y + z * v.normal.z);
    out.colour = i.colour;
    return out;
}

@fragment
fn fs_mesh(in: MeshOut) -> @location(0) vec4<f32> {
    let diffuse = max(dot(normalize(in.normal), normalize(scene.light.xyz)), 0.0);
    let shade = scene.light.w + (1.0 - scene.light.w) * diffuse;
    return vec4<f32>(in.colour.rgb * shade, in.colour.a);
}

struct LineIn {
    @location(0) position: vec3<f32>,
    @location(1) colour: vec4<f32>,
};

struct LineOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec4<f32>,
    @location(1) world: vec3<f32>,
};

@vertex
fn vs_line(v: LineIn) -> LineOut {
    var out: LineOut;
    out.clip = scene.view_proj * vec4<f32>(v.position, 1.0);
    out.colour = v.colour;
    out.world = v.position;
    return out;
}

@fragment
fn fs_line(in: LineOut) -> @location(0) vec4<f32> {
    // Fade the grid with distance from the camera's ground point, into the background.
    let ground_eye = vec3<f32>(scene.eye.x, 0.0, scene.eye.z);
    let fade = clamp(1.0 - distance(in.world, ground_eye) / scene.eye.w, 0.0, 1.0);
    return vec4<f32>(in.colour.rgb, in.colour.a * fade);
}

// Blit: one triangle covering the viewport egui gives the callback.
@group(0) @binding(0) var picture: texture_2d<f32>;
@group(0) @binding(1) var picture_sampler: sampler;

struct BlitOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_blit(@builtin(vertex_index) index: u32) -> BlitOut {
    let uv = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u));
    var out: BlitOut;
    out.clip = vec4<f32>(uv * vec2<f32>(2.0, -2.0) + vec2<f32>(-1.0, 1.0), 0.0, 1.0);
    out.uv = uv;
    return out;
}

@fragment
fn fs_blit(in: BlitOut) -> @location(0) vec4<f32> {
    return textureSample(picture, picture_sampler, in.uv);
}
