//! Rendering: a [`Scene`] drawn into any `wgpu::TextureView` (the window's surface or an
//! offscreen texture, one path for both), an offscreen target that reads back to RGBA
//! and PNG; [`crate::cpu`] draws the same scene with tiny-skia. Knows the scene and the
//! glyph atlas only: no landmarks, layout or geodesy.
//!
//! Three kinds of pipeline: the background (one full-screen triangle computing sky and
//! ground per pixel from the view), the simulated world's models (instanced meshes with a
//! reversed depth buffer) and instanced quads (boxes, glyphs, lines). Shaders live in
//! `shaders/` and are validated by naga in `tests/shaders.rs`.

use crate::scene::{BackgroundKind, LateLatch, Mesh, MeshVertex, ModelInstance, Quad, Scene};
use crate::text::{ATLAS_SIZE, Text};
use glam::Mat3;

/// The depth buffer's format (the world's models; everything else ignores it).
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The offscreen colour format. Blending happens on sRGB-encoded values, as in tiny-skia
/// and most UI toolkits, so the GPU and CPU paths agree.
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// What can go wrong getting a GPU or a frame off it.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No adapter at all (no driver, not even a software rasterizer).
    #[error(
        "no GPU adapter: {0} (install Mesa's software rasterizer, e.g. Debian's mesa-vulkan-drivers)"
    )]
    NoAdapter(#[from] wgpu::RequestAdapterError),
    /// The adapter refused a device.
    #[error("GPU device request failed: {0}")]
    NoDevice(#[from] wgpu::RequestDeviceError),
    /// Reading the frame back failed.
    #[error("reading the frame back from the GPU failed: {0}")]
    Readback(String),
    /// Writing the PNG failed.
    #[error(transparent)]
    Png(#[from] sightline_core::image::ImageError),
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Globals {
    viewport_focal_dip: [f32; 4],
    ned_from_camera: [[f32; 4]; 3],
    /// The camera image's width and height, pixels (zw unused).
    image_size: [f32; 4],
    /// Columns of the late latch's `late_from_built` (identity without one).
    late_from_built: [[f32; 4]; 3],
}

/// A plain 2D texture: one mip level, one sample.
fn texture_2d(
    device: &wgpu::Device,
    label: &str,
    width: u32,
    height: u32,
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

/// Replace all of a 2D texture's texels (tightly packed rows).
fn write_texture(
    queue: &wgpu::Queue,
    texture: &wgpu::Texture,
    texels: &[u8],
    width: u32,
    height: u32,
    bytes_per_texel: u32,
) {
    queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        texels,
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(width * bytes_per_texel),
            rows_per_image: None,
        },
        wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
    );
}

/// A fragment-stage 2D texture read texel by texel (no sampler).
fn texture_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: false },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    }
}

/// The GPU renderer: pipelines, the glyph atlas texture and the instance buffer.
pub struct Renderer {
    background: wgpu::RenderPipeline,
    camera_pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    atlas_view: wgpu::TextureView,
    camera: (u32, u32, wgpu::Texture),
    /// By [`QuadKind`]: boxes, glyphs, lines.
    quads: [wgpu::RenderPipeline; 3],
    globals: wgpu::Buffer,
    atlas: wgpu::Texture,
    bind_group: wgpu::BindGroup,
    instances: wgpu::Buffer,
    instance_capacity: u64,
    atlas_generation: u64,
    world: wgpu::RenderPipeline,
    meshes: Option<MeshBuffers>,
    model_instances: wgpu::Buffer,
    model_capacity: u64,
    depth: Option<(u32, u32, wgpu::TextureView)>,
}

/// The model library on the GPU: one vertex and one index buffer for all meshes.
struct MeshBuffers {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    /// Per mesh: first index, index count, base vertex.
    ranges: Vec<(u32, u32, i32)>,
}

/// The WGSL sources, by file name, as built into the binary.
pub const SHADERS: [(&str, &str); 3] = [
    ("background.wgsl", include_str!("../../../shaders/background.wgsl")),
    ("quads.wgsl", include_str!("../../../shaders/quads.wgsl")),
    ("world.wgsl", include_str!("../../../shaders/world.wgsl")),
];

/// One render pipeline of ours: its module's fragment entry, its vertex buffers, its
/// topology, its blending, and whether it tests and writes depth.
struct PipelineSpec<'a> {
    label: &'a str,
    module: &'a wgpu::ShaderModule,
    fragment_entry: &'a str,
    buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
    topology: wgpu::PrimitiveTopology,
    blend: Option<wgpu::BlendState>,
    depth_test: bool,
}

/// The pipeline `s` asks for, into targets of `format`.
fn create_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    format: wgpu::TextureFormat,
    s: &PipelineSpec<'_>,
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(s.label),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: s.module,
            entry_point: Some("vs_main"),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            buffers: s.buffers,
        },
        primitive: wgpu::PrimitiveState { topology: s.topology, ..wgpu::PrimitiveState::default() },
        // One pass holds everything, so every pipeline declares the depth buffer;
        // only the world's models test and write it.
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(s.depth_test),
            depth_compare: Some(if s.depth_test {
                wgpu::CompareFunction::Greater
            } else {
                wgpu::CompareFunction::Always
            }),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        }),
        // No MSAA: edges are anti-aliased analytically in the shader, so frames are
        // deterministic and match the CPU reference.
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: s.module,
            entry_point: Some(s.fragment_entry),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend: s.blend,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The bind group layout every pipeline shares: the globals, the glyph atlas and the
/// camera picture.
fn globals_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("sightline globals"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
            // The glyph atlas and the camera picture, both read with textureLoad.
            texture_entry(1),
            texture_entry(2),
        ],
    })
}

impl Renderer {
    /// Pipelines for targets of `format`.
    #[must_use]
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let module = |name: &str, source: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(name),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            })
        };
        let background_module = module(SHADERS[0].0, SHADERS[0].1);
        let quads_module = module(SHADERS[1].0, SHADERS[1].1);
        let world_module = module(SHADERS[2].0, SHADERS[2].1);
        let layout = globals_layout(device);
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("sightline"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let premultiplied = wgpu::BlendState {
            color: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                operation: wgpu::BlendOperation::Add,
            },
            alpha: wgpu::BlendComponent::OVER,
        };
        let pipeline = |label: &str,
                        module: &wgpu::ShaderModule,
                        fragment_entry: &str,
                        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                        topology: wgpu::PrimitiveTopology,
                        blend: Option<wgpu::BlendState>,
                        depth_test: bool| {
            let spec = PipelineSpec {
                label,
                module,
                fragment_entry,
                buffers,
                topology,
                blend,
                depth_test,
            };
            create_pipeline(device, &pipeline_layout, format, &spec)
        };
        let background = pipeline(
            "sightline background",
            &background_module,
            "fs_main",
            &[],
            wgpu::PrimitiveTopology::TriangleList,
            None,
            false,
        );
        let camera_pipeline = pipeline(
            "sightline camera image",
            &background_module,
            "fs_camera",
            &[],
            wgpu::PrimitiveTopology::TriangleList,
            None,
            false,
        );
        let mesh_attributes = wgpu::vertex_attr_array![
            0 => Float32x3, 1 => Float32x3, 2 => Float32x4
        ];
        let model_attributes = wgpu::vertex_attr_array![
            3 => Float32x3, 4 => Float32x3, 5 => Float32x3, 6 => Float32x3
        ];
        let world = pipeline(
            "sightline world",
            &world_module,
            "fs_main",
            &[
                Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<MeshVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &mesh_attributes,
                }),
                Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<ModelInstance>() as u64,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &model_attributes,
                }),
            ],
            wgpu::PrimitiveTopology::TriangleList,
            Some(premultiplied),
            true,
        );
        let quad_attributes = wgpu::vertex_attr_array![
            0 => Float32x2, 1 => Float32x2, 2 => Float32x2, 3 => Float32, 4 => Float32,
            5 => Float32x4, 6 => Float32x4, 7 => Uint32, 8 => Float32x2, 9 => Uint32
        ];
        let quad_buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Quad>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &quad_attributes,
        })];
        let quads = ["fs_box", "fs_glyph", "fs_line"].map(|entry| {
            pipeline(
                entry,
                &quads_module,
                entry,
                &quad_buffers,
                wgpu::PrimitiveTopology::TriangleStrip,
                Some(premultiplied),
                false,
            )
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sightline globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let atlas = texture_2d(
            device,
            "sightline glyph atlas",
            ATLAS_SIZE,
            ATLAS_SIZE,
            wgpu::TextureFormat::R8Unorm,
            wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        );
        let atlas_view = atlas.create_view(&wgpu::TextureViewDescriptor::default());
        let camera = Self::camera_texture(device, 1, 1);
        let bind_group = Self::bind_group(device, &layout, &globals, &atlas_view, &camera);
        let instance_capacity = 1024;
        let instances = Self::instance_buffer::<Quad>(device, "sightline quads", instance_capacity);
        let model_capacity = 64;
        let model_instances =
            Self::instance_buffer::<ModelInstance>(device, "sightline models", model_capacity);
        Self {
            camera_pipeline,
            layout,
            atlas_view,
            camera: (1, 1, camera),
            world,
            meshes: None,
            model_instances,
            model_capacity,
            depth: None,
            background,
            quads,
            globals,
            atlas,
            bind_group,
            instances,
            instance_capacity,
            atlas_generation: 0,
        }
    }

    /// A vertex buffer for `capacity` instances of `T`.
    fn instance_buffer<T>(device: &wgpu::Device, label: &str, capacity: u64) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: capacity * std::mem::size_of::<T>() as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    fn camera_texture(device: &wgpu::Device, width: u32, height: u32) -> wgpu::Texture {
        texture_2d(
            device,
            "sightline camera image",
            width,
            height,
            OFFSCREEN_FORMAT,
            wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        )
    }

    fn bind_group(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        globals: &wgpu::Buffer,
        atlas: &wgpu::TextureView,
        camera: &wgpu::Texture,
    ) -> wgpu::BindGroup {
        let camera_view = camera.create_view(&wgpu::TextureViewDescriptor::default());
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sightline globals"),
            layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(atlas),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&camera_view),
                },
            ],
        })
    }

    /// The handheld camera's newest picture (tightly packed RGBA8, sRGB-encoded), drawn
    /// behind scenes whose background is [`BackgroundKind::Camera`].
    pub fn set_camera_image(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        width: u32,
        height: u32,
        rgba: &[u8],
    ) {
        let expected = (width as usize).checked_mul(height as usize).and_then(|n| n.checked_mul(4));
        let max = device.limits().max_texture_dimension_2d;
        if width == 0 || height == 0 || expected != Some(rgba.len()) || width > max || height > max
        {
            // (A picture larger than the GPU's textures is not shown: wgpu would panic.)
            return;
        }
        if (self.camera.0, self.camera.1) != (width, height) {
            let texture = Self::camera_texture(device, width, height);
            self.bind_group =
                Self::bind_group(device, &self.layout, &self.globals, &self.atlas_view, &texture);
            self.camera = (width, height, texture);
        }
        write_texture(queue, &self.camera.2, rgba, width, height, 4);
    }

    /// Upload the models that scenes' [`ModelInstance`]s refer to (once; again to
    /// replace them).
    pub fn set_models(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, meshes: &[Mesh]) {
        let (mut vertices, mut indices, mut ranges) = (Vec::new(), Vec::new(), Vec::new());
        for m in meshes {
            ranges.push((indices.len() as u32, m.indices.len() as u32, vertices.len() as i32));
            vertices.extend_from_slice(&m.vertices);
            indices.extend_from_slice(&m.indices);
        }
        if indices.is_empty() {
            self.meshes = None;
            return;
        }
        let buffer = |label: &str, bytes: &[u8], usage: wgpu::BufferUsages| {
            let b = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (bytes.len() as u64).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT),
                usage: usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let mut padded = bytes.to_vec();
            padded.resize(b.size() as usize, 0);
            queue.write_buffer(&b, 0, &padded);
            b
        };
        self.meshes = Some(MeshBuffers {
            vertices: buffer(
                "sightline model vertices",
                bytemuck::cast_slice(&vertices),
                wgpu::BufferUsages::VERTEX,
            ),
            indices: buffer(
                "sightline model indices",
                bytemuck::cast_slice(&indices),
                wgpu::BufferUsages::INDEX,
            ),
            ranges,
        });
    }

    fn depth_view(&mut self, device: &wgpu::Device, width: u32, height: u32) -> wgpu::TextureView {
        if !matches!(&self.depth, Some((w, h, _)) if *w == width && *h == height) {
            let texture = texture_2d(
                device,
                "sightline depth",
                width,
                height,
                DEPTH_FORMAT,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            );
            let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
            self.depth = Some((width, height, view));
        }
        self.depth.as_ref().expect("made above").2.clone()
    }

    fn write_globals(&self, queue: &wgpu::Queue, scene: &Scene, latch: Option<&LateLatch>) {
        let bg = &scene.background;
        let columns = |m: Mat3| {
            [
                m.x_axis.extend(0.0).to_array(),
                m.y_axis.extend(0.0).to_array(),
                m.z_axis.extend(0.0).to_array(),
            ]
        };
        let globals = Globals {
            viewport_focal_dip: [
                scene.width_px as f32,
                scene.height_px as f32,
                bg.focal_px,
                bg.horizon_dip_rad.sin(),
            ],
            ned_from_camera: columns(latch.map_or(bg.ned_from_camera, |l| l.ned_from_camera)),
            image_size: [self.camera.0 as f32, self.camera.1 as f32, 0.0, 0.0],
            late_from_built: columns(latch.map_or(Mat3::IDENTITY, |l| l.late_from_built)),
        };
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));
    }

    /// Late-latch a frame recorded by [`Renderer::render`] and not yet submitted: only
    /// the uniforms change (queue writes land in order, before the next submission), so
    /// the frame shows `latch`'s rotation as [`Scene::latched`] defines it.
    pub fn latch(&self, queue: &wgpu::Queue, scene: &Scene, latch: &LateLatch) {
        self.write_globals(queue, scene, Some(latch));
    }

    /// Record the drawing of `scene` into `target` (cleared first). Uploads the atlas
    /// only when its glyphs changed, and the quads every frame.
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        scene: &Scene,
        text: &Text,
    ) {
        let bg = &scene.background;
        self.write_globals(queue, scene, None);
        if self.atlas_generation != text.generation() {
            write_texture(queue, &self.atlas, text.atlas_pixels(), ATLAS_SIZE, ATLAS_SIZE, 1);
            self.atlas_generation = text.generation();
        }
        let count = scene.quads.len() as u64;
        if count > self.instance_capacity {
            self.instance_capacity = count.next_power_of_two();
            self.instances =
                Self::instance_buffer::<Quad>(device, "sightline quads", self.instance_capacity);
        }
        if count > 0 {
            queue.write_buffer(&self.instances, 0, bytemuck::cast_slice(&scene.quads));
        }
        let models = if self.meshes.is_some() { scene.models.len() as u64 } else { 0 };
        if models > self.model_capacity {
            self.model_capacity = models.next_power_of_two();
            self.model_instances = Self::instance_buffer::<ModelInstance>(
                device,
                "sightline models",
                self.model_capacity,
            );
        }
        if models > 0 {
            queue.write_buffer(&self.model_instances, 0, bytemuck::cast_slice(&scene.models));
        }
        let depth = self.depth_view(device, scene.width_px.max(1), scene.height_px.max(1));
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("sightline frame"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    // Outside the clip: its colour, by the clear alone.
                    load: wgpu::LoadOp::Clear(scene.clip.map_or(wgpu::Color::BLACK, |c| {
                        let [r, g, b, _] = c.outside.map(f64::from);
                        wgpu::Color { r, g, b, a: 1.0 }
                    })),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &depth,
                // Reversed depth: 0 is infinitely far.
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(0.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &self.bind_group, &[]);
        if let Some(c) = scene.clip {
            let (x0, y0) = (c.min[0].min(scene.width_px), c.min[1].min(scene.height_px));
            let (x1, y1) = (c.max[0].min(scene.width_px), c.max[1].min(scene.height_px));
            pass.set_scissor_rect(x0, y0, x1.saturating_sub(x0), y1.saturating_sub(y0));
        }
        match bg.kind {
            BackgroundKind::Sky => {
                pass.set_pipeline(&self.background);
                pass.draw(0..3, 0..1);
            }
            BackgroundKind::Camera => {
                pass.set_pipeline(&self.camera_pipeline);
                pass.draw(0..3, 0..1);
            }
            BackgroundKind::Black => {}
        }
        if let (Some(meshes), true) = (&self.meshes, models > 0) {
            pass.set_pipeline(&self.world);
            pass.set_vertex_buffer(0, meshes.vertices.slice(..));
            pass.set_vertex_buffer(
                1,
                self.model_instances.slice(..models * std::mem::size_of::<ModelInstance>() as u64),
            );
            pass.set_index_buffer(meshes.indices.slice(..), wgpu::IndexFormat::Uint32);
            for (k, instance) in scene.models.iter().enumerate() {
                if let Some(&(first, count, base)) = meshes.ranges.get(instance.model as usize) {
                    let k = k as u32;
                    pass.draw_indexed(first..first + count, base, k..k + 1);
                }
            }
        }
        if count > 0 {
            pass.set_vertex_buffer(
                0,
                self.instances.slice(..count * std::mem::size_of::<Quad>() as u64),
            );
            // One draw per run of quads of one kind, in painter's order.
            let mut start = 0;
            while start < scene.quads.len() {
                let kind = scene.quads[start].kind;
                let end = scene.quads[start..]
                    .iter()
                    .position(|q| q.kind != kind)
                    .map_or(scene.quads.len(), |n| start + n);
                if let Some(pipeline) = self.quads.get(kind as usize) {
                    pass.set_pipeline(pipeline);
                    pass.draw(0..4, start as u32..end as u32);
                }
                start = end;
            }
        }
    }
}

/// Something drawn over a frame into the same target (device, queue, encoder, target).
pub type Overlay<'a> =
    dyn FnMut(&wgpu::Device, &wgpu::Queue, &mut wgpu::CommandEncoder, &wgpu::TextureView) + 'a;

/// A GPU of its own with an offscreen target: headless frames for `sightline render`,
/// tests and benchmarks.
pub struct Offscreen {
    device: wgpu::Device,
    queue: wgpu::Queue,
    renderer: Renderer,
    target: Option<(u32, u32, wgpu::Texture, wgpu::Buffer)>,
    /// The adapter's name and backend, for reports.
    pub adapter: String,
    /// Whether the adapter is a software rasterizer (llvmpipe, lavapipe, WARP).
    pub software: bool,
}

/// Bytes per row of a readback, padded to wgpu's 256-byte copy alignment.
#[must_use]
pub fn padded_bytes_per_row(width_px: u32) -> u32 {
    let unpadded = width_px * 4;
    unpadded.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

impl Offscreen {
    /// Take an adapter (any: a real GPU or Mesa's software rasterizer; `WGPU_BACKEND` and
    /// `WGPU_ADAPTER_NAME` choose, as everywhere in wgpu) and make a device.
    pub fn new() -> Result<Self, RenderError> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(wgpu::util::initialize_adapter_from_env_or_default(
            &instance, None,
        ))?;
        let info = adapter.get_info();
        let (device, queue) =
            pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
                label: Some("sightline offscreen"),
                required_limits:
                    wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
                ..wgpu::DeviceDescriptor::default()
            }))?;
        let renderer = Renderer::new(&device, OFFSCREEN_FORMAT);
        Ok(Self {
            device,
            queue,
            renderer,
            target: None,
            adapter: format!("{} ({:?})", info.name, info.backend),
            software: info.device_type == wgpu::DeviceType::Cpu,
        })
    }

    fn target(&mut self, width: u32, height: u32) -> &(u32, u32, wgpu::Texture, wgpu::Buffer) {
        if !matches!(&self.target, Some((w, h, _, _)) if *w == width && *h == height) {
            let texture = texture_2d(
                &self.device,
                "sightline offscreen",
                width,
                height,
                OFFSCREEN_FORMAT,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            );
            let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("sightline readback"),
                size: u64::from(padded_bytes_per_row(width)) * u64::from(height),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.target = Some((width, height, texture, buffer));
        }
        self.target.as_ref().expect("just made")
    }

    /// Draw `scene` and wait for the GPU to finish, without reading back (what a
    /// benchmark of the drawing alone measures).
    pub fn draw(&mut self, scene: &Scene, text: &Text) -> Result<(), RenderError> {
        self.submit(scene, text, false, &mut |_, _, _, _| {}, &mut || None)
    }

    /// The handheld camera's newest picture (see [`Renderer::set_camera_image`]).
    pub fn set_camera_image(&mut self, width: u32, height: u32, rgba: &[u8]) {
        self.renderer.set_camera_image(&self.device, &self.queue, width, height, rgba);
    }

    /// Upload the models the scenes' world refers to.
    pub fn set_models(&mut self, meshes: &[Mesh]) {
        self.renderer.set_models(&self.device, &self.queue, meshes);
    }

    /// The device and queue (for drawing more over a frame, e.g. the panel).
    #[must_use]
    pub fn device_queue(&self) -> (&wgpu::Device, &wgpu::Queue) {
        (&self.device, &self.queue)
    }

    fn submit(
        &mut self,
        scene: &Scene,
        text: &Text,
        copy: bool,
        overlay: &mut Overlay<'_>,
        latch: &mut dyn FnMut() -> Option<LateLatch>,
    ) -> Result<(), RenderError> {
        let (w, h) = (scene.width_px, scene.height_px);
        self.target(w, h);
        let (_, _, texture, buffer) = self.target.as_ref().expect("made above");
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("sightline offscreen"),
        });
        self.renderer.render(&self.device, &self.queue, &mut encoder, &view, scene, text);
        overlay(&self.device, &self.queue, &mut encoder, &view);
        if copy {
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(padded_bytes_per_row(w)),
                        rows_per_image: None,
                    },
                },
                wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
            );
        }
        let command = encoder.finish();
        if let Some(latch) = latch() {
            self.renderer.latch(&self.queue, scene, &latch);
        }
        self.queue.submit([command]);
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        Ok(())
    }

    /// Draw `scene` and read it back as tightly packed RGBA8 rows.
    pub fn render_rgba(&mut self, scene: &Scene, text: &Text) -> Result<Vec<u8>, RenderError> {
        self.render_rgba_with(scene, text, &mut |_, _, _, _| {})
    }

    /// Draw `scene`, then whatever `overlay` records into the same target (the panel),
    /// and read it back as tightly packed RGBA8 rows.
    pub fn render_rgba_with(
        &mut self,
        scene: &Scene,
        text: &Text,
        overlay: &mut Overlay<'_>,
    ) -> Result<Vec<u8>, RenderError> {
        self.render_rgba_latched(scene, text, overlay, &mut || None)
    }

    /// [`Offscreen::render_rgba_with`], late-latched: `latch` is asked for the newest
    /// pose after everything is recorded, just before the submission.
    pub fn render_rgba_latched(
        &mut self,
        scene: &Scene,
        text: &Text,
        overlay: &mut Overlay<'_>,
        latch: &mut dyn FnMut() -> Option<LateLatch>,
    ) -> Result<Vec<u8>, RenderError> {
        self.submit(scene, text, true, overlay, latch)?;
        let (w, h) = (scene.width_px, scene.height_px);
        let (_, _, _, buffer) = self.target.as_ref().expect("made by submit");
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::sync_channel(1);
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let padded = padded_bytes_per_row(w) as usize;
        let mut rgba = Vec::with_capacity((w * h * 4) as usize);
        {
            let data =
                slice.get_mapped_range().map_err(|e| RenderError::Readback(e.to_string()))?;
            for row in data.chunks_exact(padded).take(h as usize) {
                rgba.extend_from_slice(&row[..(w * 4) as usize]);
            }
        }
        buffer.unmap();
        Ok(rgba)
    }
}
