//! An orbit camera: yaw and pitch around a target, at a distance.

use glam::{Mat4, Vec3};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrbitCamera {
    pub target: Vec3,
    /// Radians around +Y; 0 looks along -Z.
    pub yaw: f32,
    /// Radians above the ground plane.
    pub pitch: f32,
    pub distance: f32,
    /// Vertical field of view, radians.
    pub fov: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: Vec3::new(0.0, 0.9, 0.0),
            yaw: 0.6,
            pitch: 0.25,
            distance: 4.0,
            fov: 40f32.to_radians(),
        }
    }
}

impl OrbitCamera {
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + Vec3::new(sy * cp, sp, cy * cp) * self.distance
    }

    /// Clip-space transform for wgpu (depth 0..1).
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let view = glam::camera::rh::view::look_at_mat4(self.eye(), self.target, Vec3::Y);
        // wgpu's clip space: depth 0..1, Y up (the D3D convention).
        let proj =
            glam::camera::rh::proj::directx::perspective(self.fov, aspect.max(1e-3), 0.05, 200.0);
        proj * view
    }

    /// Drag to orbit: pixels to radians; pitch stays between just above the floor
    /// and just below straight down.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * 0.01;
        self.pitch = (self.pitch + dy * 0.01).clamp(-0.1, 1.5);
    }

    /// Scroll to zoom, multiplicatively, within sensible limits.
    pub fn zoom(&mut self, steps: f32) {
        self.distance = (self.distance * (-steps * 0.1).exp()).clamp(0.5, 50.0);
    }

    /// Drag with the secondary button to pan in the view plane.
    pub fn pan(&mut self, dx: f32, dy: f32) {
        let forward = (self.target - self.eye()).normalize();
        let right = forward.cross(Vec3::Y).normalize_or_zero();
        let up = right.cross(forward);
        let k = self.distance * 0.0015;
        self.target += -right * dx * k + up * dy * k;
    }
}
