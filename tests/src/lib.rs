//! # conformance: what every backend must do, written once
//!
//! Bodies: [`shexp`] (sphere blockers), [`psf`] (occlusion fields, local lights) and
//! [`cross`] (backend against the CPU reference, [`compare`]), re-exported here.
//!
//! Each test body is a generic function over [`runtime::Backend`]; the test files
//! instantiate them per backend with [`backend_tests!`] (the CubeCL and burn pattern).
//! Physical checks (against closed forms and ray-traced references) live here so each
//! backend answers to the same ground truth.

pub mod compare;
pub mod cross;
pub mod psf;
pub mod scenes;
pub mod shexp;

/// Emits one `#[test]` per named body for a backend: `backend_tests!(cpu,
/// Some(backend_cpu::CpuBackend::new()), [unoccluded_receiver_is_unshadowed, ...]);`. The
/// expression gives `None` only where [`gpu_backend`] allowed a run without an adapter.
/// `after = path` names a function called with the backend after each body (the Vulkan
/// suite checks there that the validation layer reported nothing).
#[macro_export]
macro_rules! backend_tests {
    ($backend:ident, $make:expr, [$($body:ident),* $(,)?]) => {
        $crate::backend_tests!($backend, $make, after = $crate::nothing_after, [$($body),*]);
    };
    ($backend:ident, $make:expr, after = $after:path, [$($body:ident),* $(,)?]) => {
        mod $backend {
            $(
                #[test]
                fn $body() {
                    if let Some(backend) = $make {
                        $crate::$body(&backend);
                        $after(&backend);
                    }
                }
            )*
        }
    };
}

/// The physical test bodies (closed forms and ray-traced references), for every backend;
/// `extra = [...]` adds more bodies to the same module.
/// `physical_backend_tests!(cpu, Some(backend_cpu::CpuBackend::new()))`.
#[macro_export]
macro_rules! physical_backend_tests {
    ($backend:ident, $make:expr) => {
        $crate::physical_backend_tests!($backend, $make, after = $crate::nothing_after, extra = []);
    };
    ($backend:ident, $make:expr, after = $after:path, extra = [$($extra:ident),* $(,)?]) => {
        $crate::backend_tests!(
            $backend,
            $make,
            after = $after,
            [
                unoccluded_receiver_is_unshadowed,
                sphere_above_plane_matches_reference,
                skinned_limb_shadow_follows_its_bone,
                visibility_never_exceeds_one,
                rigid_box_above_plane_matches_reference,
                rotating_a_blocker_rotates_its_shadow,
                sphere_and_field_blockers_multiply,
                plan_leaves_out_unneeded_stages,
                local_light_matches_reference,
                rigid_receiver_self_shadows_by_baked_transfer,
                overlapping_field_blockers_multiply,
                radiance_stays_within_unshadowed,
                crowds_keep_visibility_bounded,
                far_clusters_by_proxy_keep_their_shadow,
                separated_sun_matches_reference,
                sharp_sun_shadows_come_from_the_spheres,
                $($extra,)*
            ]
        );
    };
}

/// Every test body a GPU backend runs: the physical ones and the comparisons with the CPU
/// reference. `gpu_backend_tests!(wgpu, make(), after = check)`.
#[macro_export]
macro_rules! gpu_backend_tests {
    ($backend:ident, $make:expr) => {
        $crate::gpu_backend_tests!($backend, $make, after = $crate::nothing_after);
    };
    ($backend:ident, $make:expr, after = $after:path) => {
        $crate::physical_backend_tests!(
            $backend,
            $make,
            after = $after,
            extra = [
                stiff_cases_match_cpu,
                methods_and_orders_match_cpu,
                psf_and_mixed_match_cpu,
                default_scene_matches_cpu,
                oversized_buffers_are_refused,
            ]
        );
    };
}

/// The default `after` of [`backend_tests!`].
pub fn nothing_after<B>(_: &B) {}

/// The environment variable that lets a run without a GPU adapter pass the GPU backends'
/// tests (each then prints a loud notice instead of running).
pub const ALLOW_NO_ADAPTER: &str = "PRT_ALLOW_NO_ADAPTER";

/// A GPU backend for a test, or a failure when there is no adapter; with
/// `PRT_ALLOW_NO_ADAPTER=1`, `None` and a notice on stderr.
pub fn gpu_backend<B, E: std::fmt::Display>(
    name: &str,
    open: impl FnOnce() -> Result<B, E>,
) -> Option<B> {
    match open() {
        Ok(backend) => Some(backend),
        Err(e) if std::env::var(ALLOW_NO_ADAPTER).is_ok_and(|v| v == "1") => {
            eprintln!(
                "\n!!!!!!!! {name} backend NOT TESTED: no adapter ({e}); {ALLOW_NO_ADAPTER}=1 \
                 allowed it. !!!!!!!!\n"
            );
            None
        }
        Err(e) => panic!(
            "{name} backend: no adapter ({e}). Install a Vulkan driver (Mesa's lavapipe: \
             mesa-vulkan-drivers) or set {ALLOW_NO_ADAPTER}=1 to skip the GPU backends loudly."
        ),
    }
}

/// The CPU backend on every lanes build this CPU has (AVX2, and AVX-512's 16 lanes), weakest
/// first, for the tests that hold each build to the scalar reference: those of
/// [`Isa::lanes_to_test`](sh_core::lanes::Isa::lanes_to_test), which fails where a build is
/// missing unless the run allows it loudly.
pub fn lanes_backends() -> Vec<backend_cpu::CpuBackend> {
    sh_core::lanes::Isa::lanes_to_test()
        .into_iter()
        .map(backend_cpu::CpuBackend::with_isa)
        .collect()
}

/// The CPU backend on the best lanes build this CPU has ([`lanes_backends`]' last), for the
/// suite that holds its lanes paths to the scalar reference; `None` where
/// [`lanes_backends`] allows none.
pub fn lanes_backend() -> Option<backend_cpu::CpuBackend> {
    lanes_backends().pop()
}

pub use cross::*;
pub use psf::*;
pub use shexp::*;

#[cfg(test)]
mod registration {
    /// The public generic bodies (`pub fn name<B: Backend>(backend: &B)`) of a source file.
    fn bodies(source: &str) -> Vec<&str> {
        source
            .lines()
            .filter_map(|l| l.strip_prefix("pub fn "))
            .filter_map(|l| l.split_once("<B: Backend>(backend: &B)"))
            .map(|(name, _)| name)
            .collect()
    }

    /// The body list of the macro `name` in lib.rs (the bracketed names after `[`).
    fn listed(name: &str) -> Vec<String> {
        let lib = include_str!("lib.rs");
        let start = lib
            .find(&format!("macro_rules! {name}"))
            .unwrap_or_else(|| panic!("no macro {name}"));
        let rest = &lib[start..];
        let end = rest.find("\n}\n").expect("the macro's end");
        rest[..end]
            .lines()
            .map(|l| l.trim().trim_end_matches(','))
            .filter(|l| !l.is_empty() && l.chars().all(|c| c.is_ascii_lowercase() || c == '_'))
            .map(str::to_string)
            .collect()
    }

    /// A body nobody adds to a list never runs; this fails instead. Physical bodies run on
    /// every backend, comparisons with the CPU on every GPU backend.
    #[test]
    fn every_public_body_is_in_a_backend_list() {
        let physical = listed("physical_backend_tests");
        let gpu = listed("gpu_backend_tests");
        let mut missing = Vec::new();
        for (file, source, list) in [
            ("shexp.rs", include_str!("shexp.rs"), &physical),
            ("psf.rs", include_str!("psf.rs"), &physical),
            ("cross.rs", include_str!("cross.rs"), &gpu),
        ] {
            let found = bodies(source);
            assert!(
                !found.is_empty(),
                "{file} has no bodies: the scan is broken"
            );
            for body in found {
                if !list.iter().any(|l| l == body) {
                    missing.push(format!("{file}: {body}"));
                }
            }
        }
        assert!(
            missing.is_empty(),
            "bodies in no backend list (add them to lib.rs): {missing:?}"
        );
        assert!(
            physical.len() >= 11 && gpu.len() >= 5,
            "{physical:?} {gpu:?}"
        );
    }
}
