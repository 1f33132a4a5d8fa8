// Read-back path: the same skin + morph as the vertex shader, written to a buffer.

// [0, n): model-space positions (w = 1); [n, 2n): unit normals (w = 0).
@group(2) @binding(0) var<storage, read_write> deformed: array<vec4<f32>>;

@compute @workgroup_size(64)
fn cs_deform(@builtin(global_invocation_id) id: vec3<u32>) {
    let v = id.x;
    let n = params.vertex_count;
    if (v >= n) {
        return;
    }
    let d = deform(v);
    deformed[v] = vec4<f32>(d.position, 1.0);
    deformed[n + v] = vec4<f32>(d.normal, 0.0);
}
