// The viewer's own passes after the pipeline's raster pass (whose shader is gpu-kernels'
// `raster` section): `present` puts the environment behind the part of each pixel no
// triangle covered (the frame is premultiplied by its coverage, in alpha) and tone-maps the
// linear result into the surface; `overlay` blends the text panel over it.
// Both are the host's code in WGSL: `runtime::pipeline::background` (the ray through each
// pixel center), `sh_core::env::LatLongImage::sample` (bilinear, wrapping in phi, clamped in
// theta) and `runtime::image::tone_map` (exposure, Reinhard, sRGB), so the window shows the
// image `prt render` writes.

struct Present {
    inverse_view_projection: mat4x4<f32>,
    exposure: f32,
    // 1: the shader applies the sRGB transfer (a unorm surface); 0: the surface does.
    encode_srgb: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var frame: texture_2d<f32>;
@group(0) @binding(1) var environment: texture_2d<f32>;
@group(0) @binding(2) var<uniform> present: Present;

const PI: f32 = 3.14159265358979;

@vertex
fn fullscreen(@builtin(vertex_index) v: u32) -> @builtin(position) vec4<f32> {
    // One triangle over the whole target.
    let x = f32((v << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(v & 2u) * 2.0 - 1.0;
    return vec4<f32>(x, y, 0.0, 1.0);
}

fn environment_at(d: vec3<f32>) -> vec3<f32> {
    let size = textureDimensions(environment);
    let w = f32(size.x);
    let h = f32(size.y);
    let theta = acos(clamp(d.z, -1.0, 1.0));
    var phi = atan2(d.y, d.x);
    if phi < 0.0 {
        phi = phi + 2.0 * PI;
    }
    let u = phi / (2.0 * PI) * w - 0.5;
    let v = clamp(theta / PI * h - 0.5, 0.0, h - 1.0);
    let u0 = floor(u);
    let v0 = floor(v);
    let fu = u - u0;
    let fv = v - v0;
    let width = i32(size.x);
    let c0 = ((i32(u0) % width) + width) % width;
    let c1 = ((i32(u0) + 1) % width + width) % width;
    let r0 = min(i32(v0), i32(size.y) - 1);
    let r1 = min(i32(v0) + 1, i32(size.y) - 1);
    let a = textureLoad(environment, vec2<i32>(c0, r0), 0).rgb;
    let b = textureLoad(environment, vec2<i32>(c1, r0), 0).rgb;
    let c = textureLoad(environment, vec2<i32>(c0, r1), 0).rgb;
    let e = textureLoad(environment, vec2<i32>(c1, r1), 0).rgb;
    let top = a + (b - a) * fu;
    let bottom = c + (e - c) * fu;
    return top + (bottom - top) * fv;
}

fn unproject(ndc: vec3<f32>) -> vec3<f32> {
    let p = present.inverse_view_projection * vec4<f32>(ndc, 1.0);
    return p.xyz / p.w;
}

fn encode(v: f32) -> f32 {
    let x = max(v, 0.0) * present.exposure;
    let mapped = x / (1.0 + x);
    if present.encode_srgb == 0u {
        return mapped;
    }
    if mapped <= 0.0031308 {
        return 12.92 * mapped;
    }
    return 1.055 * pow(mapped, 1.0 / 2.4) - 0.055;
}

@fragment
fn present_main(@builtin(position) position: vec4<f32>) -> @location(0) vec4<f32> {
    let pixel = vec2<i32>(position.xy);
    let shaded = textureLoad(frame, pixel, 0);
    var rgb = shaded.rgb;
    let behind = 1.0 - shaded.a;
    if behind > 0.0 {
        let size = vec2<f32>(textureDimensions(frame));
        let x = 2.0 * position.x / size.x - 1.0;
        let y = 1.0 - 2.0 * position.y / size.y;
        let near = unproject(vec3<f32>(x, y, 0.0));
        let far = unproject(vec3<f32>(x, y, 1.0));
        let d = far - near;
        let length2 = dot(d, d);
        var dir = vec3<f32>(0.0, 0.0, 1.0);
        if length2 > 0.0 {
            dir = d / sqrt(length2);
        }
        rgb = rgb + behind * environment_at(dir);
    }
    return vec4<f32>(encode(rgb.x), encode(rgb.y), encode(rgb.z), 1.0);
}

struct Overlay {
    // The panel's top-left pixel in the target.
    origin: vec2<i32>,
    _pad: vec2<i32>,
}

@group(0) @binding(0) var panel: texture_2d<f32>;
@group(0) @binding(1) var<uniform> overlay: Overlay;

@fragment
fn overlay_main(@builtin(position) position: vec4<f32>) -> @location(0) vec4<f32> {
    let p = vec2<i32>(position.xy) - overlay.origin;
    let size = vec2<i32>(textureDimensions(panel));
    if p.x < 0 || p.y < 0 || p.x >= size.x || p.y >= size.y {
        discard;
    }
    return textureLoad(panel, p, 0);
}
