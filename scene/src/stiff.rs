//! sh-exp's stiff and extreme cases ([`sh_exp::stiff`]) as scenes, shared by the
//! conformance suite (backends against the CPU) and `prt bench` (error of every method
//! against ray tracing): a 2 cm receiver plane at the origin facing +z (3 x 3 vertices,
//! where the case's receiver point sits) under the case's spheres as exact sphere blockers.

use std::fmt::Write as _;

use crate::{Scene, SceneError};

/// The scene of `spheres` (`[x, y, z, r]`, as [`sh_exp::stiff::StiffCase`] has them), at
/// order 4 with HYB; callers set `order` and `method`. A sphere of radius 0 has no scene
/// form and is an error naming it.
pub fn stiff_scene(name: &str, spheres: &[[f64; 4]]) -> Result<Scene, SceneError> {
    let mut text = String::from(
        "order = 4\nmethod = \"hyb\"\nframes = 1\n\
         [camera]\neye = [0.0, -4.0, 3.0]\ntarget = [0.0, 0.0, 0.0]\nfov_deg = 45\n\
         width = 96\nheight = 64\n[light]\nsky = \"default\"\n\
         [[object]]\nname = \"receiver\"\nmesh = \"plane\"\nsize = [0.02, 0.02]\ncells = 2\n",
    );
    for (k, s) in spheres.iter().enumerate() {
        write!(
            text,
            "[[object]]\nname = \"s{k}\"\nmesh = \"sphere\"\nradius = {}\nreceiver = false\n\
             blocker = \"spheres\"\nspheres = 1\nfit = \"exact\"\n[[object.key]]\ntime = 0.0\n\
             translate = [{}, {}, {}]\n",
            s[3], s[0], s[1], s[2]
        )
        .expect("writing to a String");
    }
    crate::parse(
        &text,
        &format!("<stiff case {name}>"),
        std::path::Path::new("."),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stiff_case_with_positive_radii_is_a_scene() {
        for case in sh_exp::stiff::stiff_cases() {
            let result = stiff_scene(case.name, &case.spheres);
            if case.spheres.iter().any(|s| s[3] <= 0.0) {
                let error = result.expect_err("radius 0 is refused");
                assert!(error.file.contains(case.name), "{error}");
            } else {
                let scene = result.expect("a scene");
                assert_eq!(scene.objects.len(), 1 + case.spheres.len());
                assert_eq!(scene.objects[0].mesh.positions.len(), 9);
            }
        }
    }
}
