//! Records and parameter blocks shared by the host, the CPU kernels and the WGSL kernels,
//! each written once as a `#[repr(C)]` struct by [`gpu_struct!`](crate::gpu_struct). The macro also records
//! every field's name, byte offset and WGSL type ([`GpuStruct::FIELDS`]), from which
//! gpu-kernels writes the WGSL declaration of the struct, and gpu-kernels' naga test checks
//! the offsets naga lays out against Rust's.
//!
//! Fields are `u32`, `f32` or arrays of them (WGSL `array<f32, N>`, 4-byte aligned in
//! storage buffers), never `vec3`, whose 16-byte alignment would differ from Rust's.
//! Uniform blocks hold scalars only (uniform arrays need a 16-byte stride).

/// One field of a [`GpuStruct`].
#[derive(Clone, Copy, Debug)]
pub struct GpuField {
    /// The field's name, identical in Rust and WGSL.
    pub name: &'static str,
    /// Byte offset in the Rust struct (`offset_of!`).
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
    /// The WGSL type (`u32`, `f32`, `array<f32, 12>`).
    pub wgsl: fn() -> String,
}

/// A struct laid out identically on the host and in WGSL.
pub trait GpuStruct: bytemuck::Pod {
    /// The WGSL struct's name.
    const NAME: &'static str;
    /// The fields in declaration order.
    const FIELDS: &'static [GpuField];

    /// The WGSL declaration, generated from [`Self::FIELDS`].
    fn wgsl_declaration() -> String {
        let mut s = format!(
            "// Generated from kernel-contract's `{}` (gpu_struct!); do not edit.\nstruct {} {{\n",
            Self::NAME,
            Self::NAME
        );
        for f in Self::FIELDS {
            s.push_str(&format!("    {}: {},\n", f.name, (f.wgsl)()));
        }
        s.push_str("}\n");
        s
    }
}

/// The WGSL spelling of a field type.
pub trait WgslType {
    /// `u32`, `f32`, `array<f32, N>`.
    fn wgsl() -> String;
}

impl WgslType for u32 {
    fn wgsl() -> String {
        "u32".into()
    }
}

impl WgslType for f32 {
    fn wgsl() -> String {
        "f32".into()
    }
}

impl<T: WgslType, const N: usize> WgslType for [T; N] {
    fn wgsl() -> String {
        format!("array<{}, {N}>", T::wgsl())
    }
}

/// Defines a `#[repr(C)]` Pod struct and its [`GpuStruct`] description in one place.
#[macro_export]
macro_rules! gpu_struct {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty ),*
        }

        impl $crate::layout::GpuStruct for $name {
            const NAME: &'static str = stringify!($name);
            const FIELDS: &'static [$crate::layout::GpuField] = &[
                $( $crate::layout::GpuField {
                    name: stringify!($field),
                    offset: ::core::mem::offset_of!($name, $field),
                    size: ::core::mem::size_of::<$ty>(),
                    wgsl: <$ty as $crate::layout::WgslType>::wgsl,
                } ),*
            ];
        }
    };
}

/// Bytes of every kernel's parameter block (one uniform buffer serves them all).
pub const PARAMS_BYTES: usize = 32;

gpu_struct! {
    /// The parameters of a kernel that needs only its item range (skinning, bounds,
    /// turning transfer).
    pub struct ItemParams {
        /// Work items of the dispatch.
        pub items: u32,
        /// The first item: work item `k` is item `first + k` (a run of objects' vertices
        /// for `skin_vertices`; 0 for the others).
        pub first: u32,
        /// Padding.
        pub unused_1: u32,
        /// Padding.
        pub unused_2: u32,
        /// Padding.
        pub unused_3: u32,
        /// Padding.
        pub unused_4: u32,
        /// Padding.
        pub unused_5: u32,
        /// Padding.
        pub unused_6: u32,
    }
}

gpu_struct! {
    /// The parameters of `accumulate_log`.
    pub struct AccumulateBlock {
        /// Work items (vertices).
        pub items: u32,
        /// Clusters of the sphere-tree cut.
        pub clusters: u32,
        /// [`crate::kernels::ACCUMULATE_HORIZON`] (bit 0: horizon culling on) and the caps an
        /// overlap list holds (`1..=MERGE_SLOTS`) from bit
        /// [`crate::kernels::ACCUMULATE_SLOTS_SHIFT`] on.
        pub options: u32,
        /// `sin` of the level-of-detail half-angle: a cluster whose bound subtends less
        /// stands for its proxy sphere (0: never).
        pub lod_sin: f32,
        /// `sin` of the culling half-angle.
        pub min_sin: f32,
        /// A receiver's own sphere is skipped within `(1 + self_margin) r`.
        pub self_margin: f32,
        /// The DC log of total occlusion (inside a sphere), from sh-exp's table.
        pub inside_dc: f32,
        /// Overlapping caps: sh-exp's `Overlap::code` (negative: sum; 0: drop contained caps;
        /// above 0: also merge within this tolerance).
        pub overlap: f32,
    }
}

gpu_struct! {
    /// The parameters of `exp`.
    pub struct ExpBlock {
        /// Work items (vertices).
        pub items: u32,
        /// [`crate::kernels::EXP_OL`], [`crate::kernels::EXP_HYB`] or
        /// [`crate::kernels::EXP_PS`].
        pub method: u32,
        /// Series terms of PS.
        pub ps_terms: u32,
        /// Padding.
        pub unused_0: u32,
        /// HYB scales `|f^|` into this bound before OL.
        pub hyb_threshold: f32,
        /// Padding.
        pub unused_1: u32,
        /// Padding.
        pub unused_2: u32,
        /// Padding.
        pub unused_3: u32,
    }
}

gpu_struct! {
    /// The parameters of `multiply_fields` and `gather_sources`.
    pub struct FieldsBlock {
        /// Work items (vertices).
        pub items: u32,
        /// Field records bound (blockers or local lights).
        pub records: u32,
        /// Padding.
        pub unused_0: u32,
        /// Padding.
        pub unused_1: u32,
        /// Padding.
        pub unused_2: u32,
        /// Padding.
        pub unused_3: u32,
        /// Padding.
        pub unused_4: u32,
        /// Padding.
        pub unused_5: u32,
    }
}

gpu_struct! {
    /// The parameters of `sun_visibility`.
    pub struct SunBlock {
        /// Work items (vertices).
        pub items: u32,
        /// Clusters bound (the first sphere, the count and the object of each).
        pub clusters: u32,
        /// A receiver's own sphere is skipped within `(1 + self_margin) r`.
        pub self_margin: f32,
        /// Padding.
        pub unused_0: u32,
        /// Padding.
        pub unused_1: u32,
        /// Padding.
        pub unused_2: u32,
        /// Padding.
        pub unused_3: u32,
        /// Padding.
        pub unused_4: u32,
    }
}

gpu_struct! {
    /// The parameters of `shade`.
    pub struct ShadeBlock {
        /// Work items (vertices).
        pub items: u32,
        /// Which optional bindings are bound: [`crate::kernels::SHADE_LOCAL_LIGHTS`],
        /// [`crate::kernels::SHADE_TRANSFER`], [`crate::kernels::SHADE_SUN_VISIBILITY`].
        pub options: u32,
        /// Padding.
        pub unused: u32,
        /// The visibility window's factor of band 1 (band 0's is 1).
        pub window_1: f32,
        /// Of band 2.
        pub window_2: f32,
        /// Of band 3.
        pub window_3: f32,
        /// Of band 4.
        pub window_4: f32,
        /// Of band 5.
        pub window_5: f32,
    }
}

gpu_struct! {
    /// A shell field's per-frame record, read by `multiply_fields` (occlusion fields) and
    /// `gather_sources` (source radiance fields).
    pub struct FieldRecord {
        /// World-to-object affine transform, three rows of four.
        pub world_to_object: [f32; 12],
        /// The world bound's center.
        pub bound_center: [f32; 3],
        /// The world bound's radius.
        pub bound_radius: f32,
        /// The field's center in the object frame.
        pub field_center: [f32; 3],
        /// Radius of the innermost shell, object frame.
        pub first_radius: f32,
        /// Radius of the outermost shell, object frame.
        pub last_radius: f32,
        /// The object's uniform world scale.
        pub world_scale: f32,
        /// Shells of the field.
        pub shells: u32,
        /// Texels along a cube face's side.
        pub face: u32,
        /// First word of the field's samples in the samples binding, a multiple of four
        /// (texel `t` at `ocv_offset + t * sample_stride(order)`, see
        /// [`crate::kernels::sample_stride`]).
        pub ocv_offset: u32,
        /// First float of the object's packed SH rotation in the rotations binding.
        pub rotation_offset: u32,
        /// The object the field belongs to (its own vertices are skipped).
        pub object: u32,
        /// RGB radiance of a source radiance field's light (zero for occlusion).
        pub radiance: [f32; 3],
        /// Padding to 32 words.
        pub unused: [u32; 2],
    }
}

gpu_struct! {
    /// The sun separated from the light, read by `shade` (zero irradiance: no sun).
    pub struct SunLight {
        /// Unit direction toward the sun (world, z up).
        pub direction: [f32; 3],
        /// The angular radius of the sun's disc (radians; 0: a point), read by
        /// `sun_visibility`.
        pub angular_radius: f32,
        /// Per channel, the sun's radiance integrated over its solid angle.
        pub irradiance: [f32; 3],
        /// Padding.
        pub unused_1: u32,
    }
}

/// Words of a [`SunLight`].
pub const SUN_LIGHT_WORDS: usize = std::mem::size_of::<SunLight>() / 4;

/// Words per [`FieldRecord`].
pub const FIELD_RECORD_WORDS: usize = std::mem::size_of::<FieldRecord>() / 4;

const _: () = {
    assert!(std::mem::size_of::<ItemParams>() == PARAMS_BYTES);
    assert!(std::mem::size_of::<AccumulateBlock>() == PARAMS_BYTES);
    assert!(std::mem::size_of::<ExpBlock>() == PARAMS_BYTES);
    assert!(std::mem::size_of::<FieldsBlock>() == PARAMS_BYTES);
    assert!(std::mem::size_of::<ShadeBlock>() == PARAMS_BYTES);
    assert!(std::mem::size_of::<SunBlock>() == PARAMS_BYTES);
    assert!(FIELD_RECORD_WORDS == 32);
    assert!(SUN_LIGHT_WORDS == 8);
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_tile_each_struct_without_gaps() {
        fn check<T: GpuStruct>() {
            let mut at = 0;
            for f in T::FIELDS {
                assert_eq!(f.offset, at, "{}.{}", T::NAME, f.name);
                at += f.size;
            }
            assert_eq!(at, std::mem::size_of::<T>(), "{}", T::NAME);
        }
        check::<ItemParams>();
        check::<AccumulateBlock>();
        check::<ExpBlock>();
        check::<FieldsBlock>();
        check::<ShadeBlock>();
        check::<SunBlock>();
        check::<FieldRecord>();
        check::<SunLight>();
    }

    #[test]
    fn wgsl_declaration_spells_arrays() {
        let d = FieldRecord::wgsl_declaration();
        assert!(d.contains("struct FieldRecord {"));
        assert!(d.contains("    world_to_object: array<f32, 12>,\n"));
        assert!(d.contains("    object: u32,\n"));
    }
}
