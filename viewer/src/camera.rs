//! The orbit camera: yaw and pitch about the scene's up axis (z, scenes are z-up) around a
//! target, a distance, panning in the view plane. Until the user moves it, it is the scene's
//! camera exactly (not a round trip through angles), so a still window shows the frame
//! `prt render` writes.

use glam::DVec3;
use scene::Camera;

/// Radians of orbit per pixel dragged.
const ORBIT_PER_PIXEL: f64 = 0.006;
/// Pan per pixel, as a fraction of the distance to the target.
const PAN_PER_PIXEL: f64 = 0.0015;
/// Distance factor per wheel line.
const ZOOM_PER_LINE: f64 = 0.9;
/// Pitch stays this far from the poles (the look-at basis degenerates there).
const PITCH_LIMIT: f64 = 1.54;

/// A camera the mouse moves about its target.
#[derive(Clone, Debug)]
pub struct Orbit {
    home: Camera,
    target: DVec3,
    distance: f64,
    yaw: f64,
    pitch: f64,
    moved: bool,
}

impl Orbit {
    /// Starts at `camera`.
    pub fn new(camera: &Camera) -> Self {
        let offset = camera.eye - camera.target;
        let distance = offset.length().max(1e-6);
        Self {
            home: camera.clone(),
            target: camera.target,
            distance,
            yaw: offset.y.atan2(offset.x),
            pitch: (offset.z / distance).clamp(-1.0, 1.0).asin(),
            moved: false,
        }
    }

    /// Back to the scene's camera.
    pub fn reset(&mut self) {
        *self = Self::new(&self.home.clone());
    }

    /// Turns about the target by a drag of `(dx, dy)` pixels.
    pub fn orbit(&mut self, dx: f64, dy: f64) {
        self.yaw -= dx * ORBIT_PER_PIXEL;
        self.pitch = (self.pitch + dy * ORBIT_PER_PIXEL).clamp(-PITCH_LIMIT, PITCH_LIMIT);
        self.moved = true;
    }

    /// Moves the target in the view plane by a drag of `(dx, dy)` pixels.
    pub fn pan(&mut self, dx: f64, dy: f64) {
        let eye = self.eye();
        let forward = (self.target - eye).normalize();
        let right = forward.cross(DVec3::Z).normalize_or(DVec3::X);
        let up = right.cross(forward);
        let step = self.distance * PAN_PER_PIXEL;
        self.target += (-dx * right + dy * up) * step;
        self.moved = true;
    }

    /// Moves toward the target by `lines` wheel lines (negative: away).
    pub fn zoom(&mut self, lines: f64) {
        self.distance = (self.distance * ZOOM_PER_LINE.powf(lines)).clamp(0.05, 1e4);
        self.moved = true;
    }

    fn eye(&self) -> DVec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * DVec3::new(cp * cy, cp * sy, sp)
    }

    /// The camera for a `width x height` target.
    pub fn camera(&self, width: usize, height: usize) -> Camera {
        let mut camera = self.home.clone();
        if self.moved {
            camera.eye = self.eye();
            camera.target = self.target;
            camera.up = DVec3::Z;
        }
        camera.width = width;
        camera.height = height;
        camera
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene_camera() -> Camera {
        scene::default_scene().camera
    }

    #[test]
    fn an_unmoved_orbit_is_the_scene_camera_exactly() {
        let home = scene_camera();
        let orbit = Orbit::new(&home);
        let camera = orbit.camera(home.width, home.height);
        assert_eq!(camera.view_projection(), home.view_projection());
    }

    #[test]
    fn orbiting_keeps_the_distance_and_the_target() {
        let home = scene_camera();
        let mut orbit = Orbit::new(&home);
        orbit.orbit(120.0, -40.0);
        let camera = orbit.camera(home.width, home.height);
        let before = (home.eye - home.target).length();
        let after = (camera.eye - camera.target).length();
        assert!((before - after).abs() < 1e-9, "{before} {after}");
        assert!((camera.target - home.target).length() < 1e-12);
        assert!((camera.eye - home.eye).length() > 0.1, "it moved");
        // A full turn of yaw comes back.
        let turn = 2.0 * std::f64::consts::PI / ORBIT_PER_PIXEL;
        let mut round = Orbit::new(&home);
        round.orbit(turn, 0.0);
        let back = round.camera(home.width, home.height);
        assert!((back.eye - home.eye).length() < 1e-9);
    }

    #[test]
    fn zoom_and_pan_move_as_asked() {
        let home = scene_camera();
        let mut orbit = Orbit::new(&home);
        orbit.zoom(1.0);
        let camera = orbit.camera(home.width, home.height);
        let ratio = (camera.eye - camera.target).length() / (home.eye - home.target).length();
        assert!((ratio - ZOOM_PER_LINE).abs() < 1e-9);
        orbit.pan(100.0, 0.0);
        let panned = orbit.camera(home.width, home.height);
        // Dragging right moves the target left in the view: against the camera's right.
        let right = (home.target - home.eye).cross(DVec3::Z).normalize();
        assert!((panned.target - camera.target).dot(right) < 0.0);
        orbit.reset();
        assert_eq!(
            orbit.camera(home.width, home.height).view_projection(),
            home.view_projection()
        );
    }
}
