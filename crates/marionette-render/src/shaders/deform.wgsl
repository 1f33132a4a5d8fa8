// Skin + morph, shared by the vertex shader (drawing) and the compute shader (read-back).
//
// Conventions: column-major mat4x4, column vectors (p' = M * p), metres. Matches
// marionette-core's `Model::deform_primitive`: morph targets first (v = base + Σ wᵢ·Δᵢ),
// then linear-blend skinning with every influence set (v' = Σ wⱼ · palette[jⱼ] · v), normals
// by the cofactor (inverse transpose up to scale) of the blended matrix; unskinned
// primitives use their node's model matrix.

struct Globals {
    view_proj: mat4x4<f32>,
    // xyz: unit direction towards the light (model space); w: ambient term in [0, 1].
    light: vec4<f32>,
};

struct DrawParams {
    // Model matrix of the instance's node (used when the primitive is not skinned).
    node: mat4x4<f32>,
    // Linear RGBA base colour factor.
    base_color: vec4<f32>,
    vertex_count: u32,
    // Influences per vertex (4 × the number of JOINTS_n/WEIGHTS_n sets).
    per_vertex: u32,
    target_count: u32,
    // bit 0: skinned; bit 1: has base colour texture.
    flags: u32,
    palette_offset: u32,
    palette_len: u32,
    weight_offset: u32,
    _pad: u32,
};

@group(0) @binding(0) var<uniform> globals: Globals;
// Skinning matrices of every skin, concatenated (skin s starts at DrawParams.palette_offset).
@group(0) @binding(1) var<storage, read> palette: array<mat4x4<f32>>;
// Morph weights of every slot, as PoseBuffers::weights.
@group(0) @binding(2) var<storage, read> morph_weights: array<f32>;

@group(1) @binding(0) var<uniform> params: DrawParams;
// [0, n): bind-space positions; [n, 2n): normals; [2n, 3n): TEXCOORD_0 in xy.
@group(1) @binding(1) var<storage, read> verts: array<vec4<f32>>;
// [0, n·k): joint indices; [n·k, 2·n·k): weights as f32 bits. k = per_vertex.
@group(1) @binding(2) var<storage, read> influences: array<u32>;
// Target t: position deltas at [2t·n, (2t+1)·n), normal deltas at [(2t+1)·n, (2t+2)·n).
@group(1) @binding(3) var<storage, read> morph_deltas: array<vec4<f32>>;

struct Deformed {
    position: vec3<f32>,
    normal: vec3<f32>,
};

fn blended_matrix(v: u32) -> mat4x4<f32> {
    if ((params.flags & 1u) == 0u) {
        return params.node;
    }
    let n = params.vertex_count;
    let k = params.per_vertex;
    var c0 = vec4<f32>(0.0);
    var c1 = vec4<f32>(0.0);
    var c2 = vec4<f32>(0.0);
    var c3 = vec4<f32>(0.0);
    for (var i = 0u; i < k; i = i + 1u) {
        let w = bitcast<f32>(influences[n * k + v * k + i]);
        if (w != 0.0) {
            let j = min(influences[v * k + i], params.palette_len - 1u);
            let m = palette[params.palette_offset + j];
            c0 = c0 + m[0] * w;
            c1 = c1 + m[1] * w;
            c2 = c2 + m[2] * w;
            c3 = c3 + m[3] * w;
        }
    }
    return mat4x4<f32>(c0, c1, c2, c3);
}

fn deform(v: u32) -> Deformed {
    let n = params.vertex_count;
    var p = verts[v].xyz;
    var nr = verts[n + v].xyz;
    for (var t = 0u; t < params.target_count; t = t + 1u) {
        let w = morph_weights[params.weight_offset + t];
        if (w != 0.0) {
            p = p + morph_deltas[2u * t * n + v].xyz * w;
            nr = nr + morph_deltas[(2u * t + 1u) * n + v].xyz * w;
        }
    }
    let m = blended_matrix(v);
    var out: Deformed;
    out.position = m[0].xyz * p.x + m[1].xyz * p.y + m[2].xyz * p.z + m[3].xyz;
    let a0 = m[0].xyz;
    let a1 = m[1].xyz;
    let a2 = m[2].xyz;
    var r = mat3x3<f32>(cross(a1, a2), cross(a2, a0), cross(a0, a1)) * nr;
    if (dot(a0, cross(a1, a2)) < 0.0) {
        r = -r;
    }
    let len = length(r);
    out.normal = select(vec3<f32>(0.0), r / len, len > 0.0);
    return out;
}
