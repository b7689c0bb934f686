//! The conformance suite on the CPU backend (the reference every other backend is compared
//! with): the physical test bodies.

conformance::physical_backend_tests!(cpu, Some(backend_cpu::CpuBackend::new()));
