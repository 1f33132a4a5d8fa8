// Drawing: deform in the vertex shader, one directional light plus ambient.

@group(1) @binding(4) var base_texture: texture_2d<f32>;
@group(1) @binding(5) var base_sampler: sampler;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) uv: vec2<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) v: u32) -> VsOut {
    let d = deform(v);
    var out: VsOut;
    out.clip = globals.view_proj * vec4<f32>(d.position, 1.0);
    out.normal = d.normal;
    out.uv = verts[2u * params.vertex_count + v].xy;
    return out;
}

@fragment
fn fs_main(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let texel = textureSample(base_texture, base_sampler, in.uv);
    let has_texture = (params.flags & 2u) != 0u;
    let base = params.base_color * select(vec4<f32>(1.0), texel, has_texture);
    var n = in.normal;
    let len = length(n);
    n = select(vec3<f32>(0.0), n / len, len > 0.0);
    n = select(-n, n, front);
    let diffuse = max(dot(n, globals.light.xyz), 0.0);
    let ambient = globals.light.w;
    return vec4<f32>(base.rgb * (ambient + (1.0 - ambient) * diffuse), 1.0);
}

// Overlay lines and triangles (grid, bones, joints) with a colour per vertex.
struct LineOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_overlay(@location(0) position: vec3<f32>, @location(1) color: vec4<f32>) -> LineOut {
    var out: LineOut;
    out.clip = globals.view_proj * vec4<f32>(position, 1.0);
    out.color = color;
    return out;
}

@fragment
fn fs_overlay(in: LineOut) -> @location(0) vec4<f32> {
    return in.color;
}
