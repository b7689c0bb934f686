//! # gpu-kernels: the one WGSL source of the GPU backends
//!
//! `shaders/kernels.wgsl` holds every kernel of `kernel_contract::kernels` (and the raster
//! pass) in `//// name` sections; `shaders/sh.wgsl` is written by sh-codegen from the same
//! straight-line code as sh-core's generated Rust. [`module_source`] composes a module per
//! kernel and order (WGSL cannot size arrays by a pipeline constant): a prelude with the
//! order's constants from sh-core, the order's generated SH functions, the flags and
//! method codes shared with the host and the kernel's parameter block and records, both
//! generated from kernel-contract, then the kernel's sections; the helpers that loop over
//! coefficients (the zonal rotation, the table lerp, the band-matrix rotation) are written
//! out per order by `unrolled`. [`dispatch`] says how a
//! dispatch binds its module (binding numbers from the contract, the tables, the
//! parameters). backend-wgpu compiles the modules at run time; backend-vulkan turns them
//! into SPIR-V with naga at build time.
//!
//! Design decisions:
//! - The binding declarations stay written by hand in the WGSL, where a reader of a kernel
//!   needs them; the naga test (`src/tests.rs`) checks each against the contract (name, number,
//!   access, element type), so a swap fails `cargo test` without a device.
//! - Structs shared with the host are never written in WGSL: they are generated from their
//!   `gpu_struct!` definitions, and the same test compares naga's offsets with Rust's.
//!
//! ## Algorithm notes
//!
//! (Moved here from ARCHITECTURE.md: the decisions this crate implements, with the measurements behind them.)
//!
//! - **WGSL** (gpu-kernels, used by backend-wgpu): sh-codegen rewrites its verified straight-line Rust (basis,
//!   product, square per order) line by line into WGSL, so GPU and CPU run the same
//!   arithmetic; the prelude's constants (zonal scale, clamped cosine) and the tables (sphere
//!   log, OL) come from sh-core and sh-exp at run time. WGSL cannot size arrays by a pipeline
//!   constant, so a module is composed per kernel and order (2..=6) from `//// name` sections
//!   and cached. Optional shade bindings get a placeholder buffer (wgpu's derived layouts
//!   require every statically used binding). The accurate exp is CPU-only and refused as
//!   `Unsupported`; `Backend::supports` says so up front and the tests check the refusal.
//! - **Where llvmpipe spends a field lookup** (measured 2026-12-24 with `cargo bench -p
//!   conformance --bench backends -- multiply_fields/wgpu-llvmpipe/6515`, ablations not
//!   kept): Mesa 22.3's llvmpipe runs a storage-buffer load whose address differs between
//!   invocations as a loop over the SIMD lanes, one per component. `shell_lookup`'s 128
//!   sample loads (8 corners x 16 coefficients at order 4) were 80% of `multiply_fields`
//!   (10.7 -> 2.0 ms without them, 7 ms with one corner's 16); the lookup's control flow
//!   written out (no branch per corner) measured the same. The same samples fetched from
//!   an `Rgba32Float` texture by `textureLoad` (32 fetches of four) took `multiply_fields`
//!   from 10.2-11.3 to 6.4-6.9 ms and `gather_sources` from 6.5-7.1 to 4.9 ms: a texture
//!   binding for the shell samples would save about a tenth of the llvmpipe frame, at the
//!   price of an image resource in both backends; not done. What is done instead: the
//!   samples are read as `vec4<f32>`s, a quarter of the loads, each texel's coefficients
//!   padded to the contract's `sample_stride` (a multiple of four words; orders 3 and 5 pad
//!   9 to 12 and 25 to 28). Measured 2026-12-25 (`cargo bench -p conformance --bench
//!   backends -- '(multiply_fields|gather_sources)/(wgpu|vulkan)-llvmpipe/(6515|68339)$'`,
//!   the builds before and after alternated twice, criterion's medians): at 68,339 vertices
//!   `multiply_fields` 40.3 / 44.2 -> 39.7 / 40.9 ms on wgpu and 50.5 / 54.7 -> 40.8 / 39.0
//!   on Vulkan, `gather_sources` 34.2 / 35.8 -> 30.6 / 30.7 on wgpu and 39.2 / 37.6 -> 29.5 /
//!   27.2 on Vulkan; at 6,515 within the noise (4-7 ms either way); a first run at 18,931,
//!   `multiply_fields` on wgpu 14.3 / 19.3 -> 11.1 / 10.7 ms. Tried the same day and not
//!   kept: `accumulate_log` reading its spheres and cluster bounds (already four words a
//!   record) as `vec4<f32>`: at 68,339 vertices 54.5 / 56.0 -> 47.9 / 51.9 ms on wgpu but
//!   51.2 / 50.3 -> 53.0 / 54.6 on Vulkan, at 6,515 within the noise (every invocation
//!   reads the same cluster's bound at a step of that loop).

/// Generated SH functions for orders 2..=6 (sh-codegen).
const SH_WGSL: &str = include_str!("../shaders/sh.wgsl");
/// The kernels, in `//// name` sections.
const KERNELS_WGSL: &str = include_str!("../shaders/kernels.wgsl");

use kernel_contract::kernels::{Kernel, EVERY_KERNEL, SHARED_CONSTANTS, SHARED_F32_CONSTANTS};
pub use kernel_contract::kernels::{GPU_ORDERS as ORDERS, PARAMS_BINDING};

fn section(name: &str) -> &'static str {
    let marker = format!("//// {name}\n");
    let start = KERNELS_WGSL
        .find(&marker)
        .unwrap_or_else(|| panic!("no section {name} in kernels.wgsl"))
        + marker.len();
    let end = KERNELS_WGSL[start..]
        .find("\n//// ")
        .map_or(KERNELS_WGSL.len(), |e| start + e + 1);
    &KERNELS_WGSL[start..end]
}

/// One generated function (`fn name(...) { ... }`) of `sh.wgsl`.
fn generated(name: &str) -> &'static str {
    let start = SH_WGSL
        .find(&format!("fn {name}("))
        .unwrap_or_else(|| panic!("no {name} in sh.wgsl"));
    let end = SH_WGSL[start..].find("\n}\n").expect("a closing brace") + start + 3;
    &SH_WGSL[start..end]
}

fn array8(values: &[f64]) -> String {
    let mut v: Vec<String> = values.iter().map(|x| format!("{:?}", *x as f32)).collect();
    v.resize(8, "0.0".into());
    format!("array<f32, 8>({})", v.join(", "))
}

/// The prelude of `kernel`'s module at `order`.
fn prelude(kernel: &Kernel, order: u32) -> String {
    let (o, n) = (order as usize, (order * order) as usize);
    let clamped = sh_core::zonal::clamped_cosine(o);
    let mut s = format!(
        "// Composed by backend-wgpu from sh.wgsl (sh-codegen) and kernels.wgsl at order {order}.\n\
         const ORDER: u32 = {order}u;\nconst N: u32 = {n}u;\nconst SAMPLE_STRIDE: u32 = {}u;\n\
         const ZONAL_TO_FULL = {};\nconst CLAMPED_COSINE = {};\n",
        kernel_contract::kernels::sample_stride(o),
        array8(&sh_core::zonal::ZONAL_TO_FULL[..o]),
        array8(&clamped)
    );
    for (name, value) in SHARED_CONSTANTS {
        s.push_str(&format!("const {name}: u32 = {value}u;\n"));
    }
    for (name, value) in SHARED_F32_CONSTANTS {
        s.push_str(&format!("const {name}: f32 = {value:?};\n"));
    }
    s.push_str(&kernel.wgsl_structs());
    if matches!(kernel, Kernel::SunVisibility { .. }) {
        let points: Vec<String> = kernel_contract::kernels::sun_disc_samples()
            .iter()
            .map(|[x, y]| format!("vec2<f32>({x:?}, {y:?})"))
            .collect();
        s.push_str(&format!(
            "const SUN_DISC_SAMPLES: u32 = {}u;
const SUN_DISC_POINTS = array<vec2<f32>, {}>({});
",
            points.len(),
            points.len(),
            points.join(", ")
        ));
    }
    // The order's generated functions under the names the kernels call.
    for name in ["sh_eval", "sh_product", "sh_square"] {
        let specific = format!("{name}_{order}");
        s.push_str(&generated(&specific).replacen(
            &format!("fn {specific}("),
            &format!("fn {name}("),
            1,
        ));
        s.push('\n');
    }
    s.push_str(&unrolled::add_rotated_zonal(o));
    s
}

/// Every kernel name with a WGSL module (the contract's kernels).
pub fn kernel_names() -> impl Iterator<Item = &'static str> {
    EVERY_KERNEL.iter().map(|k| k.name())
}

/// The contract's kernel named `name`.
fn kernel_named(name: &str) -> &'static Kernel {
    EVERY_KERNEL
        .iter()
        .find(|k| k.name() == name)
        .unwrap_or_else(|| panic!("no kernel {name} in the contract"))
}

/// A section generated per order by [`unrolled`] rather than read from kernels.wgsl:
/// `apply_packed` (it reads the `rotations` binding, which only some kernels declare).
const ROTATION: &str = "rotation (generated)";
/// Likewise `zonal_lerp`, which reads the `log_table` binding.
const ZONAL_LERP: &str = "zonal_lerp (generated)";

/// Section `name` of kernel modules at `order`.
fn part(name: &str, order: usize) -> std::borrow::Cow<'static, str> {
    match name {
        ROTATION => unrolled::apply_packed(order).into(),
        ZONAL_LERP => unrolled::zonal_lerp(order).into(),
        _ => section(name).into(),
    }
}

/// The sections a kernel's module is made of.
fn sections(name: &str) -> &'static [&'static str] {
    match name {
        "skin_vertices" => &["common", "bones", "skin_vertices"],
        "skin_spheres" => &["common", "bones", "skin_spheres"],
        "multiply_fields" => &["common", ROTATION, "field", "multiply_fields"],
        "gather_sources" => &["common", ROTATION, "field", "gather_sources"],
        "turn_transfer" => &["common", ROTATION, "turn_transfer"],
        "bound_clusters" => &["common", "bound_clusters"],
        "accumulate_log" => &["common", ZONAL_LERP, "accumulate_log"],
        "exp" => &["common", "exp"],
        "sun_visibility" => &["common", "sun_visibility"],
        "shade" => &["common", "shade"],
        other => panic!("no WGSL kernel {other}"),
    }
}

/// `text` with every whole-word `word` replaced by `by`.
fn replace_word(text: &str, word: &str, by: &str) -> String {
    let is_ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(at) = rest.find(word) {
        let before = rest[..at].chars().next_back();
        let after = rest[at + word.len()..].chars().next();
        out.push_str(&rest[..at]);
        if before.is_some_and(is_ident) || after.is_some_and(is_ident) {
            out.push_str(word);
        } else {
            out.push_str(by);
        }
        rest = &rest[at + word.len()..];
    }
    out.push_str(rest);
    out
}

/// The WGSL module of kernel `name` at `order`. The kernels write `Sh` for an SH vector;
/// it is spelled out as `array<f32, n*n>` here, and the order's generated functions are
/// renamed rather than wrapped: with a WGSL alias and wrapper functions, naga's SPIR-V held
/// two types for the one array and returned one where the other was declared (spirv-val and
/// the validation layer: OpReturnValue type mismatch).
pub fn module_source(name: &str, order: u32) -> String {
    let mut s = prelude(kernel_named(name), order);
    for name in sections(name) {
        s.push_str(&part(name, order as usize));
    }
    replace_word(&s, "Sh", &format!("array<f32, {}>", order * order))
}

/// The raster pass's module (no SH code).
pub fn raster_source() -> &'static str {
    section("raster")
}

pub mod dispatch;
mod unrolled;

#[cfg(test)]
mod tests;
