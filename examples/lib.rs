//! # prt-examples: the toolkit used as a library
//!
//! No library code: the package holds the examples (`cargo run --example embed --features
//! wgpu`), which build against the workspace's crates as an application would.
