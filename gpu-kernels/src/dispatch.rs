//! How a dispatch of a [`Kernel`] binds its module: every binding the contract declares
//! (optional ones get a placeholder when left out), the constant table, the parameters, and
//! which kernels a GPU backend cannot run.

use kernel_contract::kernels::{Kernel, GPU_ORDERS, PARAMS_BINDING};
use kernel_contract::BackendError;

/// The order a kernel's module is built at (skinning and bounds have none: order 2).
pub fn module_order(kernel: &Kernel) -> u32 {
    kernel.order().unwrap_or(2)
}

/// Every binding a kernel's module declares, as `(binding, is_uniform)`: its storage
/// buffers (optional ones included), its table, and the parameters.
pub fn bindings_of_module(kernel: &Kernel) -> Vec<(u32, bool)> {
    let mut out: Vec<(u32, bool)> = (0..kernel.bindings().len() as u32)
        .map(|b| (b, false))
        .collect();
    if let Some(table) = kernel.table() {
        out.push((table.binding, false));
    }
    out.push((PARAMS_BINDING, true));
    out
}

/// Why a GPU backend cannot run `kernel`, if it cannot: the modules exist for
/// [`GPU_ORDERS`], and the accurate exp (an f64 eigen-decomposition) is the CPU backend's
/// alone.
pub fn unsupported(kernel: &Kernel) -> Option<BackendError> {
    let order = module_order(kernel);
    if !GPU_ORDERS.contains(&order) {
        return Some(BackendError::Unsupported {
            kernel: kernel.name(),
            reason: format!(
                "order {order}: the GPU kernels are generated for orders {}..={}",
                GPU_ORDERS.start(),
                GPU_ORDERS.end()
            ),
        });
    }
    kernel.params_block(0, 0.0).err()
}

/// The constant tables of `order` as the kernels read them: the sphere log table
/// (`log_table`), the OL `a` entries then `b` entries (`ol_table`), and the DC log of total
/// occlusion (a parameter word). sh-exp's f32 tables, the numbers the CPU backend uses.
pub struct TableData {
    /// The sphere log table, `ORDER` zonal coefficients per tabulated angle.
    pub log_table: Vec<f32>,
    /// OL's `a` entries, then its `b` entries.
    pub ol_table: Vec<f32>,
    /// The DC log of total occlusion.
    pub inside_dc: f32,
}

/// [`TableData`] of `order`.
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
