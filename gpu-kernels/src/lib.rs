//! # gpu-kernels: the one WGSL source of the GPU backends
//!
//! `shaders/kernels.wgsl` holds every kernel of `runtime::kernels` (and the raster pass) in
//! `//// name` sections; `shaders/sh.wgsl` is written by sh-codegen from the same
//! straight-line code as sh-core's generated Rust. [`module_source`] composes a module per
//! kernel and order (WGSL cannot size arrays by a pipeline constant): a prelude with the
//! order's constants from sh-core, the order's generated SH functions, and the kernel's
//! sections. [`binding_of`], [`bindings_of_module`] and [`params`] say how a dispatch binds
//! it. backend-wgpu compiles the modules at run time; backend-vulkan turns them into SPIR-V
//! with naga at build time.

use runtime::Kernel;
use sh_exp::methods::ExpMethod;

/// Generated SH functions for orders 2..=6 (sh-codegen).
const SH_WGSL: &str = include_str!("../shaders/sh.wgsl");
/// The kernels, in `//// name` sections.
const KERNELS_WGSL: &str = include_str!("../shaders/kernels.wgsl");

/// Orders the WGSL kernels are generated for.
pub const ORDERS: std::ops::RangeInclusive<u32> = 2..=6;

/// The binding number of the per-dispatch parameters.
pub const PARAMS_BINDING: u32 = 20;
/// The binding numbers of the sphere log table and the OL table.
pub const LOG_TABLE_BINDING: u32 = 16;
pub const OL_TABLE_BINDING: u32 = 17;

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

/// The prelude of a module at `order`.
fn prelude(order: u32) -> String {
    let (o, n) = (order as usize, (order * order) as usize);
    let clamped = sh_core::zonal::clamped_cosine(o);
    let mut s = format!(
        "// Composed by backend-wgpu from sh.wgsl (sh-codegen) and kernels.wgsl at order {order}.\n\
         const ORDER: u32 = {order}u;\nconst N: u32 = {n}u;\nalias Sh = array<f32, {n}>;\n\
         const ZONAL_TO_FULL = {};\nconst CLAMPED_COSINE = {};\n",
        array8(&sh_core::zonal::ZONAL_TO_FULL[..o]),
        array8(&clamped)
    );
    for name in ["sh_eval", "sh_product", "sh_square"] {
        s.push_str(generated(&format!("{name}_{order}")));
        s.push('\n');
    }
    s.push_str(&format!(
        "fn sh_eval(d: vec3<f32>) -> Sh {{ return sh_eval_{order}(d); }}\n\
         fn sh_product(a: Sh, b: Sh) -> Sh {{ return sh_product_{order}(a, b); }}\n\
         fn sh_square(f: Sh) -> Sh {{ return sh_square_{order}(f); }}\n"
    ));
    s
}

/// Every kernel name with a WGSL module.
pub const KERNEL_NAMES: [&str; 9] = [
    "skin_vertices",
    "skin_spheres",
    "bound_clusters",
    "accumulate_log",
    "exp",
    "multiply_fields",
    "gather_sources",
    "turn_transfer",
    "shade",
];

/// The sections a kernel's module is made of.
fn sections(name: &str) -> &'static [&'static str] {
    match name {
        "skin_vertices" => &["common", "bones", "skin_vertices"],
        "skin_spheres" => &["common", "bones", "skin_spheres"],
        "multiply_fields" => &["common", "rotation", "field", "multiply_fields"],
        "gather_sources" => &["common", "rotation", "field", "gather_sources"],
        "turn_transfer" => &["common", "rotation", "turn_transfer"],
        "bound_clusters" => &["common", "bound_clusters"],
        "accumulate_log" => &["common", "accumulate_log"],
        "exp" => &["common", "exp"],
        "shade" => &["common", "shade"],
        other => panic!("no WGSL kernel {other}"),
    }
}

/// The WGSL module of kernel `name` at `order`.
pub fn module_source(name: &str, order: u32) -> String {
    let mut s = prelude(order);
    for part in sections(name) {
        s.push_str(section(part));
    }
    s
}

/// The raster pass's module (no SH code).
pub fn raster_source() -> &'static str {
    section("raster")
}

/// The kernel's SH order (skinning and bounds have none; they are built at order 2).
pub fn order_of(kernel: &Kernel) -> u32 {
    match *kernel {
        Kernel::SkinVertices | Kernel::SkinSpheres | Kernel::BoundClusters => 2,
        Kernel::AccumulateLog(p) => p.order,
        Kernel::Exp { order, .. }
        | Kernel::MultiplyFields { order, .. }
        | Kernel::GatherSources { order, .. }
        | Kernel::TurnTransfer { order }
        | Kernel::Shade { order, .. } => order,
    }
}

/// The WGSL binding of each name the kernel's module declares.
pub fn binding_of(kernel: &Kernel, name: &str) -> u32 {
    let table: &[&str] = match kernel {
        Kernel::Shade { .. } => &[
            "visibility",
            "normals",
            "albedo",
            "light",
            "vertex_light",
            "emission",
            "vertex_info",
            "world_transfer",
            "out_radiance",
        ],
        _ => {
            return kernel
                .bindings()
                .iter()
                .position(|n| *n == name)
                .expect("a binding") as u32
        }
    };
    table
        .iter()
        .position(|n| *n == name)
        .expect("a shade binding") as u32
}

/// Every binding a kernel's module declares, as `(binding, is_uniform)`: its storage
/// buffers (optional ones included), its table, and the parameters.
pub fn bindings_of_module(kernel: &Kernel) -> Vec<(u32, bool)> {
    let mut names = kernel.bindings();
    for name in optional_bindings(kernel) {
        if !names.contains(name) {
            names.push(name);
        }
    }
    let mut out: Vec<(u32, bool)> = names
        .iter()
        .map(|n| (binding_of(kernel, n), false))
        .collect();
    match kernel {
        Kernel::AccumulateLog(_) => out.push((LOG_TABLE_BINDING, false)),
        Kernel::Exp { .. } => out.push((OL_TABLE_BINDING, false)),
        _ => {}
    }
    out.push((PARAMS_BINDING, true));
    out
}

/// Shade's optional bindings that a dispatch without them gets a placeholder for.
pub fn optional_bindings(kernel: &Kernel) -> &'static [&'static str] {
    match kernel {
        Kernel::Shade { .. } => &["vertex_light", "emission", "vertex_info", "world_transfer"],
        _ => &[],
    }
}

/// The per-dispatch parameters: items, then kernel words (`a`, `b`, `c`, `x`, `y`, `z`, `w`).
pub fn params(kernel: &Kernel, items: u32, inside_dc: f32) -> [u32; 8] {
    let mut p = [items, 0, 0, 0, 0, 0, 0, 0];
    match *kernel {
        Kernel::AccumulateLog(a) => {
            p[1] = a.clusters;
            p[4] = a.min_sin.to_bits();
            p[5] = a.self_margin.to_bits();
            p[6] = inside_dc.to_bits();
        }
        Kernel::Exp { method, .. } => match method {
            ExpMethod::Ol => p[1] = 0,
            ExpMethod::Hyb { threshold } => {
                p[1] = 1;
                p[4] = (threshold as f32).to_bits();
            }
            ExpMethod::Ps { terms } => {
                p[1] = 2;
                p[2] = terms as u32;
            }
            ExpMethod::Accurate => unreachable!("refused before dispatch"),
        },
        Kernel::MultiplyFields { blockers, .. } => p[1] = blockers,
        Kernel::GatherSources { sources, .. } => p[1] = sources,
        Kernel::Shade {
            local_lights,
            transfer,
            ..
        } => {
            p[1] = local_lights as u32;
            p[2] = transfer as u32;
        }
        Kernel::SkinVertices
        | Kernel::SkinSpheres
        | Kernel::BoundClusters
        | Kernel::TurnTransfer { .. } => {}
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every composed module parses and validates with naga, without a device, so a
    /// machine with no adapter still checks the shaders.
    #[test]
    fn every_kernel_module_validates_at_every_order() {
        let names = KERNEL_NAMES;
        let validate = |label: &str, source: &str| {
            let module = naga::front::wgsl::parse_str(source)
                .unwrap_or_else(|e| panic!("{label}: {}", e.emit_to_string(source)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{label}: {e:?}"));
        };
        for order in ORDERS {
            for name in names {
                validate(
                    &format!("{name} at order {order}"),
                    &module_source(name, order),
                );
            }
        }
        validate("raster", raster_source());
    }
}
