//! The SH orders each capability of `prt` supports, stated once: the checks and the
//! `--help` lines of every command come from here (a test holds the help to it).

use std::ops::RangeInclusive;

/// SH math (`prt sh eval | rotate | product | square | project-env | convert`): every order
/// sh-core implements.
pub const SH_MATH: RangeInclusive<usize> = 1..=sh_core::MAX_ORDER;

/// Shadowing (`prt render`, `prt bake`, `prt report exp`, `prt sh exp | log | spheres`):
/// SHEXP's log and exp need at least two bands (order 1 holds only the mean), up to what
/// sh-core implements; the CPU backend renders all of them.
pub const SHADOWS: RangeInclusive<usize> = 2..=sh_core::MAX_ORDER;

/// The orders the GPU backends render (their kernels are generated per order).
pub const GPU: RangeInclusive<u32> = runtime::kernels::GPU_ORDERS;

/// `a..=b` as the messages print it.
pub fn range_text<T: std::fmt::Display>(range: &RangeInclusive<T>) -> String {
    format!("{}..={}", range.start(), range.end())
}

/// The `--help` of an order argument for shadowing.
pub fn shadow_help() -> String {
    format!(
        "SH order, {} (the GPU backends render {}; SHEXP needs two bands at least)",
        range_text(&SHADOWS),
        range_text(&GPU)
    )
}

/// The `--help` of an order argument for SH math.
pub fn sh_math_help() -> String {
    format!("SH order, {}", range_text(&SH_MATH))
}

/// clap's parser of a shadowing order: a number in [`SHADOWS`].
pub fn shadow_order(text: &str) -> Result<usize, String> {
    parse_in(text, &SHADOWS, "shadowing (SHEXP needs two bands at least)")
}

/// clap's parser of an SH math order: a number in [`SH_MATH`].
pub fn sh_math_order(text: &str) -> Result<usize, String> {
    parse_in(text, &SH_MATH, "SH math")
}

fn parse_in(text: &str, range: &RangeInclusive<usize>, what: &str) -> Result<usize, String> {
    let order: usize = text
        .parse()
        .map_err(|_| format!("'{text}' is not an SH order (a whole number)"))?;
    if range.contains(&order) {
        Ok(order)
    } else {
        Err(format!(
            "order {order} is outside {} for {what}",
            range_text(range)
        ))
    }
}
