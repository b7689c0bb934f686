//! The backends compiled into `prt` (cargo features) and how a command opens one by name.

/// The backends this build of `prt` has.
pub(crate) const COMPILED_BACKENDS: &[&str] = &[
    #[cfg(feature = "cpu")]
    "cpu",
    #[cfg(feature = "wgpu")]
    "wgpu",
    #[cfg(feature = "vulkan")]
    "vulkan",
];

/// The `--help` of a backend argument: the backends this build has.
pub(crate) fn backend_help() -> String {
    format!(
        "Backend, one of those compiled in: {} (cargo features cpu, wgpu, vulkan)",
        COMPILED_BACKENDS.join(", ")
    )
}

/// `with_backend!(name, validation = Option<bool>, |backend| body)`: opens the backend
/// called `name` and evaluates `body` with it; a name not compiled in is an input error.
/// `validation` turns Vulkan's validation layer on or off; `None` leaves it to
/// `PRT_VULKAN_VALIDATION`.
macro_rules! with_backend {
    ($name:expr, validation = $validation:expr, |$backend:ident| $body:expr) => {
        match $name {
            #[cfg(feature = "cpu")]
            "cpu" => {
                let $backend = backend_cpu::CpuBackend::new();
                $body
            }
            #[cfg(feature = "wgpu")]
            "wgpu" => {
                let $backend =
                    backend_wgpu::WgpuBackend::new().context("opening the wgpu backend")?;
                $body
            }
            #[cfg(feature = "vulkan")]
            "vulkan" => {
                let opened: Option<bool> = $validation;
                let $backend = match opened {
                    Some(on) => backend_vulkan::VulkanBackend::with_validation(on),
                    None => backend_vulkan::VulkanBackend::new(),
                }
                .context("opening the Vulkan backend")?;
                $body
            }
            other => Err($crate::InputError(format!(
                "--backend {other}: not compiled in (compiled in: {})",
                $crate::backends::COMPILED_BACKENDS.join(", ")
            ))
            .into()),
        }
    };
}
pub(crate) use with_backend;
