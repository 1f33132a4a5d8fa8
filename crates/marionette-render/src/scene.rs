//! A model uploaded to the GPU: static vertex data per primitive, and per-frame pose data
//! (skinning palettes, morph weights, node matrices).

use crate::error::RenderError;
use crate::geometry::{compute_normals, triangle_list};
use crate::gpu::Gpu;
use glam::{Mat4, Vec3};
use marionette_core::{Model, PoseBuffers};
use marionette_gltf::Materials;
use wgpu::util::DeviceExt;

/// Uniform of one draw; must match `DrawParams` in `deform.wgsl` (112 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct DrawParams {
    node: [f32; 16],
    base_color: [f32; 4],
    vertex_count: u32,
    per_vertex: u32,
    target_count: u32,
    flags: u32,
    palette_offset: u32,
    palette_len: u32,
    weight_offset: u32,
    _pad: u32,
}

/// Uniform shared by every draw; must match `Globals` in `deform.wgsl` (80 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct Globals {
    pub view_proj: [f32; 16],
    pub light: [f32; 4],
}

const FLAG_SKINNED: u32 = 1;
const FLAG_TEXTURED: u32 = 2;

pub(crate) struct Draw {
    pub instance: usize,
    pub primitive: usize,
    pub vertex_count: u32,
    pub index_count: u32,
    pub index_buffer: Option<wgpu::Buffer>,
    params: DrawParams,
    params_buffer: wgpu::Buffer,
    pub bind_group: wgpu::BindGroup,
    output: wgpu::Buffer,
    pub output_bind_group: wgpu::BindGroup,
    /// The source has normals (else they were computed and the CPU reference has none).
    pub source_normals: bool,
}

/// Skinned and morphed positions and normals of one primitive, read back from the GPU.
#[derive(Clone, Debug, PartialEq)]
pub struct DeformedPrimitive {
    /// Index of the mesh instance in `Model::instances`.
    pub instance: usize,
    /// Primitive index within that instance's mesh.
    pub primitive: usize,
    /// Model-space positions (metres).
    pub positions: Vec<Vec3>,
    /// Unit model-space normals (zero where the blended matrix is singular).
    pub normals: Vec<Vec3>,
    /// Whether the file gave normals (if not, the renderer computed them from triangles).
    pub source_normals: bool,
}

/// A [`Model`] on the GPU. Build with [`GpuModel::new`], feed poses with
/// [`GpuModel::update`], draw with [`crate::Renderer`], read back with
/// [`GpuModel::read_deformed`].
pub struct GpuModel {
    pub(crate) draws: Vec<Draw>,
    pub(crate) globals: wgpu::Buffer,
    pub(crate) globals_bind_group: wgpu::BindGroup,
    palette: wgpu::Buffer,
    weights: wgpu::Buffer,
    palette_total: usize,
    weight_count: usize,
    joint_count: usize,
    /// Things rendered with a caveat (computed normals, missing textures, skipped primitives).
    pub warnings: Vec<String>,
}

fn buffer_init(gpu: &Gpu, label: &str, bytes: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
    // Bindings cannot be empty: pad to at least one mat4.
    let mut data = bytes.to_vec();
    if data.len() < 64 {
        data.resize(64, 0);
    }
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: &data,
            usage,
        })
}

fn vec4s(v: &[Vec3], w: f32) -> impl Iterator<Item = [f32; 4]> + '_ {
    v.iter().map(move |p| [p.x, p.y, p.z, w])
}

impl GpuModel {
    /// Uploads every primitive of every mesh instance. `materials` (from
    /// [`marionette_gltf::load_materials`]) gives colours and textures; without it every
    /// primitive is light grey. Problems that can be worked around become
    /// [`GpuModel::warnings`]; a model the GPU would read out of bounds is an error.
    pub fn new(
        gpu: &Gpu,
        model: &Model,
        materials: Option<&Materials>,
    ) -> Result<GpuModel, RenderError> {
        gpu.checked("uploading the model", || Self::build(gpu, model, materials))
    }

    fn build(
        gpu: &Gpu,
        model: &Model,
        materials: Option<&Materials>,
    ) -> Result<GpuModel, RenderError> {
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let mut warnings = Vec::new();
        let mut palette_offsets = Vec::with_capacity(model.skins.len());
        let mut palette_total = 0usize;
        for s in &model.skins {
            palette_offsets.push(palette_total as u32);
            palette_total += s.joints.len();
        }
        let weight_count = model.rest_weights().len();
        let palette = buffer_init(gpu, "palette", &vec![0u8; palette_total * 64], storage);
        let weights = buffer_init(gpu, "morph weights", &vec![0u8; weight_count * 4], storage);
        let globals = buffer_init(
            gpu,
            "globals",
            bytemuck::bytes_of(&Globals::zeroed()),
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let p = &gpu.pipelines;
        let globals_bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals"),
            layout: &p.globals_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: globals.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: palette.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: weights.as_entire_binding(),
                },
            ],
        });
        let textures = Textures::new(gpu, materials, &mut warnings);
        let max_binding = gpu.device.limits().max_storage_buffer_binding_size;
        let mut draws = Vec::new();
        for (i, inst) in model.instances.iter().enumerate() {
            let mesh = &model.meshes[inst.mesh];
            for (pi, prim) in mesh.primitives.iter().enumerate() {
                let here = format!("mesh {} primitive {pi} (instance {i})", inst.mesh);
                let n = prim.positions.len();
                if n == 0 {
                    warnings.push(format!("{here}: no vertices, skipped"));
                    continue;
                }
                let tris = triangle_list(prim).map_err(|r| RenderError::input(&here, r))?;
                if tris.is_none() {
                    warnings.push(format!(
                        "{here}: glTF mode {} (points/lines) is not drawn",
                        prim.mode
                    ));
                }
                let source_normals = matches!(&prim.normals, Some(v) if v.len() == n);
                let normals = match &prim.normals {
                    Some(v) if v.len() == n => v.clone(),
                    _ => {
                        warnings.push(format!("{here}: no normals, computed from the triangles"));
                        compute_normals(&prim.positions, tris.as_deref().unwrap_or(&[]))
                    }
                };
                let material = materials.map(|m| m.get(inst.mesh, pi)).unwrap_or_default();
                let uvs: Vec<[f32; 2]> = match &material.texcoords {
                    Some(t) if t.len() == n => t.clone(),
                    Some(t) => {
                        warnings.push(format!(
                            "{here}: {} texture coordinates for {n} vertices, ignored",
                            t.len()
                        ));
                        vec![[0.0; 2]; n]
                    }
                    None => vec![[0.0; 2]; n],
                };
                let mut verts: Vec<[f32; 4]> = Vec::with_capacity(3 * n);
                verts.extend(vec4s(&prim.positions, 1.0));
                verts.extend(vec4s(&normals, 0.0));
                verts.extend(uvs.iter().map(|t| [t[0], t[1], 0.0, 0.0]));

                // Influences: joints then weight bits, k per vertex.
                let (mut per_vertex, mut flags, mut palette_offset, mut palette_len) = (0, 0, 0, 1);
                let mut infl: Vec<u32> = Vec::new();
                match (inst.skin, &prim.influences) {
                    (Some(s), Some(inf)) => {
                        if inf.vertex_count() != n {
                            return Err(RenderError::input(
                                &here,
                                format!(
                                    "{} influence vertices for {n} positions",
                                    inf.vertex_count()
                                ),
                            ));
                        }
                        let len = model.skins[s].joints.len();
                        if let Some((&j, _)) = inf
                            .joints
                            .iter()
                            .zip(&inf.weights)
                            .find(|(&j, &w)| w != 0.0 && j as usize >= len)
                        {
                            return Err(RenderError::input(
                                &here,
                                format!("influence joint {j} is past skin {s}'s {len} joints"),
                            ));
                        }
                        per_vertex = inf.per_vertex as u32;
                        flags |= FLAG_SKINNED;
                        palette_offset = palette_offsets[s];
                        palette_len = len as u32;
                        infl.extend(inf.joints.iter().map(|&j| j as u32));
                        infl.extend(inf.weights.iter().map(|w| w.to_bits()));
                    }
                    (Some(_), None) => warnings.push(format!(
                        "{here}: skinned instance without JOINTS/WEIGHTS, drawn rigidly"
                    )),
                    _ => {}
                }
                let targets = prim.morph_targets.len();
                let weight_offset = match inst.morph_slot {
                    Some(slot) if targets > 0 => model.morph_slots[slot].offset,
                    _ => 0,
                };
                let target_count = if inst.morph_slot.is_some() {
                    targets as u32
                } else {
                    0
                };
                let mut morph: Vec<[f32; 4]> = Vec::with_capacity(2 * targets * n);
                let zeros = vec![Vec3::ZERO; n];
                for (t, target) in prim.morph_targets.iter().enumerate() {
                    for (what, d) in [
                        ("position", &target.position_deltas),
                        ("normal", &target.normal_deltas),
                    ] {
                        let d = d.as_deref().unwrap_or(&zeros);
                        if d.len() != n {
                            return Err(RenderError::input(
                                &here,
                                format!(
                                    "morph target {t} has {} {what} deltas for {n} vertices",
                                    d.len()
                                ),
                            ));
                        }
                        morph.extend(vec4s(d, 0.0));
                    }
                }
                for (what, bytes) in [
                    ("vertex data", verts.len() * 16),
                    ("influences", infl.len() * 4),
                    ("morph deltas", morph.len() * 16),
                ] {
                    if bytes as u64 > max_binding {
                        return Err(RenderError::input(
                            &here,
                            format!("{what} take {bytes} bytes, the adapter binds at most {max_binding}"),
                        ));
                    }
                }
                if n > 65_535 * 64 {
                    return Err(RenderError::input(
                        &here,
                        format!("{n} vertices, at most {} supported", 65_535 * 64),
                    ));
                }
                let texture = textures.view_for(material.image_index);
                if texture.is_some() {
                    flags |= FLAG_TEXTURED;
                }
                let base_color = match materials {
                    Some(_) => material.base_color_factor,
                    None => [0.7, 0.7, 0.7, 1.0],
                };
                let params = DrawParams {
                    node: Mat4::IDENTITY.to_cols_array(),
                    base_color,
                    vertex_count: n as u32,
                    per_vertex,
                    target_count,
                    flags,
                    palette_offset,
                    palette_len,
                    weight_offset,
                    _pad: 0,
                };
                let params_buffer = buffer_init(
                    gpu,
                    "draw params",
                    bytemuck::bytes_of(&params),
                    wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                );
                let ro = wgpu::BufferUsages::STORAGE;
                let verts_buf = buffer_init(gpu, "vertices", bytemuck::cast_slice(&verts), ro);
                let infl_buf = buffer_init(gpu, "influences", bytemuck::cast_slice(&infl), ro);
                let morph_buf = buffer_init(gpu, "morph deltas", bytemuck::cast_slice(&morph), ro);
                let view = texture.unwrap_or(&textures.white);
                let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("draw"),
                    layout: &p.draw_layout,
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: params_buffer.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: verts_buf.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: infl_buf.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 3,
                            resource: morph_buf.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 4,
                            resource: wgpu::BindingResource::TextureView(view),
                        },
                        wgpu::BindGroupEntry {
                            binding: 5,
                            resource: wgpu::BindingResource::Sampler(&p.sampler),
                        },
                    ],
                });
                let output = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("deformed"),
                    size: (2 * n * 16) as u64,
                    usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                });
                let output_bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("deformed"),
                    layout: &p.output_layout,
                    entries: &[wgpu::BindGroupEntry {
                        binding: 0,
                        resource: output.as_entire_binding(),
                    }],
                });
                let (index_buffer, index_count) = match tris {
                    Some(t) if !t.is_empty() => (
                        Some(
                            gpu.device
                                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                                    label: Some("indices"),
                                    contents: bytemuck::cast_slice(&t),
                                    usage: wgpu::BufferUsages::INDEX,
                                }),
                        ),
                        t.len() as u32,
                    ),
                    _ => (None, 0),
                };
                draws.push(Draw {
                    instance: i,
                    primitive: pi,
                    vertex_count: n as u32,
                    index_count,
                    index_buffer,
                    params,
                    params_buffer,
                    bind_group,
                    output,
                    output_bind_group,
                    source_normals,
                });
            }
        }
        Ok(GpuModel {
            draws,
            globals,
            globals_bind_group,
            palette,
            weights,
            palette_total,
            weight_count,
            joint_count: model.skeleton.joint_count(),
            warnings,
        })
    }

    /// Number of vertices over all uploaded primitives.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.draws.iter().map(|d| d.vertex_count as usize).sum()
    }

    /// Uploads a pose: `pose.palettes`, `pose.weights` and the instances' node matrices
    /// (`pose.model`). Call after `Model::evaluate_clip` / `finish_pose`.
    pub fn update(
        &mut self,
        gpu: &Gpu,
        model: &Model,
        pose: &PoseBuffers,
    ) -> Result<(), RenderError> {
        let bad = |r: String| RenderError::input("pose", r);
        if pose.model.len() != self.joint_count {
            return Err(bad(format!(
                "{} model matrices for {} joints",
                pose.model.len(),
                self.joint_count
            )));
        }
        if pose.weights.len() != self.weight_count {
            return Err(bad(format!(
                "{} morph weights, the model has {}",
                pose.weights.len(),
                self.weight_count
            )));
        }
        let mut mats: Vec<[f32; 16]> = Vec::with_capacity(self.palette_total);
        for (s, pal) in pose.palettes.iter().enumerate() {
            let expect = model.skins.get(s).map_or(0, |sk| sk.joints.len());
            if pal.len() != expect {
                return Err(bad(format!(
                    "palette {s} has {} matrices, skin has {expect} joints",
                    pal.len()
                )));
            }
            mats.extend(pal.iter().map(|m| m.to_cols_array()));
        }
        if mats.len() != self.palette_total {
            return Err(bad(format!(
                "{} palette matrices for {} skin joints",
                mats.len(),
                self.palette_total
            )));
        }
        if !mats.is_empty() {
            gpu.queue
                .write_buffer(&self.palette, 0, bytemuck::cast_slice(&mats));
        }
        if !pose.weights.is_empty() {
            gpu.queue
                .write_buffer(&self.weights, 0, bytemuck::cast_slice(&pose.weights));
        }
        for d in &mut self.draws {
            let joint = model
                .instances
                .get(d.instance)
                .map(|i| i.joint as usize)
                .unwrap_or(0);
            d.params.node = pose.model[joint].to_cols_array();
            gpu.queue
                .write_buffer(&d.params_buffer, 0, bytemuck::bytes_of(&d.params));
        }
        Ok(())
    }

    /// Runs the compute shader over every primitive with the current pose and reads back
    /// positions and normals (the same kernel as the vertex shader).
    pub fn read_deformed(&self, gpu: &Gpu) -> Result<Vec<DeformedPrimitive>, RenderError> {
        let staging: Vec<wgpu::Buffer> =
            gpu.checked("running the deform compute shader", || {
                let mut encoder = gpu.device.create_command_encoder(&Default::default());
                let staging: Vec<wgpu::Buffer> = self
                    .draws
                    .iter()
                    .map(|d| {
                        gpu.device.create_buffer(&wgpu::BufferDescriptor {
                            label: Some("deformed read-back"),
                            size: d.output.size(),
                            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                            mapped_at_creation: false,
                        })
                    })
                    .collect();
                {
                    let mut pass = encoder.begin_compute_pass(&Default::default());
                    pass.set_pipeline(&gpu.pipelines.deform);
                    pass.set_bind_group(0, &self.globals_bind_group, &[]);
                    for d in &self.draws {
                        pass.set_bind_group(1, &d.bind_group, &[]);
                        pass.set_bind_group(2, &d.output_bind_group, &[]);
                        pass.dispatch_workgroups(d.vertex_count.div_ceil(64), 1, 1);
                    }
                }
                for (d, s) in self.draws.iter().zip(&staging) {
                    encoder.copy_buffer_to_buffer(&d.output, 0, s, 0, d.output.size());
                }
                gpu.queue.submit([encoder.finish()]);
                Ok(staging)
            })?;
        let mut out = Vec::with_capacity(self.draws.len());
        for (d, s) in self.draws.iter().zip(&staging) {
            let data = map_read(gpu, s, "reading deformed vertices")?;
            let v: &[[f32; 4]] = bytemuck::cast_slice(&data);
            let n = d.vertex_count as usize;
            out.push(DeformedPrimitive {
                instance: d.instance,
                primitive: d.primitive,
                positions: v[..n].iter().map(|p| Vec3::new(p[0], p[1], p[2])).collect(),
                normals: v[n..2 * n]
                    .iter()
                    .map(|p| Vec3::new(p[0], p[1], p[2]))
                    .collect(),
                source_normals: d.source_normals,
            });
        }
        Ok(out)
    }
}

/// Maps a MAP_READ buffer and copies its bytes out.
pub(crate) fn map_read(
    gpu: &Gpu,
    buffer: &wgpu::Buffer,
    during: &str,
) -> Result<Vec<u8>, RenderError> {
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.map_async(wgpu::MapMode::Read, .., move |r| {
        let _ = tx.send(r);
    });
    gpu.wait(during)?;
    rx.recv()
        .map_err(|e| RenderError::Gpu {
            during: during.into(),
            reason: e.to_string(),
        })?
        .map_err(|e| RenderError::Gpu {
            during: during.into(),
            reason: e.to_string(),
        })?;
    let data = buffer
        .slice(..)
        .get_mapped_range()
        .map_err(|e| RenderError::Gpu {
            during: during.into(),
            reason: e.to_string(),
        })?
        .to_vec();
    buffer.unmap();
    Ok(data)
}

/// Base colour textures, decoded once per image.
struct Textures {
    white: wgpu::TextureView,
    views: Vec<Option<wgpu::TextureView>>,
}

impl Textures {
    fn new(gpu: &Gpu, materials: Option<&Materials>, warnings: &mut Vec<String>) -> Textures {
        let white = upload_rgba(gpu, 1, 1, &[255; 4]);
        let mut views: Vec<Option<wgpu::TextureView>> = Vec::new();
        let max = gpu.device.limits().max_texture_dimension_2d;
        for prims in materials.map(|m| m.primitives.as_slice()).unwrap_or(&[]) {
            for m in prims {
                let (Some(ii), Some(img)) = (m.image_index, &m.base_color_image) else {
                    continue;
                };
                if views.len() <= ii {
                    views.resize_with(ii + 1, || None);
                }
                if views[ii].is_some() {
                    continue;
                }
                let decoded = image::ImageReader::new(std::io::Cursor::new(&img.bytes))
                    .with_guessed_format()
                    .map_err(image::ImageError::IoError)
                    .and_then(|mut r| {
                        r.limits(crate::impostor::decode_limits());
                        r.decode()
                    });
                match decoded {
                    Ok(decoded) => {
                        let decoded = if decoded.width().max(decoded.height()) > max {
                            warnings.push(format!("image {ii}: larger than {max} px, scaled down"));
                            decoded.thumbnail(max, max)
                        } else {
                            decoded
                        };
                        let rgba = decoded.to_rgba8();
                        views[ii] =
                            Some(upload_rgba(gpu, rgba.width(), rgba.height(), rgba.as_raw()));
                    }
                    Err(e) => warnings.push(format!(
                        "image {ii} ({}): cannot decode ({e}); base colour factor used",
                        if img.mime_type.is_empty() {
                            "unknown type"
                        } else {
                            &img.mime_type
                        }
                    )),
                }
            }
        }
        Textures { white, views }
    }

    fn view_for(&self, image: Option<usize>) -> Option<&wgpu::TextureView> {
        image
            .and_then(|i| self.views.get(i))
            .and_then(Option::as_ref)
    }
}

fn upload_rgba(gpu: &Gpu, width: u32, height: u32, rgba: &[u8]) -> wgpu::TextureView {
    let size = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: 1,
    };
    let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("base colour"),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba8UnormSrgb,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    gpu.queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture: &texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        rgba,
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(4 * width),
            rows_per_image: Some(height),
        },
        size,
    );
    texture.create_view(&Default::default())
}

use bytemuck::Zeroable;
