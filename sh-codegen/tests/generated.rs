//! The generated files are fresh (regenerated in memory and compared) and their multiply counts are what the plans say.

use std::path::Path;

fn checked_in(path: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

#[test]
fn checked_in_files_are_fresh() {
    for (path, source) in sh_codegen::generated_files() {
        assert!(
            checked_in(path) == source,
            "{path} is stale: run `cargo run -p sh-codegen` and commit the result"
        );
    }
}

#[test]
fn product_multiply_counts_are_within_snyders() {
    let limits = [(3, 120), (4, 399), (5, 1135), (6, 2527)];
    for (order, limit) in limits {
        let plan = sh_codegen::plan_product(order);
        assert!(
            plan.multiplies <= limit,
            "order {order}: {} multiplies > {limit}",
            plan.multiplies
        );
        assert!(sh_codegen::plan_square(order).multiplies < plan.multiplies);
    }
}

/// The plan's count is the count of `*` in the emitted function: nothing hides in the code.
#[test]
fn counted_multiplies_match_the_emitted_code() {
    let source = sh_codegen::product_source();
    for order in sh_core::GENERATED_ORDERS {
        for (name, plan) in [
            ("product", sh_codegen::plan_product(order)),
            ("square", sh_codegen::plan_square(order)),
        ] {
            let start = source
                .find(&format!("pub fn {name}_order{order}<"))
                .unwrap();
            let body_start = start + source[start..].find('{').unwrap();
            let end = body_start + source[body_start..].find("\n}\n").unwrap();
            let stars = source[body_start..end].matches(" * ").count();
            assert_eq!(stars, plan.multiplies, "{name} order {order}");
        }
    }
}
