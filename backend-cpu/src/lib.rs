//! # backend-cpu: the reference backend
//!
//! Today: [`raster`], the rasterizer whose rules (pixel centers, top-left fill rule, 8-bit
//! sub-pixel snapping, perspective-correct attributes, depth test) the GPU backends are held
//! to pixel for pixel. The runtime issue adds the Backend trait implementation around it (the
//! pipelines' kernels in f32 on rayon).

pub mod raster;
