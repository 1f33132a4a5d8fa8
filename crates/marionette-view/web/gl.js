// WebGL2 drawing of a marionette pose: morph targets then linear-blend skinning in the
// vertex shader (a port of marionette-render's deform.wgsl), one directional light plus
// ambient in linear colour written as sRGB (render's draw.wgsl), and render's orbit camera
// (camera.rs): yaw about +Y, pitch above the horizon, 35° vertical field of view.
//
// Every array lives in an RGBA32F texture read by index (`texelFetch`), as the WGSL reads
// storage buffers; the vertex is `gl_VertexID` of an indexed draw.

const TEX_W = 1024;

// marionette-render's View::new: background and ambient (linear).
export const BACKGROUND_LINEAR = [0.02, 0.025, 0.035];
export const AMBIENT = 0.3;

export function linearToSrgb(c) {
  return c <= 0.0031308 ? c * 12.92 : 1.055 * Math.pow(c, 1 / 2.4) - 0.055;
}

const FETCH = `
const int TEX_W = ${TEX_W};
vec4 fetch(sampler2D t, int i) { return texelFetch(t, ivec2(i % TEX_W, i / TEX_W), 0); }
float component(vec4 v, int c) { return c == 0 ? v.x : c == 1 ? v.y : c == 2 ? v.z : v.w; }
vec3 to_srgb(vec3 c) {
  return mix(c * 12.92, 1.055 * pow(max(c, vec3(0.0)), vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}
`;

const MESH_VS = `#version 300 es
precision highp float;
precision highp int;
precision highp sampler2D;
${FETCH}
uniform mat4 u_view_proj;
uniform mat4 u_world;
uniform mat4 u_node;
uniform sampler2D u_verts;
uniform sampler2D u_infl;
uniform sampler2D u_morph;
uniform sampler2D u_palette;
uniform sampler2D u_weights;
uniform int u_n;
uniform int u_k;
uniform int u_targets;
uniform int u_skinned;
uniform int u_palette_offset;
uniform int u_palette_len;
uniform int u_weight_offset;
out vec3 v_normal;
out vec2 v_uv;

mat4 palette_at(int j) {
  int b = (u_palette_offset + j) * 4;
  return mat4(fetch(u_palette, b), fetch(u_palette, b + 1), fetch(u_palette, b + 2), fetch(u_palette, b + 3));
}

void main() {
  int v = gl_VertexID;
  vec3 p = fetch(u_verts, v).xyz;
  vec3 nr = fetch(u_verts, u_n + v).xyz;
  v_uv = fetch(u_verts, 2 * u_n + v).xy;
  for (int t = 0; t < u_targets; t++) {
    int wi = u_weight_offset + t;
    float w = component(fetch(u_weights, wi / 4), wi % 4);
    if (w != 0.0) {
      p += fetch(u_morph, 2 * t * u_n + v).xyz * w;
      nr += fetch(u_morph, (2 * t + 1) * u_n + v).xyz * w;
    }
  }
  mat4 m = u_node;
  if (u_skinned != 0) {
    m = mat4(0.0);
    for (int i = 0; i < u_k; i += 4) {
      vec4 js = fetch(u_infl, (v * u_k + i) / 4);
      vec4 ws = fetch(u_infl, (u_n * u_k + v * u_k + i) / 4);
      for (int c = 0; c < 4; c++) {
        float w = component(ws, c);
        if (w != 0.0) {
          m += palette_at(min(int(component(js, c)), u_palette_len - 1)) * w;
        }
      }
    }
  }
  vec3 a0 = m[0].xyz;
  vec3 a1 = m[1].xyz;
  vec3 a2 = m[2].xyz;
  vec3 r = mat3(cross(a1, a2), cross(a2, a0), cross(a0, a1)) * nr;
  if (dot(a0, cross(a1, a2)) < 0.0) { r = -r; }
  v_normal = mat3(u_world) * r;
  gl_Position = u_view_proj * u_world * m * vec4(p, 1.0);
}
`;

const MESH_FS = `#version 300 es
precision highp float;
precision highp int;
precision highp sampler2D;
${FETCH}
uniform vec4 u_base_color;
uniform int u_textured;
uniform sampler2D u_texture;
uniform vec4 u_light;
in vec3 v_normal;
in vec2 v_uv;
out vec4 out_color;
void main() {
  vec4 texel = texture(u_texture, v_uv);
  vec4 base = u_base_color * (u_textured != 0 ? texel : vec4(1.0));
  float len = length(v_normal);
  vec3 n = len > 0.0 ? v_normal / len : vec3(0.0);
  if (!gl_FrontFacing) { n = -n; }
  float diffuse = max(dot(n, u_light.xyz), 0.0);
  float ambient = u_light.w;
  out_color = vec4(to_srgb(base.rgb * (ambient + (1.0 - ambient) * diffuse)), 1.0);
}
`;

const LINE_VS = `#version 300 es
precision highp float;
uniform mat4 u_view_proj;
uniform float u_point_size;
in vec3 a_position;
in vec4 a_color;
out vec4 v_color;
void main() {
  v_color = a_color;
  gl_PointSize = u_point_size;
  gl_Position = u_view_proj * vec4(a_position, 1.0);
}
`;

const LINE_FS = `#version 300 es
precision highp float;
${FETCH}
in vec4 v_color;
out vec4 out_color;
void main() { out_color = vec4(to_srgb(v_color.rgb), v_color.a); }
`;

function compile(gl, vs, fs) {
  const program = gl.createProgram();
  for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
      throw new Error('shader: ' + gl.getShaderInfoLog(s));
    }
    gl.attachShader(program, s);
  }
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) {
    throw new Error('program: ' + gl.getProgramInfoLog(program));
  }
  const uniforms = {};
  const count = gl.getProgramParameter(program, gl.ACTIVE_UNIFORMS);
  for (let i = 0; i < count; i++) {
    const info = gl.getActiveUniform(program, i);
    uniforms[info.name] = gl.getUniformLocation(program, info.name);
  }
  return { program, uniforms };
}

// An RGBA32F texture of `texels` vec4s (at least one), filled from `data` when given.
function dataTexture(gl, texels, data) {
  const count = Math.max(1, texels);
  const height = Math.ceil(count / TEX_W);
  const tex = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, tex);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
  const full = new Float32Array(TEX_W * height * 4);
  if (data) full.set(data.subarray(0, Math.min(data.length, full.length)));
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, TEX_W, height, 0, gl.RGBA, gl.FLOAT, full);
  return { tex, height, full };
}

function updateTexture(gl, t, data) {
  t.full.fill(0);
  t.full.set(data.subarray(0, Math.min(data.length, t.full.length)));
  gl.bindTexture(gl.TEXTURE_2D, t.tex);
  gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, TEX_W, t.height, gl.RGBA, gl.FLOAT, t.full);
}

// ---- camera (marionette-render's Camera) ----

const norm = (v) => {
  const l = Math.hypot(v[0], v[1], v[2]);
  return l > 0 ? [v[0] / l, v[1] / l, v[2] / l] : null;
};
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];

export function mul(a, b) {
  const o = new Float32Array(16);
  for (let c = 0; c < 4; c++) {
    for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      o[c * 4 + r] = s;
    }
  }
  return o;
}

export function eye(cam) {
  const yaw = (cam.yaw_deg * Math.PI) / 180;
  const pitch = (cam.pitch_deg * Math.PI) / 180;
  const d = [Math.sin(yaw) * Math.cos(pitch), Math.sin(pitch), Math.cos(yaw) * Math.cos(pitch)];
  return [0, 1, 2].map((i) => cam.target[i] + d[i] * cam.distance);
}

// Projection × view (OpenGL depth −1..1), column-major.
export function viewProj(cam, aspect) {
  const e = eye(cam);
  const up = Math.abs(cam.pitch_deg) > 89 ? [0, 0, 1] : [0, 1, 0];
  const f = norm([cam.target[0] - e[0], cam.target[1] - e[1], cam.target[2] - e[2]]) || [0, 0, -1];
  const s = norm(cross(f, up)) || [1, 0, 0];
  const u = cross(s, f);
  const view = new Float32Array([
    s[0], u[0], -f[0], 0,
    s[1], u[1], -f[1], 0,
    s[2], u[2], -f[2], 0,
    -dot(s, e), -dot(u, e), dot(f, e), 1,
  ]);
  const near = Math.max(cam.distance * 0.01, 1e-4);
  const far = cam.distance * 10 + 1;
  const t = 1 / Math.tan(((cam.fov_y_deg * Math.PI) / 180) * 0.5);
  const proj = new Float32Array([
    t / aspect, 0, 0, 0,
    0, t, 0, 0,
    0, 0, (far + near) / (near - far), -1,
    0, 0, (2 * far * near) / (near - far), 0,
  ]);
  return mul(proj, view);
}

// Unit direction towards the light: from above, over the camera's right shoulder.
export function lightDirection(cam) {
  const e = eye(cam);
  const toEye = norm([e[0] - cam.target[0], e[1] - cam.target[1], e[2] - cam.target[2]]) || [0, 0, 1];
  const right = norm(cross([0, 1, 0], toEye)) || [1, 0, 0];
  return norm([toEye[0] + right[0] * 0.5, toEye[1] + 1.2 + right[1] * 0.5, toEye[2] + right[2] * 0.5]);
}

// Projects a model-space point to canvas pixels (y down); null behind the eye.
export function project(m, p, width, height) {
  const x = m[0] * p[0] + m[4] * p[1] + m[8] * p[2] + m[12];
  const y = m[1] * p[0] + m[5] * p[1] + m[9] * p[2] + m[13];
  const w = m[3] * p[0] + m[7] * p[1] + m[11] * p[2] + m[15];
  if (w <= 0) return null;
  return [((x / w + 1) / 2) * width, ((1 - y / w) / 2) * height];
}

// ---- the renderer ----

export class Renderer {
  constructor(canvas) {
    const gl = canvas.getContext('webgl2', { antialias: true, preserveDrawingBuffer: true });
    if (!gl) throw new Error('this browser has no WebGL2');
    this.gl = gl;
    this.canvas = canvas;
    this.mesh = compile(gl, MESH_VS, MESH_FS);
    this.line = compile(gl, LINE_VS, LINE_FS);
    this.lineAttribs = {
      position: gl.getAttribLocation(this.line.program, 'a_position'),
      color: gl.getAttribLocation(this.line.program, 'a_color'),
    };
    this.emptyVao = gl.createVertexArray();
    this.lineVao = gl.createVertexArray();
    this.lineBuffer = gl.createBuffer();
    this.draws = [];
    this.white = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.white);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, 1, 1, 0, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array([255, 255, 255, 255]));
  }

  // Uploads the asset: its primitives (from the geometry blob) and decoded images.
  setAsset(desc, geometry, images) {
    const gl = this.gl;
    this.desc = desc;
    const paletteCount = desc.skin_joint_counts.reduce((a, b) => a + b, 0);
    this.paletteOffsets = [];
    let off = 0;
    for (const n of desc.skin_joint_counts) {
      this.paletteOffsets.push(off);
      off += n;
    }
    this.palette = dataTexture(gl, paletteCount * 4, null);
    this.weights = dataTexture(gl, Math.ceil(desc.weight_count / 4), null);
    const textures = new Map();
    for (const [index, bitmap] of images) {
      const tex = gl.createTexture();
      gl.bindTexture(gl.TEXTURE_2D, tex);
      gl.pixelStorei(gl.UNPACK_COLORSPACE_CONVERSION_WEBGL, gl.NONE);
      gl.texImage2D(gl.TEXTURE_2D, 0, gl.SRGB8_ALPHA8, gl.RGBA, gl.UNSIGNED_BYTE, bitmap);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.REPEAT);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.REPEAT);
      textures.set(index, tex);
    }
    this.draws = desc.draws.map((d) => {
      const n = d.vertex_count;
      const k = d.per_vertex;
      const f32 = (offset, count) => new Float32Array(geometry, offset, count);
      const indices = new Uint32Array(geometry, d.indices_offset, d.index_count);
      const ibo = gl.createBuffer();
      gl.bindVertexArray(this.emptyVao);
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
      gl.bindVertexArray(null);
      return {
        info: d,
        ibo,
        verts: dataTexture(gl, 3 * n, f32(d.verts_offset, 12 * n)),
        infl: dataTexture(gl, d.skin == null ? 1 : (2 * n * k) / 4, d.skin == null ? null : f32(d.influences_offset, 2 * n * k)),
        morph: dataTexture(gl, 2 * d.target_count * n, d.target_count ? f32(d.morph_offset, 8 * d.target_count * n) : null),
        texture: d.image != null ? textures.get(d.image) : null,
      };
    });
  }

  // Uploads one pose: palettes (column-major mat4s of every skin) and morph weights.
  setPose(palettes, weights) {
    const gl = this.gl;
    if (palettes.length) updateTexture(gl, this.palette, palettes);
    if (weights.length) updateTexture(gl, this.weights, weights);
  }

  // Draws the meshes, then `lines` (depth-tested, [x,y,z,r,g,b,a] per vertex) and
  // `onTop` (lines and points drawn over everything).
  draw(cam, world, lines, onTop, points) {
    const gl = this.gl;
    const { width, height } = this.canvas;
    gl.viewport(0, 0, width, height);
    const bg = BACKGROUND_LINEAR.map(linearToSrgb);
    gl.clearColor(bg[0], bg[1], bg[2], 1);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    gl.disable(gl.CULL_FACE);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    const vp = viewProj(cam, width / height);
    const light = lightDirection(cam);
    const { program, uniforms: u } = this.mesh;
    gl.useProgram(program);
    gl.bindVertexArray(this.emptyVao);
    gl.uniformMatrix4fv(u.u_view_proj, false, vp);
    gl.uniformMatrix4fv(u.u_world, false, world);
    gl.uniform4f(u.u_light, light[0], light[1], light[2], AMBIENT);
    const bind = (unit, name, tex) => {
      gl.activeTexture(gl.TEXTURE0 + unit);
      gl.bindTexture(gl.TEXTURE_2D, tex);
      gl.uniform1i(u[name], unit);
    };
    bind(3, 'u_palette', this.palette.tex);
    bind(4, 'u_weights', this.weights.tex);
    for (const d of this.draws) {
      const i = d.info;
      bind(0, 'u_verts', d.verts.tex);
      bind(1, 'u_infl', d.infl.tex);
      bind(2, 'u_morph', d.morph.tex);
      bind(5, 'u_texture', d.texture || this.white);
      gl.uniformMatrix4fv(u.u_node, false, this.nodeMatrix(i.node_joint));
      gl.uniform1i(u.u_n, i.vertex_count);
      gl.uniform1i(u.u_k, i.per_vertex);
      gl.uniform1i(u.u_targets, i.target_count);
      gl.uniform1i(u.u_skinned, i.skin == null ? 0 : 1);
      gl.uniform1i(u.u_palette_offset, i.skin == null ? 0 : this.paletteOffsets[i.skin]);
      gl.uniform1i(u.u_palette_len, i.skin == null ? 1 : this.desc.skin_joint_counts[i.skin]);
      gl.uniform1i(u.u_weight_offset, i.weight_offset);
      gl.uniform4fv(u.u_base_color, i.base_color);
      gl.uniform1i(u.u_textured, d.texture ? 1 : 0);
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, d.ibo);
      gl.drawElements(gl.TRIANGLES, i.index_count, gl.UNSIGNED_INT, 0);
    }
    gl.bindVertexArray(null);
    this.drawLines(vp, lines, gl.LINES, true);
    this.drawLines(vp, onTop, gl.LINES, false);
    this.drawLines(vp, points, gl.POINTS, false);
    return vp;
  }

  nodeMatrix(joint) {
    const m = this.modelMatrices;
    return m && m.length >= (joint + 1) * 16 ? m.subarray(joint * 16, joint * 16 + 16) : new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
  }

  drawLines(vp, data, mode, depth) {
    if (!data || !data.length) return;
    const gl = this.gl;
    const { program, uniforms: u } = this.line;
    gl.useProgram(program);
    gl.uniformMatrix4fv(u.u_view_proj, false, vp);
    gl.uniform1f(u.u_point_size, this.pointSize || 7.0);
    gl.bindVertexArray(this.lineVao);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.lineBuffer);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(data), gl.STREAM_DRAW);
    const a = this.lineAttribs;
    gl.enableVertexAttribArray(a.position);
    gl.vertexAttribPointer(a.position, 3, gl.FLOAT, false, 28, 0);
    gl.enableVertexAttribArray(a.color);
    gl.vertexAttribPointer(a.color, 4, gl.FLOAT, false, 28, 12);
    if (depth) gl.enable(gl.DEPTH_TEST);
    else gl.disable(gl.DEPTH_TEST);
    gl.drawArrays(mode, 0, data.length / 7);
    gl.bindVertexArray(null);
  }
}
