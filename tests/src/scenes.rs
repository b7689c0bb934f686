//! Small scenes for the conformance tests, in the scene format.

use std::path::Path;

use scene::Scene;

/// A camera looking down at the origin from `(0, -4, 3)`, 96 x 64 pixels.
const CAMERA: &str = r#"
[camera]
eye = [0.0, -4.0, 3.0]
target = [0.0, 0.0, 0.0]
fov_deg = 45
width = 96
height = 64
"#;

/// Edits of fixture text that fail when the text they replace is absent, so a fixture
/// cannot silently stop testing what it says when the text it edits changes.
pub trait Edit {
    /// `self` with every `from` replaced by `to`; panics when `from` does not occur.
    fn edit(&self, from: &str, to: &str) -> String;
}

impl Edit for str {
    fn edit(&self, from: &str, to: &str) -> String {
        assert!(
            self.contains(from),
            "fixture edit: {from:?} does not occur in\n{self}"
        );
        self.replace(from, to)
    }
}

/// A test scene under the built-in high-sun sky (the fixtures' geometry and tolerances were
/// chosen under it; the default sky's looks may change).
pub fn parse(header: &str, objects: &str) -> Scene {
    parse_lit(header, 1.0, objects)
}

/// A test scene under the built-in high-sun sky scaled by `sky` (0: local lights only).
pub fn parse_lit(header: &str, sky: f64, objects: &str) -> Scene {
    let text =
        format!("{header}\n{CAMERA}\n[light]\nsky = \"high-sun\"\nintensity = {sky}\n{objects}");
    scene::parse(&text, "<test scene>", Path::new(".")).expect("a valid test scene")
}

/// A test scene under the built-in high-sun sky with its sun separated (`sun = "separate"`):
/// the sun shaded as a directional light, the rest of the sky by SH.
pub fn parse_with_sun(header: &str, objects: &str) -> Scene {
    let text =
        format!("{header}\n{CAMERA}\n[light]\nsky = \"high-sun\"\nsun = \"separate\"\n{objects}");
    let scene = scene::parse(&text, "<test scene>", Path::new(".")).expect("a valid test scene");
    assert!(
        scene.light.sun.is_some(),
        "the high-sun sky has a sun to separate"
    );
    scene
}

/// A test scene under the built-in default sky with its sun separated, for the tests of a
/// sharp sun's shadows: its sun is 4 degrees in mean spread, the high-sun sky's 14.
pub fn parse_with_sharp_sun(header: &str, objects: &str) -> Scene {
    let text =
        format!("{header}\n{CAMERA}\n[light]\nsky = \"default\"\nsun = \"separate\"\n{objects}");
    let scene = scene::parse(&text, "<test scene>", Path::new(".")).expect("a valid test scene");
    let sun = scene
        .light
        .sun
        .expect("the default sky has a sun to separate");
    assert!(
        sun.spread < 6f64.to_radians(),
        "the default sky's sun is sharp: {} degrees",
        sun.spread.to_degrees()
    );
    scene
}

/// A 4 m ground (48 x 48 cells) alone.
pub const GROUND: &str = r#"
[[object]]
name = "ground"
mesh = "plane"
size = [4.0, 4.0]
cells = 48
albedo = [0.7, 0.7, 0.7]
"#;

/// A sphere of radius 0.5 centered 1 m above the ground, one fitted sphere.
pub const BALL: &str = r#"
[[object]]
name = "ball"
mesh = "sphere"
radius = 0.5
receiver = false
blocker = "spheres"
spheres = 1
[[object.key]]
time = 0.0
translate = [0.0, 0.0, 1.0]
"#;

/// A 0.8 x 0.4 x 0.2 m box 0.9 m above the ground, a rigid blocker with a baked occlusion
/// field (coarse: 8 texels per face edge, 256 rays), turned `degrees` about z.
pub fn slab(degrees: f64) -> String {
    format!(
        r#"
[[object]]
name = "slab"
mesh = "cuboid"
size = [0.8, 0.4, 0.2]
receiver = false
blocker = "field"
field_face = 8
field_rays = 256
[[object.key]]
time = 0.0
translate = [0.0, 0.0, 0.9]
rotate = [0, 0, 1, {degrees}]
"#
    )
}

/// [`slab`] named `name`, its center at `(x, 0, z)`, turned `degrees` about z.
pub fn slab_at(name: &str, x: f64, z: f64, degrees: f64) -> String {
    slab(degrees)
        .edit("name = \"slab\"", &format!("name = \"{name}\""))
        .edit(
            "translate = [0.0, 0.0, 0.9]",
            &format!("translate = [{x}, 0.0, {z}]"),
        )
}

/// A small spherical light (radius 0.15 m, radiance 6) 0.7 m above the ground's center.
pub const LAMP: &str = r#"
[[object]]
name = "lamp"
mesh = "sphere"
radius = 0.15
emit = [6.0, 6.0, 6.0]
field_face = 8
field_rays = 256
[[object.key]]
time = 0.0
translate = [0.3, 0.0, 0.7]
"#;
