//! The camera model of DESIGN.md and the view it sees: a pinhole with horizontal field of
//! view `hfov`, principal point at the image centre, pixel (0, 0) the top-left corner,
//! u right and v down, looking along the sensor's x (FRD) axis.

use glam::{DQuat, DVec2, DVec3};

use crate::geo::{Geodetic, LocalNed};

/// A pinhole camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Horizontal field of view, radians.
    pub hfov_rad: f64,
}

impl Camera {
    /// The focal length in pixels: f = (W/2) / tan(hfov/2).
    #[must_use]
    pub fn focal_px(&self) -> f64 {
        0.5 * f64::from(self.width_px) / (0.5 * self.hfov_rad).tan()
    }

    /// The vertical field of view, radians.
    #[must_use]
    pub fn vfov_rad(&self) -> f64 {
        2.0 * (0.5 * f64::from(self.height_px) / self.focal_px()).atan()
    }

    /// Where a sensor-frame direction lands: u = W/2 + f·y/x, v = H/2 + f·z/x. `None` for
    /// directions at or behind the image plane (x ≤ 0).
    #[must_use]
    pub fn project(&self, v_in_sensor: DVec3) -> Option<DVec2> {
        self.projector().project(v_in_sensor)
    }

    /// [`Self::project`] with the focal length worked out once, for a frame's thousands.
    #[must_use]
    pub fn projector(&self) -> Projector {
        let centre = 0.5 * DVec2::new(f64::from(self.width_px), f64::from(self.height_px));
        Projector { focal_px: self.focal_px(), centre_px: centre }
    }

    /// The sensor-frame ray through pixel position `px` (not normalized; x = 1).
    #[must_use]
    pub fn ray(&self, px: DVec2) -> DVec3 {
        let f = self.focal_px();
        DVec3::new(
            1.0,
            (px.x - 0.5 * f64::from(self.width_px)) / f,
            (px.y - 0.5 * f64::from(self.height_px)) / f,
        )
    }

    /// Whether a pixel position lies on the image.
    #[must_use]
    pub fn contains(&self, px: DVec2) -> bool {
        px.x >= 0.0
            && px.y >= 0.0
            && px.x <= f64::from(self.width_px)
            && px.y <= f64::from(self.height_px)
    }
}

/// A [`Camera`]'s projection with its focal length and centre worked out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projector {
    focal_px: f64,
    centre_px: DVec2,
}

impl Projector {
    /// [`Camera::project`].
    #[must_use]
    pub fn project(&self, v_in_sensor: DVec3) -> Option<DVec2> {
        if v_in_sensor.x <= 0.0 || !v_in_sensor.is_finite() {
            return None;
        }
        let yz = DVec2::new(v_in_sensor.y, v_in_sensor.z);
        Some(self.centre_px + self.focal_px * yz / v_in_sensor.x)
    }
}

/// Where the eye is and where it looks: everything a frame is drawn from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// The local NED frame at the eye.
    pub frame: LocalNed,
    /// Orientation of the sensor (= camera) frame.
    pub ned_from_sensor: DQuat,
    /// The camera.
    pub camera: Camera,
}

impl View {
    /// A view from a position, an orientation and a camera.
    #[must_use]
    pub fn new(eye: Geodetic, ned_from_sensor: DQuat, camera: Camera) -> Self {
        Self { frame: LocalNed::new(eye), ned_from_sensor, camera }
    }

    /// Where a NED direction lands in the image, if in front of the camera.
    #[must_use]
    pub fn project_ned(&self, direction_ned: DVec3) -> Option<DVec2> {
        self.camera.project(self.ned_from_sensor.inverse() * direction_ned)
    }
}

/// Where a SPAAM alignment puts its cursor (the viewer's guide) and the simulated rig
/// its landmarks, as fractions of the half width and half height from the centre (u
/// right, v down): the corners and edges of a box at 0.6, then a smaller one at 0.3 —
/// spread across the view and down it, for the roll and the field of view.
pub const ALIGNMENT_PLACES: [(f64, f64); 12] = [
    (-0.6, -0.6),
    (0.0, -0.6),
    (0.6, -0.6),
    (-0.6, 0.0),
    (0.6, 0.0),
    (-0.6, 0.6),
    (0.0, 0.6),
    (0.6, 0.6),
    (-0.3, -0.3),
    (0.3, -0.3),
    (-0.3, 0.3),
    (0.3, 0.3),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_edges_of_the_field_of_view_land_on_the_image_edges() {
        let cam = Camera { width_px: 1280, height_px: 720, hfov_rad: 40f64.to_radians() };
        let half = 20f64.to_radians();
        let right = cam.project(DVec3::new(half.cos(), half.sin(), 0.0)).expect("in front");
        assert!((right.x - 1280.0).abs() < 1e-9 && (right.y - 360.0).abs() < 1e-9);
        let centre = cam.project(DVec3::X).expect("in front");
        assert_eq!(centre, DVec2::new(640.0, 360.0));
        assert!(cam.project(-DVec3::X).is_none());
        let p = DVec2::new(100.5, 700.25);
        let back = cam.project(cam.ray(p)).expect("in front");
        assert!((back - p).length() < 1e-9);
    }
}
