//! The wgpu side of the skeleton view.
//!
//! Built once from egui's render state (`install`), stored in egui-wgpu's
//! `callback_resources`; each frame a `SkeletonCallback` carries the `Scene`. In
//! `prepare` the scene is drawn into an offscreen colour + depth target of the
//! view's size in pixels (egui's pass has no depth buffer, kittest's never does);
//! in `paint` that picture is blitted into the rectangle egui gives the callback.

use super::scene::{Instance, LineVertex, Scene};
use eframe::egui_wgpu::{self, CallbackResources, CallbackTrait, ScreenDescriptor};
use eframe::wgpu;
use eframe::wgpu::util::DeviceExt;

const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct SceneUniform {
    view_proj: [[f32; 4]; 4],
    light: [f32; 4],
    eye: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct MeshVertex {
    position: [f32; 3],
    normal: [f32; 3],
}

/// A unit prism along +z (z in 0..1, radius 1) and a unit sphere, as triangle lists.
fn meshes() -> (Vec<MeshVertex>, Vec<MeshVertex>) {
    const SIDES: usize = 10;
    let ring = |k: usize| {
        let a = k as f32 / SIDES as f32 * std::f32::consts::TAU;
        [a.cos(), a.sin()]
    };
    let mut prism = Vec::new();
    for k in 0..SIDES {
        let (p, q) = (ring(k), ring(k + 1));
        let v = |c: [f32; 2], z: f32| MeshVertex {
            position: [c[0], c[1], z],
            normal: [c[0], c[1], 0.0],
        };
        prism.extend([
            v(p, 0.0),
            v(q, 0.0),
            v(q, 1.0),
            v(p, 0.0),
            v(q, 1.0),
            v(p, 1.0),
        ]);
    }
    const RINGS: usize = 8;
    let point = |ring_i: usize, k: usize| {
        let theta = ring_i as f32 / RINGS as f32 * std::f32::consts::PI;
        let [c, s] = ring(k);
        let p = [theta.sin() * c, theta.sin() * s, theta.cos()];
        MeshVertex {
            position: p,
            normal: p,
        }
    };
    let mut sphere = Vec::new();
    for r in 0..RINGS {
        for k in 0..SIDES {
            let (a, b, c, d) = (
                point(r, k),
                point(r, k + 1),
                point(r + 1, k + 1),
                point(r + 1, k),
            );
            sphere.extend([a, b, c, a, c, d]);
        }
    }
    (prism, sphere)
}

struct Target {
    size: [u32; 2],
    colour: wgpu::TextureView,
    depth: wgpu::TextureView,
    blit_group: wgpu::BindGroup,
}

pub struct SkeletonRenderer {
    colour_format: wgpu::TextureFormat,
    uniform: wgpu::Buffer,
    scene_group: wgpu::BindGroup,
    mesh_pipeline: wgpu::RenderPipeline,
    line_pipeline: wgpu::RenderPipeline,
    blit_pipeline: wgpu::RenderPipeline,
    blit_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    prism: (wgpu::Buffer, u32),
    sphere: (wgpu::Buffer, u32),
    instances: wgpu::Buffer,
    instance_capacity: usize,
    lines: wgpu::Buffer,
    line_capacity: usize,
    target: Option<Target>,
}

/// Builds the renderer and stores it where the callbacks find it. Call once, from
/// the app's creation, with `cc.wgpu_render_state`.
pub fn install(render_state: &egui_wgpu::RenderState) {
    let renderer = SkeletonRenderer::new(&render_state.device, render_state.target_format);
    render_state
        .renderer
        .write()
        .callback_resources
        .insert(renderer);
}

impl SkeletonRenderer {
    pub fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("skeleton"),
            source: wgpu::ShaderSource::Wgsl(include_str!("skeleton.wgsl").into()),
        });
        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("skeleton scene"),
            size: std::mem::size_of::<SceneUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let scene_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("skeleton scene"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let scene_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("skeleton scene"),
            layout: &scene_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            }],
        });
        let scene_pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("skeleton scene"),
                bind_group_layouts: &[Some(&scene_layout)],
                immediate_size: 0,
            });
        // The offscreen picture uses egui's format, so the blit is a plain copy.
        let colour_format = target_format;
        let depth = |write: bool| {
            Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(write),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            })
        };
        let blend_target = [Some(wgpu::ColorTargetState {
            format: colour_format,
            blend: Some(wgpu::BlendState::ALPHA_BLENDING),
            write_mask: wgpu::ColorWrites::ALL,
        })];
        let mesh_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let instance_attributes =
            wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4];
        let mesh_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("skeleton bones"),
            layout: Some(&scene_pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_mesh"),
                compilation_options: Default::default(),
                buffers: &[
                    Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<MeshVertex>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &mesh_attributes,
                    }),
                    Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<Instance>() as u64,
                        step_mode: wgpu::VertexStepMode::Instance,
                        attributes: &instance_attributes,
                    }),
                ],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: depth(true),
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_mesh"),
                compilation_options: Default::default(),
                targets: &blend_target,
            }),
            multiview_mask: None,
            cache: None,
        });
        let line_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4];
        let line_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("skeleton grid"),
            layout: Some(&scene_pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_line"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<LineVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &line_attributes,
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::LineList,
                ..Default::default()
            },
            depth_stencil: depth(false),
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_line"),
                compilation_options: Default::default(),
                targets: &blend_target,
            }),
            multiview_mask: None,
            cache: None,
        });
        let blit_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("skeleton blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let blit_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("skeleton blit"),
            bind_group_layouts: &[Some(&blit_layout)],
            immediate_size: 0,
        });
        let blit_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("skeleton blit"),
            layout: Some(&blit_pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_blit"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_blit"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("skeleton blit"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let (prism, sphere) = meshes();
        let mesh_buffer = |label: &str, v: &[MeshVertex]| {
            let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::cast_slice(v),
                usage: wgpu::BufferUsages::VERTEX,
            });
            (buffer, v.len() as u32)
        };
        let instance_capacity = 256;
        let line_capacity = 1024;
        Self {
            colour_format,
            uniform,
            scene_group,
            mesh_pipeline,
            line_pipeline,
            blit_pipeline,
            blit_layout,
            sampler,
            prism: mesh_buffer("bone prism", &prism),
            sphere: mesh_buffer("joint sphere", &sphere),
            instances: vertex_buffer(
                device,
                "skeleton instances",
                instance_capacity * std::mem::size_of::<Instance>(),
            ),
            instance_capacity,
            lines: vertex_buffer(
                device,
                "skeleton grid",
                line_capacity * std::mem::size_of::<LineVertex>(),
            ),
            line_capacity,
            target: None,
        }
    }

    fn ensure_target(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        if self.target.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let texture = |label: &str, format: wgpu::TextureFormat, usage: wgpu::TextureUsages| {
            device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: wgpu::Extent3d {
                        width: size[0],
                        height: size[1],
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
                .create_view(&wgpu::TextureViewDescriptor::default())
        };
        let colour = texture(
            "skeleton colour",
            self.colour_format,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let depth = texture(
            "skeleton depth",
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let blit_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("skeleton blit"),
            layout: &self.blit_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&colour),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        });
        self.target = Some(Target {
            size,
            colour,
            depth,
            blit_group,
        });
    }

    /// Draws `scene` into the offscreen target of `size` pixels.
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        size: [u32; 2],
        scene: &Scene,
    ) -> wgpu::CommandBuffer {
        let size = [size[0].clamp(1, 8192), size[1].clamp(1, 8192)];
        self.ensure_target(device, size);
        let instances = scene.bones.len() + scene.joints.len();
        if instances > self.instance_capacity {
            self.instance_capacity = instances.next_power_of_two();
            self.instances = vertex_buffer(
                device,
                "skeleton instances",
                self.instance_capacity * std::mem::size_of::<Instance>(),
            );
        }
        if scene.lines.len() > self.line_capacity {
            self.line_capacity = scene.lines.len().next_power_of_two();
            self.lines = vertex_buffer(
                device,
                "skeleton grid",
                self.line_capacity * std::mem::size_of::<LineVertex>(),
            );
        }
        let light = glam::Vec3::new(0.4, 1.0, 0.6).normalize();
        let uniform = SceneUniform {
            view_proj: scene.view_proj.to_cols_array_2d(),
            light: [light.x, light.y, light.z, 0.35],
            eye: [scene.eye.x, scene.eye.y, scene.eye.z, 14.0],
        };
        queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&uniform));
        queue.write_buffer(&self.instances, 0, bytemuck::cast_slice(&scene.bones));
        let joints_at = (scene.bones.len() * std::mem::size_of::<Instance>()) as u64;
        queue.write_buffer(
            &self.instances,
            joints_at,
            bytemuck::cast_slice(&scene.joints),
        );
        queue.write_buffer(&self.lines, 0, bytemuck::cast_slice(&scene.lines));

        let target = self.target.as_ref().expect("target was just made");
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("skeleton"),
        });
        {
            let [r, g, b, a] = scene.background.map(f64::from);
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("skeleton"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &target.colour,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &target.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.scene_group, &[]);
            if !scene.lines.is_empty() {
                pass.set_pipeline(&self.line_pipeline);
                pass.set_vertex_buffer(0, self.lines.slice(..));
                pass.draw(0..scene.lines.len() as u32, 0..1);
            }
            // Bones first, then joints, in one instance buffer.
            let bones = scene.bones.len() as u32;
            let total = bones + scene.joints.len() as u32;
            pass.set_pipeline(&self.mesh_pipeline);
            pass.set_vertex_buffer(1, self.instances.slice(..));
            pass.set_vertex_buffer(0, self.prism.0.slice(..));
            pass.draw(0..self.prism.1, 0..bones);
            pass.set_vertex_buffer(0, self.sphere.0.slice(..));
            pass.draw(0..self.sphere.1, bones..total);
        }
        encoder.finish()
    }

    /// Copies the offscreen picture into the current viewport of `pass`.
    pub fn blit(&self, pass: &mut wgpu::RenderPass<'static>) {
        if let Some(target) = &self.target {
            pass.set_pipeline(&self.blit_pipeline);
            pass.set_bind_group(0, &target.blit_group, &[]);
            pass.draw(0..3, 0..1);
        }
    }
}

fn vertex_buffer(device: &wgpu::Device, label: &str, size: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// One frame of the skeleton view, handed to egui as a paint callback.
pub struct SkeletonCallback {
    pub scene: Scene,
    /// The view's size in physical pixels.
    pub size: [u32; 2],
}

impl CallbackTrait for SkeletonCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        _egui_encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        match resources.get_mut::<SkeletonRenderer>() {
            Some(renderer) => vec![renderer.render(device, queue, self.size, &self.scene)],
            None => Vec::new(),
        }
    }

    fn paint(
        &self,
        _info: eframe::egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        if let Some(renderer) = resources.get::<SkeletonRenderer>() {
            renderer.blit(pass);
        }
    }
}
