//! How a dispatch of a `runtime::Kernel` binds its module: binding numbers, the optional
//! bindings that get a placeholder, and the per-dispatch parameter words.

use runtime::{BackendError, Kernel};
use sh_exp::methods::ExpMethod;

use crate::{LOG_TABLE_BINDING, OL_TABLE_BINDING, ORDERS, PARAMS_BINDING};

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
            p[2] = a.horizon as u32;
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

/// Why a GPU backend cannot run `kernel`, if it cannot: the modules exist for orders 2..=6,
/// and the accurate exp (an f64 eigen-decomposition) is the CPU backend's alone.
pub fn unsupported(kernel: &Kernel) -> Option<BackendError> {
    let order = order_of(kernel);
    if !ORDERS.contains(&order) {
        return Some(BackendError::Unsupported {
            kernel: kernel.name(),
            reason: format!("order {order}: the GPU kernels are generated for orders 2..=6"),
        });
    }
    if let Kernel::Exp {
        method: ExpMethod::Accurate,
        ..
    } = kernel
    {
        return Some(BackendError::Unsupported {
            kernel: kernel.name(),
            reason: "the accurate exp (f64 eigen-decomposition) runs on the CPU backend only"
                .into(),
        });
    }
    None
}

/// The constant tables of `order` as the kernels read them: the sphere log table
/// (`log_table`), the OL `a` entries then `b` entries (`ol_table`), and the DC log of total
/// occlusion (a parameter word). sh-exp's f32 tables, the numbers the CPU backend uses.
pub struct TableData {
    pub log_table: Vec<f32>,
    pub ol_table: Vec<f32>,
    pub inside_dc: f32,
}

pub fn table_data(order: u32) -> TableData {
    use sh_exp::tables::HasTables;
    let t = f32::tables(order as usize);
    let mut ol_table = t.ol.a.clone();
    ol_table.extend_from_slice(&t.ol.b);
    TableData {
        log_table: t.spheres.values.clone(),
        ol_table,
        inside_dc: t.spheres.inside_dc,
    }
}
