//! Application-driven poses on the CPU backend: `render_pose` with the scene's own pose is
//! `render`, a pose that moves the blockers away moves their shadows away (the ground gets
//! brighter where they were) and moves their vertices, and a malformed pose is an error.

use backend_cpu::CpuBackend;
use glam::{DMat4, DVec3};
use runtime::{FramePipeline, FramePose, RuntimeError};

#[test]
fn the_application_poses_the_frame() {
    let scene = scene::default_scene();
    let cpu = CpuBackend::new();
    let pipeline = FramePipeline::new(&cpu, &scene).unwrap();
    let frame = 5;
    let own = pipeline.render(&cpu, &scene, frame).unwrap();
    let own_vertices = pipeline.vertices(&cpu).unwrap();
    let pose = FramePose::of_scene(&scene, scene.time(frame));
    let again = pipeline.render_pose(&cpu, &scene, &pose).unwrap();
    assert_eq!(
        own.image, again.image,
        "the scene's own pose renders the scene's frame"
    );

    // Lift every blocker 50 m up: the walker's skeleton and the crate's and ring's placements.
    let lift = DMat4::from_translation(DVec3::new(0.0, 0.0, 50.0));
    let mut lifted = pose.clone();
    let ground = scene
        .objects
        .iter()
        .position(|o| o.name == "ground")
        .unwrap();
    let walker = scene
        .objects
        .iter()
        .position(|o| o.name == "walker")
        .unwrap();
    for (k, object) in scene.objects.iter().enumerate() {
        if object.blocks() {
            lifted.set(k, pose.bones[k].iter().map(|m| lift * *m).collect());
        }
    }
    pipeline.render_pose(&cpu, &scene, &lifted).unwrap();
    let moved = pipeline.vertices(&cpu).unwrap();
    let range = |o: usize| {
        let first: usize = scene.objects[..o]
            .iter()
            .map(|x| x.mesh.positions.len())
            .sum();
        first..first + scene.objects[o].mesh.positions.len()
    };
    for v in range(walker) {
        let dz = moved.positions[v][2] - own_vertices.positions[v][2];
        assert!((dz - 50.0).abs() < 1e-3, "walker vertex {v} moved by {dz}");
    }
    let luminance = |c: [f32; 3]| c[0] + c[1] + c[2];
    let (mut brighter, mut darker) = (0, 0);
    for v in range(ground) {
        let (before, after) = (
            luminance(own_vertices.radiance[v]),
            luminance(moved.radiance[v]),
        );
        brighter += usize::from(after > before + 1e-3);
        darker += usize::from(after < before - 1e-2);
    }
    assert!(
        brighter > 100,
        "the blockers' shadows left the ground: {brighter} brighter"
    );
    assert_eq!(
        darker, 0,
        "no ground vertex got darker once the blockers left"
    );

    // One bone too few for the walker.
    let mut bad = pose.clone();
    bad.bones[walker].pop();
    match pipeline.render_pose(&cpu, &scene, &bad) {
        Err(RuntimeError::Scene(reason)) => assert!(reason.contains("walker"), "{reason}"),
        other => panic!("a malformed pose was accepted: {:?}", other.map(|_| ())),
    }
}
