//! Prints what the importer makes of a glTF file: vertices, bones, clips, bounds (z-up) and
//! notes. `cargo run --release -p gltf-import --example inspect -- assets/robot/RobotExpressive.glb`

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: inspect FILE.gltf|FILE.glb");
        std::process::exit(2);
    };
    let asset = match gltf_import::Asset::load(std::path::Path::new(&path)) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let (lo, hi) = asset.mesh.bounds().expect("an asset has vertices");
    println!(
        "{}: {} vertices, {} triangles, {} bones, bounds {lo:.3} .. {hi:.3} (z-up, metres)",
        asset.source,
        asset.mesh.positions.len(),
        asset.mesh.triangles.len(),
        asset.bones.len()
    );
    for clip in &asset.clips {
        println!(
            "clip '{}': {:.3} s, {} channels",
            clip.name,
            clip.duration,
            clip.channels.len()
        );
    }
    for note in &asset.notes {
        println!("note: {note}");
    }
}
