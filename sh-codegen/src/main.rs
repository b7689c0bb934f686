//! Writes sh-core's generated files.

use std::path::Path;

fn main() -> std::io::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for (path, source) in sh_codegen::generated_files() {
        let target = root.join(path);
        std::fs::write(&target, source)?;
        println!("wrote {}", target.display());
    }
    Ok(())
}
