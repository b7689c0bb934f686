//! # backend-cpu: the reference backend
//!
//! The [`kernel_contract::Backend`] trait on the CPU: buffers are host vectors of words, every
//! kernel of [`kernel_contract::kernels`] is a Rust function over them in f32, parallel over items
//! with rayon, and the raster pass is [`raster`], whose rules (pixel centers, top-left fill
//! rule, 8-bit sub-pixel snapping, perspective-correct attributes, depth test) the GPU
//! backends are held to pixel for pixel.
//!
//! Design decisions:
//! - The kernels call sh-core and sh-exp's f32 code (the sphere log table lookup, zonal
//!   rotation, `exp` by each method, generated products), so the reference backend is the
//!   SH library itself, not a second implementation of it.
//! - File names follow the other backends': `device.rs` (the trait: buffers, dispatch,
//!   sync), `kernels.rs` (the kernels), `raster.rs` (the raster pass); `accumulate.rs` holds
//!   the SHEXP accumulate kernel, `exp.rs` the exp kernel, `fields.rs` the PSF
//!   field product and `shade.rs` the shading kernel, the four with a lanes path beside
//!   their scalar one (and the raster pass, whose lanes path tests a pixel's 4 samples at
//!   once: [`raster`]); `sun.rs` the sun's visibility past the spheres, scalar only (most
//!   spheres end at their cluster's cone test).
//! - SIMD with run-time dispatch (issue 19): kernels with a lanes path ([`sh_core::lanes`])
//!   are compiled once per instruction set (`#[target_feature]`) and the backend picks one
//!   when it is made ([`CpuBackend::with_isa`], by default the best the CPU has), so one
//!   portable binary runs AVX2 where the CPU has it, and AVX-512 where it has that: the same
//!   8 lanes in AVX-512's encodings, or 16 lanes in 512-bit registers for the accumulate
//!   and shade kernels, where they measured faster (`lanes_builds!` stamps out both builds of a
//!   kernel); the scalar path stays the reference that the conformance suite compares
//!   against.
//! - Work is synchronous: `dispatch` returns when the kernel is done; `sync` has nothing to
//!   wait for.

/// A lanes kernel's builds, one per instruction set with lanes: `$name(isa, args..)` runs
/// `$body(avx2, args..)` compiled for [`Isa::Avx2`] (AVX2 and FMA) or for [`Isa::Avx512`]
/// (those and AVX-512 F, VL, BW and DQ: the same 8-lane body in EVEX encodings), `avx2` being
/// the [`Avx2`](sh_core::avx2::Avx2) token both run on. With `=> $body, avx512 lanes 16`
/// the [`Isa::Avx512`] build runs `$body` (generic over its lane count) on the
/// [`Avx512`](sh_core::avx512::Avx512) token instead: 16 lanes in 512-bit registers. `$body`
/// is a function marked `#[inline(always)]`, not a closure: a closure is compiled without its
/// caller's features.
///
/// The generated function is `unsafe`: `isa` must be available on this CPU and have lanes
/// ([`Isa::has_lanes`]).
///
/// [`Isa::Avx2`]: sh_core::lanes::Isa::Avx2
/// [`Isa::Avx512`]: sh_core::lanes::Isa::Avx512
/// [`Isa::has_lanes`]: sh_core::lanes::Isa::has_lanes
macro_rules! lanes_builds {
    ($(#[$attr:meta])* unsafe fn $name:ident($($arg:ident: $ty:ty),* $(,)?) => $body:path) => {
        lanes_builds! {
            @builds $(#[$attr])* $name($($arg: $ty),*) => $body,
            // SAFETY: as `avx2`'s: this build's features include AVX2 and FMA.
            unsafe { sh_core::avx2::Avx2::new_unchecked() }
        }
    };
    ($(#[$attr:meta])* unsafe fn $name:ident($($arg:ident: $ty:ty),* $(,)?) => $body:path,
        avx512 lanes 16) => {
        lanes_builds! {
            @builds $(#[$attr])* $name($($arg: $ty),*) => $body,
            // SAFETY: this build is compiled for AVX-512 F, VL, BW and DQ with AVX2 and FMA
            // and runs only where the caller found them.
            unsafe { sh_core::avx512::Avx512::new_unchecked() }
        }
    };
    (@builds $(#[$attr:meta])* $name:ident($($arg:ident: $ty:ty),*) => $body:path,
        $avx512_token:expr) => {
        $(#[$attr])*
        #[cfg(target_arch = "x86_64")]
        unsafe fn $name(isa: sh_core::lanes::Isa, $($arg: $ty),*) {
            #[target_feature(enable = "avx2,fma")]
            fn avx2($($arg: $ty),*) {
                // SAFETY: this build is compiled for AVX2 and FMA and runs only where the
                // caller found them.
                $body(unsafe { sh_core::avx2::Avx2::new_unchecked() }, $($arg),*)
            }
            #[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
            fn avx512($($arg: $ty),*) {
                $body($avx512_token, $($arg),*)
            }
            match isa {
                // SAFETY: the caller promises that this CPU has `isa`.
                sh_core::lanes::Isa::Avx2 => unsafe { avx2($($arg),*) },
                // SAFETY: as above.
                sh_core::lanes::Isa::Avx512 => unsafe { avx512($($arg),*) },
                sh_core::lanes::Isa::Scalar => unreachable!("the scalar path has no lanes build"),
            }
        }
    };
}

mod accumulate;
mod device;
mod exp;
mod fields;
pub mod kernels;
pub mod raster;
mod shade;
mod sun;

pub use device::{CpuBackend, CpuBuffer};
