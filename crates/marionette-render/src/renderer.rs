//! Offscreen rendering: multisampled colour + depth targets, read back as RGBA8.

use crate::camera::Camera;
use crate::error::RenderError;
use crate::gpu::{Gpu, COLOR_FORMAT, DEPTH_FORMAT, SAMPLE_COUNT};
use crate::overlay::Overlay;
use crate::scene::{map_read, Globals, GpuModel};
use wgpu::util::DeviceExt;

/// A rendered picture: `width × height` pixels, RGBA8 (sRGB), rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width × height × 4` bytes, RGBA8 (sRGB), rows top to bottom.
    pub rgba: Vec<u8>,
}

impl Frame {
    /// The pixel at column `x`, row `y`.
    #[must_use]
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }
}

/// How a frame is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// The orbit camera the frame is seen from.
    pub camera: Camera,
    /// Clear colour, linear RGBA.
    pub background: [f64; 4],
    /// Ambient share of the lighting in [0, 1].
    pub ambient: f32,
}

impl View {
    /// The default look: dark blue-grey background, 30 % ambient.
    #[must_use]
    pub fn new(camera: Camera) -> View {
        View {
            camera,
            background: [0.02, 0.025, 0.035, 1.0],
            ambient: 0.3,
        }
    }
}

/// Render targets of one size. Reuse it for every frame of that size.
pub struct Renderer {
    width: u32,
    height: u32,
    color: wgpu::TextureView,
    resolve: wgpu::Texture,
    resolve_view: wgpu::TextureView,
    depth: wgpu::TextureView,
    readback: wgpu::Buffer,
    padded_row: u32,
}

impl Renderer {
    /// Targets of `width × height` pixels (each 1 ..= the adapter's maximum texture size).
    pub fn new(gpu: &Gpu, width: u32, height: u32) -> Result<Renderer, RenderError> {
        let max = gpu.device.limits().max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(RenderError::input(
                "render size",
                format!("{width}x{height} is outside 1x1 ..= {max}x{max}"),
            ));
        }
        gpu.checked("creating render targets", || {
            let size = wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            };
            let target = |label, format, samples, usage| {
                gpu.device.create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size,
                    mip_level_count: 1,
                    sample_count: samples,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
            };
            let u = wgpu::TextureUsages::RENDER_ATTACHMENT;
            let color =
                target("colour", COLOR_FORMAT, SAMPLE_COUNT, u).create_view(&Default::default());
            let resolve = target(
                "resolved",
                COLOR_FORMAT,
                1,
                u | wgpu::TextureUsages::COPY_SRC,
            );
            let resolve_view = resolve.create_view(&Default::default());
            let depth =
                target("depth", DEPTH_FORMAT, SAMPLE_COUNT, u).create_view(&Default::default());
            let padded_row = (width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
                * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
            let readback = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("frame read-back"),
                size: (padded_row * height) as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            Ok(Renderer {
                width,
                height,
                color,
                resolve,
                resolve_view,
                depth,
                readback,
                padded_row,
            })
        })
    }

    /// Frame size in pixels.
    #[must_use]
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Draws `model` in its current pose (see [`GpuModel::update`]) and the overlay.
    pub fn render(
        &self,
        gpu: &Gpu,
        model: &GpuModel,
        view: &View,
        overlay: Option<&Overlay>,
    ) -> Result<Frame, RenderError> {
        gpu.checked("rendering a frame", || {
            self.encode(gpu, model, view, overlay)
        })?;
        let data = map_read(gpu, &self.readback, "reading a frame back")?;
        let row = (self.width * 4) as usize;
        let mut rgba = Vec::with_capacity(row * self.height as usize);
        for y in 0..self.height as usize {
            let start = y * self.padded_row as usize;
            rgba.extend_from_slice(&data[start..start + row]);
        }
        Ok(Frame {
            width: self.width,
            height: self.height,
            rgba,
        })
    }

    fn encode(
        &self,
        gpu: &Gpu,
        model: &GpuModel,
        view: &View,
        overlay: Option<&Overlay>,
    ) -> Result<(), RenderError> {
        let aspect = self.width as f32 / self.height as f32;
        let light = view.camera.light_direction();
        let globals = Globals {
            view_proj: view.camera.view_proj(aspect).to_cols_array(),
            light: [light.x, light.y, light.z, view.ambient.clamp(0.0, 1.0)],
        };
        gpu.queue
            .write_buffer(&model.globals, 0, bytemuck::bytes_of(&globals));
        let p = &gpu.pipelines;
        let buf = |v: &[crate::gpu::OverlayVertex]| {
            (!v.is_empty()).then(|| {
                (
                    gpu.device
                        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                            label: Some("overlay"),
                            contents: bytemuck::cast_slice(v),
                            usage: wgpu::BufferUsages::VERTEX,
                        }),
                    v.len() as u32,
                )
            })
        };
        let (grid, bones, dots) = match overlay {
            Some(o) => (
                buf(&o.lines),
                buf(&o.lines_on_top),
                buf(&o.triangles_on_top),
            ),
            None => (None, None, None),
        };
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        {
            let [r, g, b, a] = view.background;
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("frame"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &self.color,
                    depth_slice: None,
                    resolve_target: Some(&self.resolve_view),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a }),
                        store: wgpu::StoreOp::Discard,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                ..Default::default()
            });
            pass.set_bind_group(0, &model.globals_bind_group, &[]);
            if let Some((b, n)) = &grid {
                pass.set_pipeline(&p.lines_depth);
                pass.set_vertex_buffer(0, b.slice(..));
                pass.draw(0..*n, 0..1);
            }
            pass.set_pipeline(&p.mesh);
            for d in &model.draws {
                let Some(indices) = &d.index_buffer else {
                    continue;
                };
                pass.set_bind_group(1, &d.bind_group, &[]);
                pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..d.index_count, 0, 0..1);
            }
            for (pipeline, data) in [(&p.lines_top, &bones), (&p.tris_top, &dots)] {
                if let Some((b, n)) = data {
                    pass.set_pipeline(pipeline);
                    pass.set_vertex_buffer(0, b.slice(..));
                    pass.draw(0..*n, 0..1);
                }
            }
        }
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.resolve,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.padded_row),
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d {
                width: self.width,
                height: self.height,
                depth_or_array_layers: 1,
            },
        );
        gpu.queue.submit([encoder.finish()]);
        Ok(())
    }
}
