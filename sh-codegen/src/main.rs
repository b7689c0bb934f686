//! Writes sh-core's generated files.

use std::path::Path;

fn main() -> std::io::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for (path, source) in [
        (sh_codegen::EVAL_PATH, sh_codegen::eval_source()),
        (sh_codegen::PRODUCT_PATH, sh_codegen::product_source()),
    ] {
        let target = root.join(path);
        std::fs::write(&target, source)?;
        println!("wrote {}", target.display());
    }
    Ok(())
}
