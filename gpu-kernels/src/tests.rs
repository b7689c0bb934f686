//! Every composed module against naga's validator and against kernel-contract, without a
//! device: each global's binding number, name, access and element type, and each shared
//! struct's member names and offsets as naga lays them out.

use kernel_contract::kernels::{Access, Element, Kernel, EVERY_KERNEL, PARAMS_BINDING};
use kernel_contract::layout::GpuStruct;
use kernel_contract::{FieldRecord, SunLight};
use naga::{AddressSpace, ArraySize, ScalarKind, StorageAccess, TypeInner};

use super::*;

fn parse(label: &str, source: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{label}: {}", e.emit_to_string(source)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{label}: {e:?}"));
    module
}

/// Every composed module parses and validates with naga, so a machine with no adapter
/// still checks the shaders.
#[test]
fn every_kernel_module_validates_at_every_order() {
    for order in ORDERS {
        for name in kernel_names() {
            parse(
                &format!("{name} at order {order}"),
                &module_source(name, order),
            );
        }
    }
    parse("raster", raster_source());
}

/// What a runtime-sized storage array holds, as the contract names it.
fn element_of(module: &naga::Module, ty: naga::Handle<naga::Type>) -> Option<Element> {
    let TypeInner::Array {
        base,
        size: ArraySize::Dynamic,
        ..
    } = module.types[ty].inner
    else {
        return None;
    };
    match &module.types[base].inner {
        TypeInner::Scalar(s) if s.kind == ScalarKind::Float && s.width == 4 => Some(Element::F32),
        TypeInner::Scalar(s) if s.kind == ScalarKind::Uint && s.width == 4 => Some(Element::U32),
        TypeInner::Vector {
            size: naga::VectorSize::Quad,
            scalar,
        } if scalar.kind == ScalarKind::Float && scalar.width == 4 => Some(Element::F32x4),
        TypeInner::Struct { .. } => match module.types[base].name.as_deref() {
            Some("FieldRecord") => Some(Element::FieldRecord),
            Some("SunLight") => Some(Element::SunLight),
            _ => None,
        },
        _ => None,
    }
}

/// The contract's element as WGSL declares it (influences are bound as `u32`).
fn wgsl_element(element: Element) -> Element {
    match element {
        Element::Influence => Element::U32,
        other => other,
    }
}

/// The globals of `module` against the contract's bindings of `kernel`: every declared
/// binding is the contract's at that number (name, access, element), every contract binding
/// is declared, and the only others are the kernel's table and the parameter block.
fn check_globals(label: &str, kernel: &Kernel, module: &naga::Module) -> Vec<String> {
    let mut problems = Vec::new();
    let contract = kernel.bindings();
    let mut seen = vec![false; contract.len()];
    for (_, global) in module.global_variables.iter() {
        let Some(binding) = &global.binding else {
            continue;
        };
        let name = global.name.clone().unwrap_or_default();
        if binding.group != 0 {
            problems.push(format!("{label}: {name} is in group {}", binding.group));
            continue;
        }
        let number = binding.binding;
        if number == PARAMS_BINDING {
            let expected = kernel.params_struct().name;
            let ty = module.types[global.ty].name.clone().unwrap_or_default();
            if global.space != AddressSpace::Uniform || name != "params" || ty != expected {
                problems.push(format!(
                    "{label}: binding {number} is {name}: {ty}, not the uniform params: {expected}"
                ));
            }
            continue;
        }
        if let Some(table) = kernel.table().filter(|t| t.binding == number) {
            if name != table.name {
                problems.push(format!(
                    "{label}: binding {number} is {name}, the contract's table is {}",
                    table.name
                ));
            }
            continue;
        }
        let Some(expected) = contract.get(number as usize) else {
            problems.push(format!(
                "{label}: binding {number} ({name}) is not in the contract"
            ));
            continue;
        };
        seen[number as usize] = true;
        if name != expected.name {
            problems.push(format!(
                "{label}: binding {number} is named {name}, the contract says {}",
                expected.name
            ));
        }
        let access = match global.space {
            AddressSpace::Storage { access } if access.contains(StorageAccess::STORE) => {
                Some(Access::ReadWrite)
            }
            AddressSpace::Storage { .. } => Some(Access::Read),
            _ => None,
        };
        if access != Some(expected.access) {
            problems.push(format!(
                "{label}: {name} has access {access:?}, the contract says {:?}",
                expected.access
            ));
        }
        let element = element_of(module, global.ty);
        if element != Some(wgsl_element(expected.element)) {
            problems.push(format!(
                "{label}: {name} holds {element:?}, the contract says {:?}",
                expected.element
            ));
        }
    }
    for (binding, seen) in contract.iter().zip(seen) {
        if !seen {
            problems.push(format!("{label}: {} is not declared", binding.name));
        }
    }
    problems
}

/// Member names and offsets of the WGSL struct `name` against the Rust fields.
fn check_struct(
    label: &str,
    module: &naga::Module,
    name: &str,
    fields: &[kernel_contract::layout::GpuField],
    size: usize,
) -> Vec<String> {
    let Some((_, ty)) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
    else {
        return vec![format!("{label}: no struct {name}")];
    };
    let TypeInner::Struct { members, span } = &ty.inner else {
        return vec![format!("{label}: {name} is not a struct")];
    };
    let mut problems = Vec::new();
    let wgsl: Vec<(String, u32)> = members
        .iter()
        .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
        .collect();
    let rust: Vec<(String, u32)> = fields
        .iter()
        .map(|f| (f.name.to_string(), f.offset as u32))
        .collect();
    if wgsl != rust {
        problems.push(format!(
            "{label}: {name} members (name, offset) {wgsl:?}, Rust has {rust:?}"
        ));
    }
    if *span as usize != size {
        problems.push(format!(
            "{label}: {name} spans {span} bytes in WGSL, {size} in Rust"
        ));
    }
    problems
}

/// Each kernel's module at each order binds exactly what kernel-contract says, and lays out
/// the parameter block and the field record as the host does.
#[test]
fn every_module_matches_the_contract() {
    let mut problems = Vec::new();
    for order in ORDERS {
        for kernel in EVERY_KERNEL {
            let label = format!("{} at order {order}", kernel.name());
            let module = parse(&label, &module_source(kernel.name(), order));
            problems.extend(check_globals(&label, &kernel, &module));
            let params = kernel.params_struct();
            problems.extend(check_struct(
                &label,
                &module,
                params.name,
                params.fields,
                kernel_contract::layout::PARAMS_BYTES,
            ));
            let holds = |element| kernel.bindings().iter().any(|b| b.element == element);
            if holds(Element::FieldRecord) {
                problems.extend(check_struct(
                    &label,
                    &module,
                    FieldRecord::NAME,
                    FieldRecord::FIELDS,
                    std::mem::size_of::<FieldRecord>(),
                ));
            }
            if holds(Element::SunLight) {
                problems.extend(check_struct(
                    &label,
                    &module,
                    SunLight::NAME,
                    SunLight::FIELDS,
                    std::mem::size_of::<SunLight>(),
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The check finds a swapped pair of bindings and a wrong access (so it can fail).
#[test]
fn the_contract_check_sees_a_swap() {
    let kernel = &EVERY_KERNEL[0];
    let source = module_source(kernel.name(), 2)
        .replace(
            "@binding(0) var<storage, read> rest_points",
            "@binding(0) var<storage, read> rest_normals_",
        )
        .replace(
            "@binding(1) var<storage, read> rest_normals",
            "@binding(1) var<storage, read_write> rest_points",
        )
        .replace("rest_normals_", "rest_normals");
    let module = parse("swapped", &source);
    let problems = check_globals("swapped", kernel, &module).join("\n");
    assert!(
        problems.contains("binding 0 is named rest_normals"),
        "{problems}"
    );
    assert!(
        problems.contains("binding 1 is named rest_points"),
        "{problems}"
    );
    assert!(
        problems.contains("has access Some(ReadWrite)"),
        "{problems}"
    );
}
