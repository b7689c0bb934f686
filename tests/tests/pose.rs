//! Application-driven poses on the CPU backend: `render_pose` with the scene's own pose is
//! `render`, a pose that moves the blockers away moves their shadows away (the ground gets
//! brighter where they were) and moves their vertices, and a malformed pose is an error;
//! skinning poses again only the objects whose bones changed.

use backend_cpu::CpuBackend;
use glam::{DMat4, DVec3};
use runtime::kernels::Kernel;
use runtime::timing::Stage;
use runtime::{FramePipeline, FramePose, RuntimeError};

/// Object `o`'s vertices in the pipeline's buffers.
fn object_vertices(pipeline: &FramePipeline<CpuBackend>, o: usize) -> std::ops::Range<usize> {
    pipeline.layout.vertex_offsets[o]..pipeline.layout.vertex_offsets[o + 1]
}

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
    let range = |o: usize| object_vertices(&pipeline, o);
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

/// Skinning poses only the objects whose bones changed since their vertices were last
/// posed: frames rendered in sequence by one pipeline have the vertices a fresh pipeline
/// gives each frame (every object skinned), the frame after the first dispatches only the
/// moving objects' vertices (the static ground is left as posed), and an application that
/// moves a static object gets it moved.
#[test]
fn only_objects_whose_bones_changed_are_skinned_again() {
    let scene = scene::default_scene();
    let cpu = CpuBackend::new();
    let pipeline = FramePipeline::new(&cpu, &scene).unwrap();
    let vertices_of = |o: usize| object_vertices(&pipeline, o);
    let ground = scene
        .objects
        .iter()
        .position(|o| o.name == "ground")
        .unwrap();
    let mut previous: Option<FramePose> = None;
    for frame in [0, 1, 2, 7] {
        pipeline.render(&cpu, &scene, frame).unwrap();
        let fresh = FramePipeline::new(&cpu, &scene).unwrap();
        fresh.render(&cpu, &scene, frame).unwrap();
        let (got, want) = (
            pipeline.vertices(&cpu).unwrap(),
            fresh.vertices(&cpu).unwrap(),
        );
        assert_eq!(got.positions, want.positions, "frame {frame}: positions");
        assert_eq!(got.normals, want.normals, "frame {frame}: normals");
        assert_eq!(got.radiance, want.radiance, "frame {frame}: radiance");
        // What this frame's skinning posed: the objects whose pose changed, each whole.
        let pose = FramePose::of_scene(&scene, scene.time(frame));
        let moved: usize = (0..scene.objects.len())
            .filter(|&o| {
                previous.as_ref().is_none_or(|p| {
                    let bits = |m: &[DMat4]| -> Vec<u32> {
                        m.iter()
                            .flat_map(|m| m.to_cols_array().map(|x| (x as f32).to_bits()))
                            .collect()
                    };
                    bits(&p.bones[o]) != bits(&pose.bones[o])
                })
            })
            .map(|o| vertices_of(o).len())
            .sum();
        let runs: Vec<std::ops::Range<usize>> = pipeline
            .dispatches(Stage::Skin)
            .unwrap()
            .iter()
            .filter_map(|d| match *d.kernel() {
                Kernel::SkinVertices { first } => {
                    Some(first as usize..first as usize + d.items() as usize)
                }
                _ => None,
            })
            .collect();
        let skinned: usize = runs.iter().map(|r| r.len()).sum();
        assert_eq!(skinned, moved, "frame {frame}: vertices skinned");
        if previous.is_some() {
            let g = vertices_of(ground);
            assert!(
                runs.iter().all(|r| r.end <= g.start || g.end <= r.start),
                "frame {frame}: the static ground was skinned again ({runs:?})"
            );
        }
        previous = Some(pose);
    }

    // The application moves the ground, which the scene never moves.
    let mut pose = FramePose::of_scene(&scene, scene.time(7));
    let before = pipeline.vertices(&cpu).unwrap();
    pose.set(
        ground,
        pose.bones[ground]
            .iter()
            .map(|m| DMat4::from_translation(DVec3::new(0.0, 0.0, -1.0)) * *m)
            .collect(),
    );
    pipeline.render_pose(&cpu, &scene, &pose).unwrap();
    let after = pipeline.vertices(&cpu).unwrap();
    for v in vertices_of(ground) {
        let dz = after.positions[v][2] - before.positions[v][2];
        assert!((dz + 1.0).abs() < 1e-4, "ground vertex {v} moved by {dz}");
    }
}
