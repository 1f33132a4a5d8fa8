//! The GPU context: instance, adapter, device, queue and the compiled pipelines.

use crate::error::RenderError;
use std::sync::{Arc, Mutex};

/// Colour target format of rendered frames (sRGB: shaders work in linear colour).
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// Depth buffer format.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Multisample count of the render targets.
pub const SAMPLE_COUNT: u32 = 4;

const DEFORM_WGSL: &str = include_str!("shaders/deform.wgsl");
const DRAW_WGSL: &str = include_str!("shaders/draw.wgsl");
const COMPUTE_WGSL: &str = include_str!("shaders/compute.wgsl");

/// Vertex layout of overlay geometry: position (x, y, z) then linear RGBA.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct OverlayVertex {
    /// Model-space position (x, y, z).
    pub position: [f32; 3],
    /// Linear RGBA, each in [0, 1].
    pub color: [f32; 4],
}

pub(crate) struct Pipelines {
    pub globals_layout: wgpu::BindGroupLayout,
    pub draw_layout: wgpu::BindGroupLayout,
    pub output_layout: wgpu::BindGroupLayout,
    pub mesh: wgpu::RenderPipeline,
    /// Overlay lines with depth test (grid).
    pub lines_depth: wgpu::RenderPipeline,
    /// Overlay lines and triangles drawn on top (skeleton).
    pub lines_top: wgpu::RenderPipeline,
    pub tris_top: wgpu::RenderPipeline,
    pub deform: wgpu::ComputePipeline,
    pub sampler: wgpu::Sampler,
}

/// A device ready to skin, morph and render.
///
/// The adapter is chosen automatically; `WGPU_BACKEND` (e.g. `vulkan`, `gl`) restricts the
/// backends, `WGPU_ADAPTER_NAME` picks an adapter by name and `WGPU_POWER_PREF` its class.
pub struct Gpu {
    /// The wgpu device (for creating buffers, textures and pipelines).
    pub device: wgpu::Device,
    /// The device's queue (for submitting work and uploads).
    pub queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    pub(crate) pipelines: Pipelines,
    errors: Arc<Mutex<Vec<String>>>,
}

impl Gpu {
    /// Opens the default adapter (see the type docs for the environment variables).
    pub fn new() -> Result<Gpu, RenderError> {
        pollster::block_on(Self::new_async())
    }

    async fn new_async() -> Result<Gpu, RenderError> {
        let desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        let backends = format!("{:?}", desc.backends);
        let instance = wgpu::Instance::new(desc);
        let adapter = match std::env::var("WGPU_ADAPTER_NAME") {
            Ok(name) => {
                let name = name.to_lowercase();
                instance
                    .enumerate_adapters(wgpu::Backends::all())
                    .await
                    .into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&name))
                    .ok_or_else(|| RenderError::NoAdapter {
                        backends: backends.clone(),
                        reason: format!("no adapter name contains WGPU_ADAPTER_NAME='{name}'"),
                    })?
            }
            Err(_) => instance
                .request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::from_env().unwrap_or_default(),
                    ..Default::default()
                })
                .await
                .map_err(|e| RenderError::NoAdapter {
                    backends: backends.clone(),
                    reason: e.to_string(),
                })?,
        };
        let info = adapter.get_info();
        let down = adapter.get_downlevel_capabilities();
        let adapter_name = format!("{} ({:?})", info.name, info.backend);
        if !down.flags.contains(wgpu::DownlevelFlags::VERTEX_STORAGE)
            || !down.flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
        {
            return Err(RenderError::Unsupported {
                adapter: adapter_name,
                reason: "needs storage buffers in vertex shaders and compute shaders \
                         (try WGPU_BACKEND=vulkan with mesa-vulkan-drivers)"
                    .into(),
            });
        }
        let limits = adapter.limits();
        if limits.max_storage_buffers_per_shader_stage < 6 {
            return Err(RenderError::Unsupported {
                adapter: adapter_name,
                reason: format!(
                    "{} storage buffers per shader stage, 6 needed",
                    limits.max_storage_buffers_per_shader_stage
                ),
            });
        }
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("marionette-render"),
                required_limits: limits,
                ..Default::default()
            })
            .await
            .map_err(|e| RenderError::Device {
                adapter: adapter_name.clone(),
                reason: e.to_string(),
            })?;
        let errors: Arc<Mutex<Vec<String>>> = Arc::default();
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipelines = Pipelines::new(&device);
        if let Some(e) = scope.pop().await {
            return Err(RenderError::Gpu {
                during: "compiling shaders".into(),
                reason: e.to_string(),
            });
        }
        Ok(Gpu {
            device,
            queue,
            info,
            pipelines,
            errors,
        })
    }

    /// The adapter in use.
    #[must_use]
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// One line naming the adapter, driver and backend (for logs and benchmark reports).
    #[must_use]
    pub fn describe(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({:?}, {:?}, driver {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
    }

    /// Runs `f` inside a validation error scope; a GPU error becomes [`RenderError::Gpu`].
    pub(crate) fn checked<T>(
        &self,
        during: &str,
        f: impl FnOnce() -> Result<T, RenderError>,
    ) -> Result<T, RenderError> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = f();
        let validation = pollster::block_on(scope.pop());
        let memory = pollster::block_on(oom.pop());
        if let Some(e) = validation.or(memory) {
            return Err(RenderError::Gpu {
                during: during.into(),
                reason: e.to_string(),
            });
        }
        if let Some(e) = self.errors.lock().ok().and_then(|mut v| v.pop()) {
            return Err(RenderError::Gpu {
                during: during.into(),
                reason: e,
            });
        }
        out
    }

    /// Waits until the GPU has finished all submitted work.
    pub(crate) fn wait(&self, during: &str) -> Result<(), RenderError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| RenderError::Gpu {
                during: during.into(),
                reason: e.to_string(),
            })
    }
}

fn storage(
    binding: u32,
    visibility: wgpu::ShaderStages,
    read_only: bool,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn uniform(binding: u32, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

impl Pipelines {
    fn new(device: &wgpu::Device) -> Pipelines {
        use wgpu::ShaderStages as S;
        let vc = S::VERTEX | S::COMPUTE;
        let globals_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals"),
            entries: &[
                uniform(0, vc | S::FRAGMENT),
                storage(1, vc, true),
                storage(2, vc, true),
            ],
        });
        let draw_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("draw"),
            entries: &[
                uniform(0, vc | S::FRAGMENT),
                storage(1, vc, true),
                storage(2, vc, true),
                storage(3, vc, true),
                wgpu::BindGroupLayoutEntry {
                    binding: 4,
                    visibility: S::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 5,
                    visibility: S::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let output_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("deform output"),
            entries: &[storage(0, S::COMPUTE, false)],
        });
        let draw_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("draw.wgsl"),
            source: wgpu::ShaderSource::Wgsl(format!("{DEFORM_WGSL}\n{DRAW_WGSL}").into()),
        });
        let compute_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("compute.wgsl"),
            source: wgpu::ShaderSource::Wgsl(format!("{DEFORM_WGSL}\n{COMPUTE_WGSL}").into()),
        });
        let mesh_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("mesh"),
            bind_group_layouts: &[Some(&globals_layout), Some(&draw_layout)],
            immediate_size: 0,
        });
        let overlay_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("overlay"),
            bind_group_layouts: &[Some(&globals_layout)],
            immediate_size: 0,
        });
        let compute_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("deform"),
            bind_group_layouts: &[
                Some(&globals_layout),
                Some(&draw_layout),
                Some(&output_layout),
            ],
            immediate_size: 0,
        });
        let color_targets = [Some(wgpu::ColorTargetState {
            format: COLOR_FORMAT,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        })];
        let multisample = wgpu::MultisampleState {
            count: SAMPLE_COUNT,
            ..Default::default()
        };
        let depth = |write: bool, compare: wgpu::CompareFunction| {
            Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(write),
                depth_compare: Some(compare),
                stencil: Default::default(),
                bias: Default::default(),
            })
        };
        let mesh = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("mesh"),
            layout: Some(&mesh_layout),
            vertex: wgpu::VertexState {
                module: &draw_module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: depth(true, wgpu::CompareFunction::Less),
            multisample,
            fragment: Some(wgpu::FragmentState {
                module: &draw_module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &color_targets,
            }),
            multiview_mask: None,
            cache: None,
        });
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4];
        let overlay_buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<OverlayVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attributes,
        })];
        let overlay = |label: &str, topology, depth_state| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&overlay_layout),
                vertex: wgpu::VertexState {
                    module: &draw_module,
                    entry_point: Some("vs_overlay"),
                    compilation_options: Default::default(),
                    buffers: &overlay_buffers,
                },
                primitive: wgpu::PrimitiveState {
                    topology,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: depth_state,
                multisample,
                fragment: Some(wgpu::FragmentState {
                    module: &draw_module,
                    entry_point: Some("fs_overlay"),
                    compilation_options: Default::default(),
                    targets: &color_targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let lines_depth = overlay(
            "grid",
            wgpu::PrimitiveTopology::LineList,
            depth(false, wgpu::CompareFunction::Less),
        );
        let lines_top = overlay(
            "bones",
            wgpu::PrimitiveTopology::LineList,
            depth(false, wgpu::CompareFunction::Always),
        );
        let tris_top = overlay(
            "joints",
            wgpu::PrimitiveTopology::TriangleList,
            depth(false, wgpu::CompareFunction::Always),
        );
        let deform = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("deform"),
            layout: Some(&compute_layout),
            module: &compute_module,
            entry_point: Some("cs_deform"),
            compilation_options: Default::default(),
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("base colour"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        Pipelines {
            globals_layout,
            draw_layout,
            output_layout,
            mesh,
            lines_depth,
            lines_top,
            tris_top,
            deform,
            sampler,
        }
    }
}
