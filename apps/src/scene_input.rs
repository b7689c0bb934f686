//! The `--scene` argument shared by `render` and `export`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use scene::Scene;

use crate::InputError;

#[derive(Args)]
pub struct SceneArgs {
    /// A TOML scene file (default: the embedded default scene).
    #[arg(long)]
    pub scene: Option<PathBuf>,
}

pub fn load_scene(args: &SceneArgs) -> Result<Scene> {
    match &args.scene {
        None => Ok(scene::default_scene()),
        Some(path) => scene::load(path).map_err(|e| InputError(e.to_string()).into()),
    }
}
