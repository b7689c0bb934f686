//! WGSL for the GPU backends: the same straight-line basis, product and square code as
//! sh-core's generated Rust, for orders 2..=6, rewritten line by line into WGSL (the bodies
//! are pure arithmetic on `let`s and constant indices, so the rewrite is mechanical and the
//! math is the one the Rust tests check).
//!
//! Per order `n` the file defines `sh_eval_n(d: vec3<f32>) -> array<f32, n*n>`,
//! `sh_product_n(a, b) -> array<f32, n*n>` and `sh_square_n(f) -> array<f32, n*n>`.

use crate::header;
use crate::product::{function, plan_product, plan_square};

/// Orders the GPU kernels are built for: sh-core's generated orders.
pub const WGSL_ORDERS: std::ops::RangeInclusive<usize> = sh_core::GENERATED_ORDERS;

/// Rewrites one generated Rust function into WGSL.
fn rust_to_wgsl(rust: &str) -> String {
    let mut out = String::new();
    for line in rust.lines() {
        let trimmed = line.trim();
        if trimmed.starts_with("#[") {
            continue;
        }
        if trimmed.starts_with("///") {
            out.push_str(&line.replace("///", "//"));
            out.push('\n');
            continue;
        }
        if let Some(signature) = trimmed.strip_prefix("pub fn ") {
            out.push_str(&signature_to_wgsl(signature));
            out.push('\n');
            continue;
        }
        if trimmed == "}" {
            let result = if out.contains("var o: array") && !out.contains("var c: array") {
                "o"
            } else {
                "c"
            };
            out.push_str(&format!("    return {result};\n}}\n"));
            continue;
        }
        let mut body = line
            .replace("T::from_f64(", "f32(")
            .replace("T::ZERO", "0.0");
        if body.trim_start().starts_with("let (c1, s1) = (x, y);") {
            body = "    let c1 = x;\n    let s1 = y;".to_string();
        }
        out.push_str(&body);
        out.push('\n');
    }
    out
}

/// `eval_order4<T: Arith>(x: T, y: T, z: T, o: &mut [T; 16]) {` and the product/square
/// signatures, as WGSL functions returning their output array.
fn signature_to_wgsl(signature: &str) -> String {
    let name_end = signature.find('<').expect("generic signature");
    let name = &signature[..name_end];
    let (kind, order) = name.split_once("_order").expect("an order suffix");
    let order: usize = order.parse().expect("a numeric order");
    let n = order * order;
    match kind {
        "eval" => format!(
            "fn sh_eval_{order}(d: vec3<f32>) -> array<f32, {n}> {{\n    let x = d.x;\n    let y = d.y;\n    let z = d.z;\n    var o: array<f32, {n}>;"
        ),
        "product" => format!(
            "fn sh_product_{order}(a: array<f32, {n}>, b: array<f32, {n}>) -> array<f32, {n}> {{\n    var c: array<f32, {n}>;"
        ),
        "square" => format!(
            "fn sh_square_{order}(f: array<f32, {n}>) -> array<f32, {n}> {{\n    var c: array<f32, {n}>;"
        ),
        other => panic!("no WGSL rewrite for {other}"),
    }
}

/// Source of the GPU backends' generated WGSL.
pub fn wgsl_source() -> String {
    let mut out = header(&format!(
        "sh.wgsl: SH basis, products and squares for the GPU kernels, orders {}..={}",
        WGSL_ORDERS.start(),
        WGSL_ORDERS.end()
    ));
    for order in WGSL_ORDERS {
        out.push_str(&rust_to_wgsl(&crate::eval::eval_function(order)));
        out.push_str(&rust_to_wgsl(&function(&plan_product(order), false)));
        out.push_str(&rust_to_wgsl(&function(&plan_square(order), true)));
    }
    out
}
