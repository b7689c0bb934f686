// The pipelines' kernels in WGSL (semantics and bindings: kernel-contract/src/kernels.rs;
// reference: backend-cpu). gpu-kernels builds one module per kernel and order: a prelude
// (ORDER, N, sh_eval / sh_product / sh_square bound to the order's generated functions from
// sh.wgsl, ZONAL_TO_FULL, the flags and method codes shared with the host, and the kernel's
// `params` block and records, all generated from kernel-contract, and add_rotated_zonal
// written out for the order by gpu-kernels' src/unrolled.rs), the `common` section, and the
// kernel's own sections (`apply_packed` and `zonal_lerp` are sections written out by
// src/unrolled.rs too: as loops over coefficients they index arrays by run-time values,
// which some compilers, llvmpipe's among them, keep out of registers). Sections start with
// a line `//// name`. Every kernel reads `params.items` and runs one invocation per item. Binding names and numbers are the
// contract's: gpu-kernels' naga test checks every declaration below against it.

//// common
const PI: f32 = 3.14159265358979;
const SQRT_4PI: f32 = 3.544907701811032;

fn sh_zero() -> Sh {
    var z: Sh;
    return z;
}

// add_rotated_zonal(zonal, axis, out), in the prelude: generated per order (src/unrolled.rs).

//// bones
// Column-major bone matrix `b` of the `bones` binding times `v`.
fn bone_mul(b: u32, v: vec4<f32>) -> vec3<f32> {
    let o = 16u * b;
    return vec3<f32>(
        bones[o] * v.x + bones[o + 4u] * v.y + bones[o + 8u] * v.z + bones[o + 12u] * v.w,
        bones[o + 1u] * v.x + bones[o + 5u] * v.y + bones[o + 9u] * v.z + bones[o + 13u] * v.w,
        bones[o + 2u] * v.x + bones[o + 6u] * v.y + bones[o + 10u] * v.z + bones[o + 14u] * v.w,
    );
}

//// skin_vertices
@group(0) @binding(0) var<storage, read> rest_points: array<f32>;
@group(0) @binding(1) var<storage, read> rest_normals: array<f32>;
@group(0) @binding(2) var<storage, read> influences: array<u32>;
@group(0) @binding(3) var<storage, read> bones: array<f32>;
@group(0) @binding(4) var<storage, read_write> out_points: array<f32>;
@group(0) @binding(5) var<storage, read_write> out_normals: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= params.items {
        return;
    }
    let i = params.first + id.x;
    let rp = vec4<f32>(rest_points[4u * i], rest_points[4u * i + 1u], rest_points[4u * i + 2u], 1.0);
    let rn = vec4<f32>(rest_normals[4u * i], rest_normals[4u * i + 1u], rest_normals[4u * i + 2u], 0.0);
    var p = vec3<f32>(0.0);
    var n = vec3<f32>(0.0);
    for (var k = 0u; k < 4u; k++) {
        let w = bitcast<f32>(influences[8u * i + 4u + k]);
        if w != 0.0 {
            let b = influences[8u * i + k];
            p += w * bone_mul(b, rp);
            n += w * bone_mul(b, rn);
        }
    }
    let len = sqrt(dot(n, n));
    if len > 0.0 {
        n = n / len;
    } else {
        n = rn.xyz;
    }
    out_points[4u * i] = p.x;
    out_points[4u * i + 1u] = p.y;
    out_points[4u * i + 2u] = p.z;
    out_points[4u * i + 3u] = 0.0;
    out_normals[4u * i] = n.x;
    out_normals[4u * i + 1u] = n.y;
    out_normals[4u * i + 2u] = n.z;
    out_normals[4u * i + 3u] = 0.0;
}

//// skin_spheres
@group(0) @binding(0) var<storage, read> rest_spheres: array<f32>;
@group(0) @binding(1) var<storage, read> influences: array<u32>;
@group(0) @binding(2) var<storage, read> bones: array<f32>;
@group(0) @binding(3) var<storage, read_write> out_spheres: array<f32>;

fn column_scale(b: u32) -> f32 {
    let o = 16u * b;
    let c0 = vec3<f32>(bones[o], bones[o + 1u], bones[o + 2u]);
    let c1 = vec3<f32>(bones[o + 4u], bones[o + 5u], bones[o + 6u]);
    let c2 = vec3<f32>(bones[o + 8u], bones[o + 9u], bones[o + 10u]);
    return (sqrt(dot(c0, c0)) + sqrt(dot(c1, c1)) + sqrt(dot(c2, c2))) / 3.0;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.items {
        return;
    }
    let r = vec4<f32>(rest_spheres[4u * i], rest_spheres[4u * i + 1u], rest_spheres[4u * i + 2u], 1.0);
    var center = vec3<f32>(0.0);
    var scale = 0.0;
    for (var k = 0u; k < 4u; k++) {
        let w = bitcast<f32>(influences[8u * i + 4u + k]);
        if w != 0.0 {
            let b = influences[8u * i + k];
            center += w * bone_mul(b, r);
            scale += w * column_scale(b);
        }
    }
    out_spheres[4u * i] = center.x;
    out_spheres[4u * i + 1u] = center.y;
    out_spheres[4u * i + 2u] = center.z;
    out_spheres[4u * i + 3u] = rest_spheres[4u * i + 3u] * scale;
}

//// bound_clusters
@group(0) @binding(0) var<storage, read> spheres: array<f32>;
@group(0) @binding(1) var<storage, read> clusters: array<u32>;
@group(0) @binding(2) var<storage, read_write> out_bounds: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if k >= params.items {
        return;
    }
    let first = clusters[4u * k];
    let count = clusters[4u * k + 1u];
    var center = vec3<f32>(0.0);
    for (var s = first; s < first + count; s++) {
        center += vec3<f32>(spheres[4u * s], spheres[4u * s + 1u], spheres[4u * s + 2u]);
    }
    center = center / f32(max(count, 1u));
    var radius = 0.0;
    for (var s = first; s < first + count; s++) {
        let d = vec3<f32>(spheres[4u * s], spheres[4u * s + 1u], spheres[4u * s + 2u]) - center;
        radius = max(radius, sqrt(dot(d, d)) + spheres[4u * s + 3u]);
    }
    out_bounds[4u * k] = center.x;
    out_bounds[4u * k + 1u] = center.y;
    out_bounds[4u * k + 2u] = center.z;
    out_bounds[4u * k + 3u] = radius;
}

//// accumulate_log
@group(0) @binding(0) var<storage, read> points: array<f32>;
@group(0) @binding(1) var<storage, read> normals: array<f32>;
@group(0) @binding(2) var<storage, read> vertex_info: array<u32>;
@group(0) @binding(3) var<storage, read> spheres: array<f32>;
@group(0) @binding(4) var<storage, read> clusters: array<u32>;
@group(0) @binding(5) var<storage, read> bounds: array<f32>;
@group(0) @binding(6) var<storage, read_write> out_log: array<f32>;
@group(0) @binding(7) var<storage, read_write> out_stats: array<u32>;
@group(0) @binding(16) var<storage, read> log_table: array<f32>;

const THETA_INTERVALS: f32 = 1024.0;

fn culled(offset: vec3<f32>, dist: f32, r: f32, n: vec3<f32>) -> bool {
    return r < dist * params.min_sin || ((params.options & ACCUMULATE_HORIZON) != 0u && dot(offset, n) < -r);
}

// The receiver's caps: sh-exp's overlap list (sh_exp::overlap), in the same order and with
// the same tests, so every backend drops and merges the same caps. `caps[k]`: axis and
// cos of the half-angle; `cap_sin[k]`: its sin.
var<private> caps: array<vec4<f32>, MERGE_SLOTS>;
var<private> cap_sin: array<f32, MERGE_SLOTS>;
var<private> cap_count: u32;
// Bit k: listed cap k absorbed a cap since its list was last tested pair by pair (while
// offering, or the last pass of settling); nonzero after any absorption (without one,
// settling is a no-op: sh_exp::overlap::CapList). Two caps neither of which changed since
// a test found them apart are apart still, so settling tests only the pairs with a
// modified cap: the same decisions, fewer tests.
var<private> caps_modified: u32;

// What `absorb` returns when no listed cap took the offered one.
const NOT_ABSORBED: u32 = 0xffffffffu;

// Absorbs the cap (axis, cos) `cap` with sin `sin_b` into one of the first `limit` listed
// caps whose bit is set in `near` (sh_exp::overlap::absorb: only + - * / and sqrt, as
// there; the caps left out are apart from it, see `near_caps`); returns the listed cap's
// index, or NOT_ABSORBED.
fn absorb(limit: u32, cap: vec4<f32>, sin_b: f32, near: u32) -> u32 {
    // MERGE_SLOTS is 32: one bit per listed cap, in the order of the list.
    var todo = near;
    if limit < 32u {
        todo &= (1u << limit) - 1u;
    }
    while todo != 0u {
        let k = firstTrailingBit(todo);
        todo &= todo - 1u;
        let held = caps[k];
        let sin_a = cap_sin[k];
        let cos_sep = clamp(held.x * cap.x + held.y * cap.y + held.z * cap.z, -1.0, 1.0);
        let cos_cos = held.w * cap.w;
        let sin_sin = sin_a * sin_b;
        if cos_sep >= cos_cos + sin_sin {
            if sin_b > sin_a {
                caps[k] = cap;
                cap_sin[k] = sin_b;
            }
            return k;
        }
        let cos_sum = cos_cos - sin_sin;
        if params.overlap <= 0.0 || cos_sep <= cos_sum {
            continue;
        }
        let sin_sum = sin_a * cap.w + held.w * sin_b;
        let sin_sep = sqrt(max((1.0 - cos_sep) * (1.0 + cos_sep), 0.0));
        let cos_twice = cos_sep * cos_sum - sin_sep * sin_sum;
        let sin_twice = sin_sep * cos_sum + cos_sep * sin_sum;
        if sin_twice <= 0.0 {
            continue;
        }
        var larger_cos = cap.w;
        var larger_sin = sin_b;
        if sin_a > sin_b {
            larger_cos = held.w;
            larger_sin = sin_a;
        }
        // sh_exp::overlap::merge_clearly_too_large: refused without cos_t and the divisions.
        let a_grow = (1.0 + params.overlap) * larger_sin * larger_sin;
        let q = 1.0 + larger_cos;
        let room = q - a_grow;
        if a_grow < q && (cos_twice + 1.0 + MERGE_TEST_MARGIN) * q * q < 2.0 * room * room {
            continue;
        }
        let cos_t = sqrt(max(0.5 * (1.0 + cos_twice), 0.0));
        let sin_t = sqrt(max(0.5 * (1.0 - cos_twice), 0.0));
        let grown = sin_t * sin_t / (1.0 + cos_t);
        let allowed = (1.0 + params.overlap) * larger_sin * larger_sin / (1.0 + larger_cos);
        if grown > allowed {
            continue;
        }
        let sin_along = sin_t * held.w - cos_t * sin_a;
        let cos_along = cos_t * held.w + sin_t * sin_a;
        let sin_rest = sin_sep * cos_along - cos_sep * sin_along;
        let m = sin_rest * held.xyz + sin_along * cap.xyz;
        let norm = sqrt(dot(m, m));
        var axis = held.xyz;
        if norm > 1e-12 {
            axis = m / norm;
        }
        caps[k] = vec4<f32>(axis, cos_t);
        cap_sin[k] = sin_t;
        return k;
    }
    return NOT_ABSORBED;
}

// Merges the listed caps among themselves until the count stops falling (in place). Each
// cap is tested against the kept caps before it only where one of the two was modified
// (`caps_modified`): the caps kept before it are a subset of those kept or listed before it
// when it was last tested, and those pairs were found apart.
fn settle_caps() {
    loop {
        if caps_modified == 0u {
            return;
        }
        let before = cap_count;
        let modified_before = caps_modified;
        // Bit j: kept cap j was modified before this pass / in it.
        var kept_modified_before = 0u;
        var kept_modified_now = 0u;
        var kept = 0u;
        for (var read = 0u; read < before; read++) {
            let cap = caps[read];
            let sin_b = cap_sin[read];
            let read_modified = (modified_before >> read) & 1u;
            var tested = kept_modified_before | kept_modified_now;
            if read_modified != 0u {
                tested = 0xffffffffu;
            }
            let into = absorb(kept, cap, sin_b, tested);
            if into == NOT_ABSORBED {
                caps[kept] = cap;
                cap_sin[kept] = sin_b;
                kept_modified_before |= read_modified << kept;
                kept += 1u;
            } else {
                kept_modified_now |= 1u << into;
            }
        }
        cap_count = kept;
        caps_modified = kept_modified_now;
        if kept == before {
            return;
        }
    }
}

fn add_cap_log(axis: vec3<f32>, theta: f32, out: ptr<function, Sh>) {
    let x = min(max(theta * (THETA_INTERVALS / (PI / 2.0)), 0.0), THETA_INTERVALS);
    let k = min(u32(x), 1023u);
    let t = x - f32(k);
    add_rotated_zonal(zonal_lerp(k, t), axis, out);
}

// The listed caps that may touch a cap inside the bound cap (axis, cos) `bound` with sin
// `sin_b`, as bits: those apart from it by more than BOUND_MARGIN are left out (every cap
// within the bound is apart from them: sh_exp::overlap::BOUND_MARGIN), caps listed later
// are in.
fn near_caps(bound: vec4<f32>, sin_b: f32) -> u32 {
    var near = 0xffffffffu;
    for (var k = 0u; k < cap_count; k++) {
        let held = caps[k];
        let cos_sep = clamp(held.x * bound.x + held.y * bound.y + held.z * bound.z, -1.0, 1.0);
        let cos_sum = held.w * bound.w - cap_sin[k] * sin_b;
        if cos_sep + BOUND_MARGIN < cos_sum {
            near &= ~(1u << k);
        }
    }
    return near;
}

// A sphere's cap seen from a point outside it (sh_exp::overlap::Cap::of_sphere): axis and
// cos of the half-angle, and its sin.
struct SphereCap {
    cap: vec4<f32>,
    sin: f32,
}

fn sphere_cap(offset: vec3<f32>, dist: f32, radius: f32) -> SphereCap {
    let inv = 1.0 / dist;
    let sin_t = min(radius * inv, 1.0);
    let cos_t = sqrt(max((1.0 - sin_t) * (1.0 + sin_t), 0.0));
    return SphereCap(vec4<f32>(offset * inv, cos_t), sin_t);
}

// One sphere at a receiver (sh_exp::spheres::offer_sphere), tested against the listed caps
// of `near`.
fn offer_sphere(offset: vec3<f32>, dist: f32, radius: f32, near: u32, out: ptr<function, Sh>) {
    if radius <= 0.0 {
        return;
    }
    if dist < radius {
        (*out)[0] += params.inside_dc;
        return;
    }
    let sphere = sphere_cap(offset, dist, radius);
    if params.overlap >= 0.0 {
        let into = absorb(cap_count, sphere.cap, sphere.sin, near);
        if into != NOT_ABSORBED {
            caps_modified |= 1u << into;
            return;
        }
        // The list's capacity (sh_exp::overlap::CapList::with_capacity), at most MERGE_SLOTS.
        if cap_count < (params.options >> ACCUMULATE_SLOTS_SHIFT) {
            caps[cap_count] = sphere.cap;
            cap_sin[cap_count] = sphere.sin;
            cap_count += 1u;
            return;
        }
    }
    add_cap_log(sphere.cap.xyz, atan2(sphere.sin, sphere.cap.w), out);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.items {
        return;
    }
    var out = sh_zero();
    var accumulated = 0u;
    var skipped = 0u;
    let object = vertex_info[2u * i];
    let flags = vertex_info[2u * i + 1u];
    if (flags & FLAG_RECEIVER) != 0u {
        let p = vec3<f32>(points[4u * i], points[4u * i + 1u], points[4u * i + 2u]);
        let n = vec3<f32>(normals[4u * i], normals[4u * i + 1u], normals[4u * i + 2u]);
        for (var c = 0u; c < params.clusters; c++) {
            let first = clusters[4u * c];
            let count = clusters[4u * c + 1u];
            let own = clusters[4u * c + 2u] == object;
            if own && (flags & FLAG_SELF_SHADOW) == 0u {
                skipped += count;
                continue;
            }
            let bc = vec3<f32>(bounds[4u * c], bounds[4u * c + 1u], bounds[4u * c + 2u]);
            let boffset = bc - p;
            let bdist = sqrt(dot(boffset, boffset));
            let bradius = bounds[4u * c + 3u];
            if bdist > bradius && culled(boffset, bdist, bradius, n) {
                skipped += count;
                continue;
            }
            // Level of detail: a far cluster stands for its proxy sphere (the bound's center,
            // `proxy scale x first sphere's radius`, at most the bound's), one pair; its
            // other spheres count as culled.
            let scale = bitcast<f32>(clusters[4u * c + 3u]);
            if count > 1u && scale > 0.0 && bradius < bdist * params.lod_sin {
                let r = min(scale * spheres[4u * first + 3u], bradius);
                if culled(boffset, bdist, r, n) {
                    skipped += count;
                } else {
                    offer_sphere(boffset, bdist, r, 0xffffffffu, &out);
                    accumulated += 1u;
                    skipped += count - 1u;
                }
                continue;
            }
            // A cluster of several spheres outside the receiver's reach tests the listed
            // caps against its bound once; its spheres skip the caps apart from it.
            var near = 0xffffffffu;
            if params.overlap >= 0.0 && count > 1u && cap_count > 0u && bradius < bdist {
                let bound = sphere_cap(boffset, bdist, bradius);
                near = near_caps(bound.cap, bound.sin);
            }
            for (var s = first; s < first + count; s++) {
                let offset = vec3<f32>(spheres[4u * s], spheres[4u * s + 1u], spheres[4u * s + 2u]) - p;
                let dist = sqrt(dot(offset, offset));
                let r = spheres[4u * s + 3u];
                if culled(offset, dist, r, n) || (own && dist < (1.0 + params.self_margin) * r) {
                    skipped += 1u;
                    continue;
                }
                offer_sphere(offset, dist, r, near, &out);
                accumulated += 1u;
            }
        }
        settle_caps();
        for (var k = 0u; k < cap_count; k++) {
            add_cap_log(caps[k].xyz, atan2(cap_sin[k], caps[k].w), &out);
        }
    }
    for (var k = 0u; k < N; k++) {
        out_log[N * i + k] = out[k];
    }
    out_stats[2u * i] = accumulated;
    out_stats[2u * i + 1u] = skipped;
}

//// exp
@group(0) @binding(0) var<storage, read> log_visibility: array<f32>;
@group(0) @binding(1) var<storage, read_write> out_visibility: array<f32>;
// OL_ENTRIES a values, then OL_ENTRIES b values.
@group(0) @binding(17) var<storage, read> ol_table: array<f32>;

const OL_ENTRIES: u32 = 64u;
const OL_MAX_NORM: f32 = 8.0;

fn ol(hat: Sh, norm: f32) -> Sh {
    let x = min(max(norm * (f32(OL_ENTRIES - 1u) / OL_MAX_NORM), 0.0), f32(OL_ENTRIES - 1u));
    let k = min(u32(x), OL_ENTRIES - 2u);
    let t = x - f32(k);
    let a = ol_table[k] + t * (ol_table[k + 1u] - ol_table[k]);
    let b = ol_table[OL_ENTRIES + k] + t * (ol_table[OL_ENTRIES + k + 1u] - ol_table[OL_ENTRIES + k]);
    var out: Sh;
    for (var i = 0u; i < N; i++) {
        out[i] = b * hat[i];
    }
    out[0] = a * SQRT_4PI;
    return out;
}

// 1 + hat (1 + hat/2 (1 + hat/3 (...))) with `terms` products.
fn series(hat: Sh, terms: u32) -> Sh {
    var out = sh_zero();
    out[0] = SQRT_4PI;
    for (var k = terms; k >= 1u; k--) {
        let tmp = sh_product(hat, out);
        let inv = 1.0 / f32(k);
        for (var i = 0u; i < N; i++) {
            out[i] = tmp[i] * inv;
        }
        out[0] += SQRT_4PI;
    }
    return out;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.items {
        return;
    }
    var hat: Sh;
    var norm2 = 0.0;
    for (var k = 1u; k < N; k++) {
        hat[k] = log_visibility[N * i + k];
        norm2 += hat[k] * hat[k];
    }
    let dc = exp(log_visibility[N * i] * (1.0 / SQRT_4PI));
    var norm = sqrt(norm2);
    var out: Sh;
    if params.method == EXP_OL {
        out = ol(hat, norm);
    } else {
        let limit = select(1.0, params.hyb_threshold, params.method == EXP_HYB);
        var k = 0u;
        while norm > limit && k < 64u {
            norm *= 0.5;
            k++;
        }
        if k > 0u {
            let scale = exp2(-f32(k));
            for (var j = 0u; j < N; j++) {
                hat[j] *= scale;
            }
        }
        if params.method == EXP_HYB {
            out = ol(hat, norm);
        } else {
            out = series(hat, params.ps_terms);
        }
        for (var s = 0u; s < k; s++) {
            out = sh_square(out);
        }
    }
    for (var j = 0u; j < N; j++) {
        out_visibility[N * i + j] = out[j] * dc;
    }
}

//// field
// Field record `r` (kernel-contract's FieldRecord) at world point `p`, turned to the world.
fn field_world_value(r: u32, p: vec3<f32>) -> Sh {
    let m = records[r].world_to_object;
    let q = vec3<f32>(
        m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3],
        m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
        m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11],
    );
    let local = shell_lookup(r, q);
    return apply_packed(records[r].rotation_offset, local);
}

// The record's outermost shell radius in the world.
fn field_outer(r: u32) -> f32 {
    return records[r].last_radius * records[r].world_scale;
}

// The face and continuous texel coordinates of a direction (sh-core's cube convention).
fn direction_texel(d: vec3<f32>, size: u32) -> vec3<f32> {
    let a = abs(d);
    var face = 0u;
    var s = 0.0;
    var t = 0.0;
    if a.x >= a.y && a.x >= a.z {
        if d.x > 0.0 {
            face = 0u; s = -d.z / a.x; t = -d.y / a.x;
        } else {
            face = 1u; s = d.z / a.x; t = -d.y / a.x;
        }
    } else if a.y >= a.z {
        if d.y > 0.0 {
            face = 2u; s = d.x / a.y; t = d.z / a.y;
        } else {
            face = 3u; s = d.x / a.y; t = -d.z / a.y;
        }
    } else if d.z > 0.0 {
        face = 4u; s = d.x / a.z; t = -d.y / a.z;
    } else {
        face = 5u; s = -d.x / a.z; t = -d.y / a.z;
    }
    let fs = f32(size);
    let u = clamp((s + 1.0) / 2.0 * fs - 0.5, 0.0, fs - 1.0);
    let v = clamp((t + 1.0) / 2.0 * fs - 0.5, 0.0, fs - 1.0);
    return vec3<f32>(f32(face), u, v);
}

fn shell_lookup(r: u32, q: vec3<f32>) -> Sh {
    let c = records[r].field_center;
    let center = vec3<f32>(c[0], c[1], c[2]);
    let first = records[r].first_radius;
    let last = records[r].last_radius;
    let shells = records[r].shells;
    let size = records[r].face;
    let base = records[r].ocv_offset;
    let offset = q - center;
    let dist = sqrt(dot(offset, offset));
    var dir = vec3<f32>(0.0, 0.0, 1.0);
    if dist > 0.0 {
        dir = offset / dist;
    }
    var x = 0.0;
    if dist >= last {
        x = f32(shells - 1u);
    } else if dist > first {
        x = log(dist / first) / log(last / first) * f32(shells - 1u);
    }
    let k = min(u32(x), shells - 2u);
    let wk = x - f32(k);
    let fuv = direction_texel(dir, size);
    let face = u32(fuv.x);
    let i = min(u32(fuv.y), size - 1u);
    let j = min(u32(fuv.z), size - 1u);
    let i1 = min(i + 1u, size - 1u);
    let j1 = min(j + 1u, size - 1u);
    let fu = fuv.y - f32(i);
    let fv = fuv.z - f32(j);
    var out = sh_zero();
    for (var sh = 0u; sh < 2u; sh++) {
        let shell = k + sh;
        let ws = select(1.0 - wk, wk, sh == 1u);
        var ii = array<u32, 4>(i, i1, i, i1);
        var jj = array<u32, 4>(j, j, j1, j1);
        var ww = array<f32, 4>((1.0 - fu) * (1.0 - fv), fu * (1.0 - fv), (1.0 - fu) * fv, fu * fv);
        for (var c = 0u; c < 4u; c++) {
            let weight = ws * ww[c];
            if weight == 0.0 {
                continue;
            }
            let texel = ((shell * 6u + face) * size + jj[c]) * size + ii[c];
            // Whole vec4 reads (the contract's padded stride): on llvmpipe a load whose
            // address differs between invocations runs as a loop over the lanes.
            let at = (base + texel * SAMPLE_STRIDE) / 4u;
            for (var q = 0u; q < N / 4u; q++) {
                let s4 = samples[at + q];
                out[4u * q] += weight * s4.x;
                out[4u * q + 1u] += weight * s4.y;
                out[4u * q + 2u] += weight * s4.z;
                out[4u * q + 3u] += weight * s4.w;
            }
            if N % 4u != 0u {
                let s4 = samples[at + N / 4u];
                for (var m = 4u * (N / 4u); m < N; m++) {
                    out[m] += weight * s4[m % 4u];
                }
            }
        }
    }
    return out;
}

// Distance to the record's bound and whether the bound is below the horizon.
fn reach(r: u32, p: vec3<f32>, n: vec3<f32>) -> vec2<f32> {
    let c = records[r].bound_center;
    let d = vec3<f32>(c[0], c[1], c[2]) - p;
    let below = dot(d, n) < -records[r].bound_radius;
    return vec2<f32>(sqrt(dot(d, d)), select(0.0, 1.0, below));
}

//// multiply_fields
@group(0) @binding(0) var<storage, read> points: array<f32>;
@group(0) @binding(1) var<storage, read> normals: array<f32>;
@group(0) @binding(2) var<storage, read> vertex_info: array<u32>;
@group(0) @binding(3) var<storage, read> visibility: array<f32>;
@group(0) @binding(4) var<storage, read> records: array<FieldRecord>;
@group(0) @binding(5) var<storage, read> samples: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> rotations: array<f32>;
@group(0) @binding(7) var<storage, read_write> out_visibility: array<f32>;
@group(0) @binding(8) var<storage, read_write> out_stats: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.items {
        return;
    }
    var v: Sh;
    for (var k = 0u; k < N; k++) {
        v[k] = visibility[N * i + k];
    }
    var multiplied = 0u;
    var skipped = 0u;
    let object = vertex_info[2u * i];
    if (vertex_info[2u * i + 1u] & FLAG_RECEIVER) != 0u {
        let p = vec3<f32>(points[4u * i], points[4u * i + 1u], points[4u * i + 2u]);
        let n = vec3<f32>(normals[4u * i], normals[4u * i + 1u], normals[4u * i + 2u]);
        for (var r = 0u; r < params.records; r++) {
            if records[r].object == object {
                continue;
            }
            let reached = reach(r, p, n);
            if reached.x > field_outer(r) || reached.y > 0.5 {
                skipped += 1u;
                continue;
            }
            v = sh_product(v, field_world_value(r, p));
            multiplied += 1u;
        }
    }
    for (var k = 0u; k < N; k++) {
        out_visibility[N * i + k] = v[k];
    }
    out_stats[2u * i] = multiplied;
    out_stats[2u * i + 1u] = skipped;
}

//// gather_sources
@group(0) @binding(0) var<storage, read> points: array<f32>;
@group(0) @binding(1) var<storage, read> normals: array<f32>;
@group(0) @binding(2) var<storage, read> vertex_info: array<u32>;
@group(0) @binding(3) var<storage, read> records: array<FieldRecord>;
@group(0) @binding(4) var<storage, read> samples: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> rotations: array<f32>;
@group(0) @binding(6) var<storage, read_write> out_vertex_light: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.items {
        return;
    }
    var light: array<Sh, 3>;
    let object = vertex_info[2u * i];
    if (vertex_info[2u * i + 1u] & FLAG_EMISSIVE) == 0u {
        let p = vec3<f32>(points[4u * i], points[4u * i + 1u], points[4u * i + 2u]);
        let n = vec3<f32>(normals[4u * i], normals[4u * i + 1u], normals[4u * i + 2u]);
        for (var r = 0u; r < params.records; r++) {
            let reached = reach(r, p, n);
            if records[r].object == object || reached.y > 0.5 {
                continue;
            }
            let world = field_world_value(r, p);
            let outer = field_outer(r);
            var falloff = 1.0;
            if reached.x > outer {
                falloff = (outer / reached.x) * (outer / reached.x);
            }
            for (var c = 0u; c < 3u; c++) {
                let scale = falloff * records[r].radiance[c];
                for (var k = 0u; k < N; k++) {
                    light[c][k] += scale * world[k];
                }
            }
        }
    }
    for (var c = 0u; c < 3u; c++) {
        for (var k = 0u; k < N; k++) {
            out_vertex_light[(3u * i + c) * N + k] = light[c][k];
        }
    }
}

//// turn_transfer
@group(0) @binding(0) var<storage, read> transfer: array<f32>;
@group(0) @binding(1) var<storage, read> transfer_rotation: array<u32>;
@group(0) @binding(2) var<storage, read> rotations: array<f32>;
@group(0) @binding(3) var<storage, read_write> out_world_transfer: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.items {
        return;
    }
    let slot = transfer_rotation[i];
    var world = sh_zero();
    if slot != 0xffffffffu {
        var t: Sh;
        for (var k = 0u; k < N; k++) {
            t[k] = transfer[N * i + k];
        }
        world = apply_packed(slot, t);
    }
    for (var k = 0u; k < N; k++) {
        out_world_transfer[N * i + k] = world[k];
    }
}

//// sun_visibility
@group(0) @binding(0) var<storage, read> points: array<f32>;
@group(0) @binding(1) var<storage, read> normals: array<f32>;
@group(0) @binding(2) var<storage, read> vertex_info: array<u32>;
@group(0) @binding(3) var<storage, read> spheres: array<f32>;
@group(0) @binding(4) var<storage, read> clusters: array<u32>;
@group(0) @binding(5) var<storage, read> bounds: array<f32>;
@group(0) @binding(6) var<storage, read> sun: array<SunLight>;
@group(0) @binding(7) var<storage, read_write> out_sun_visibility: array<f32>;

// `phi - sin(phi) cos(phi)`, by its series below 0.25 (backend-cpu's sun.rs: `segment`).
fn segment(phi: f32) -> f32 {
    if phi < 0.25 {
        let p2 = phi * phi;
        return phi * p2 * (2.0 / 3.0 - p2 * (2.0 / 15.0 - p2 * (4.0 / 315.0)));
    }
    return phi - sin(phi) * cos(phi);
}

// The fraction of the sun's disc of angular radius `delta` inside a cap given by
// `tan(alpha)` and `gap = gamma - alpha` (backend-cpu's sun.rs: `disc_coverage`).
fn disc_coverage(delta: f32, tan_alpha: f32, gap: f32) -> f32 {
    if gap >= delta {
        return 0.0;
    }
    if gap <= -delta {
        return 1.0;
    }
    let radius = min(tan_alpha, FLAT_EDGE_RADIUS);
    let distance = gap + radius;
    if radius <= delta && distance <= delta - radius {
        let ratio = radius / delta;
        return ratio * ratio;
    }
    let x = (gap * (gap + 2.0 * radius) + delta * delta) / (2.0 * distance);
    let half_chord = sqrt(max((delta - x) * (delta + x), 0.0));
    let phi_sun = atan2(half_chord, x);
    let phi_cap = atan2(half_chord, distance - x);
    let ratio = radius / delta;
    return clamp((segment(phi_sun) + ratio * ratio * segment(phi_cap)) * (1.0 / PI), 0.0, 1.0);
}

// The angle between the unit `s` and `offset`.
fn angle_to(s: vec3<f32>, offset: vec3<f32>) -> f32 {
    return atan2(length(cross(s, offset)), dot(s, offset));
}

// Whether the cap of a sphere of radius `r` at `offset` (squared length `d2`) stays the sun's
// radius or more from `s`, without a square root (backend-cpu's sun.rs: `apart`).
fn apart(s: vec3<f32>, offset: vec3<f32>, d2: f32, r: f32, sin_delta: f32, cos2_delta: f32) -> bool {
    let near = dot(s, offset) + r * sin_delta;
    return near <= 0.0 || near * near <= (d2 - r * r) * cos2_delta;
}

// kernel_contract::kernels::sun_tangents.
fn sun_tangents(s: vec3<f32>) -> array<vec3<f32>, 2> {
    var a = vec3<f32>(0.0, 0.0, 1.0);
    if abs(s.z) >= 0.9 {
        a = vec3<f32>(1.0, 0.0, 0.0);
    }
    let t1 = normalize(cross(s, a));
    return array<vec3<f32>, 2>(t1, cross(s, t1));
}

// The disc's points (delta q_k) inside the circle of radius `min(tan_alpha, FLAT_EDGE_RADIUS)`
// whose edge lies `gap` from the disc's center toward `offset`, as a mask (backend-cpu's
// sun.rs: `Disc::mask`).
fn disc_mask(tangents: array<vec3<f32>, 2>, delta: f32, offset: vec3<f32>, tan_alpha: f32, gap: f32) -> u32 {
    let radius = min(tan_alpha, FLAT_EDGE_RADIUS);
    var e = vec2<f32>(dot(offset, tangents[0]), dot(offset, tangents[1]));
    let size = length(e);
    if size > 0.0 {
        e = e / size;
    } else {
        e = vec2<f32>(1.0, 0.0);
    }
    let distance = gap + radius;
    let offset_term = gap * (gap + 2.0 * radius);
    var mask = 0u;
    for (var k = 0u; k < SUN_DISC_SAMPLES; k++) {
        let q = delta * SUN_DISC_POINTS[k];
        if q.x * q.x + q.y * q.y - 2.0 * distance * (q.x * e.x + q.y * e.y) + offset_term < 0.0 {
            mask |= 1u << k;
        }
    }
    return mask;
}

fn sun_visible(i: u32) -> f32 {
    let object = vertex_info[2u * i];
    let flags = vertex_info[2u * i + 1u];
    let s = vec3<f32>(sun[0].direction[0], sun[0].direction[1], sun[0].direction[2]);
    let irradiance = vec3<f32>(sun[0].irradiance[0], sun[0].irradiance[1], sun[0].irradiance[2]);
    let p = vec3<f32>(points[4u * i], points[4u * i + 1u], points[4u * i + 2u]);
    let n = vec3<f32>(normals[4u * i], normals[4u * i + 1u], normals[4u * i + 2u]);
    if (flags & FLAG_RECEIVER) == 0u || all(irradiance == vec3<f32>(0.0)) || dot(n, s) <= 0.0 {
        return 1.0;
    }
    let delta = sun[0].angular_radius;
    let sin_delta = sin(delta);
    let cos2_delta = cos(delta) * cos(delta);
    let own_spheres = (flags & FLAG_SELF_SHADOW) != 0u && (flags & FLAG_BAKED_TRANSFER) == 0u;
    let tangents = sun_tangents(s);
    // The product of `1 - coverage`, and for the union the covering spheres' count, their
    // coverages' sum, their masks' OR and their bit counts' sum.
    var visible = 1.0;
    var covering = 0u;
    var coverage_sum = 0.0;
    var covered_union = 0u;
    var bits = 0u;
    for (var c = 0u; c < params.clusters; c++) {
        let first = clusters[4u * c];
        let count = clusters[4u * c + 1u];
        let own = clusters[4u * c + 2u] == object;
        if own && !own_spheres {
            continue;
        }
        let boffset = vec3<f32>(bounds[4u * c], bounds[4u * c + 1u], bounds[4u * c + 2u]) - p;
        let bd2 = dot(boffset, boffset);
        let bradius = bounds[4u * c + 3u];
        if bd2 > bradius * bradius && apart(s, boffset, bd2, bradius, sin_delta, cos2_delta) {
            continue;
        }
        for (var k = first; k < first + count; k++) {
            let offset = vec3<f32>(spheres[4u * k], spheres[4u * k + 1u], spheres[4u * k + 2u]) - p;
            let d2 = dot(offset, offset);
            let r = spheres[4u * k + 3u];
            let margin = (1.0 + params.self_margin) * r;
            if own && d2 < margin * margin {
                continue;
            }
            if d2 <= r * r {
                return 0.0;
            }
            if apart(s, offset, d2, r, sin_delta, cos2_delta) {
                continue;
            }
            let dist = sqrt(d2);
            let leg = sqrt((dist - r) * (dist + r));
            let tan_alpha = r / leg;
            let gap = angle_to(s, offset) - atan2(r, leg);
            var covered = 0.0;
            if delta < POINT_SUN {
                covered = select(0.0, 1.0, gap < 0.0);
            } else {
                covered = disc_coverage(delta, tan_alpha, gap);
            }
            visible *= 1.0 - covered;
            if covered > 0.0 && delta >= POINT_SUN {
                let mask = disc_mask(tangents, delta, offset, tan_alpha, gap);
                covering += 1u;
                coverage_sum += covered;
                covered_union |= mask;
                bits += countOneBits(mask);
            }
        }
    }
    if covering < 2u || bits == 0u || visible == 0.0 {
        return visible;
    }
    let share = f32(countOneBits(covered_union)) / f32(bits);
    return 1.0 - min(coverage_sum * share, 1.0);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.items {
        return;
    }
    out_sun_visibility[i] = sun_visible(i);
}

//// shade
@group(0) @binding(0) var<storage, read> visibility: array<f32>;
@group(0) @binding(1) var<storage, read> normals: array<f32>;
@group(0) @binding(2) var<storage, read> albedo: array<f32>;
@group(0) @binding(3) var<storage, read> light: array<f32>;
@group(0) @binding(4) var<storage, read> sun: array<SunLight>;
@group(0) @binding(5) var<storage, read> vertex_light: array<f32>;
@group(0) @binding(6) var<storage, read> emission: array<f32>;
@group(0) @binding(7) var<storage, read> vertex_info: array<u32>;
@group(0) @binding(8) var<storage, read> world_transfer: array<f32>;
@group(0) @binding(9) var<storage, read> sun_visibility: array<f32>;
@group(0) @binding(10) var<storage, read_write> out_radiance: array<f32>;
@group(0) @binding(11) var<storage, read_write> out_clamped: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.items {
        return;
    }
    let n = vec3<f32>(normals[4u * i], normals[4u * i + 1u], normals[4u * i + 2u]);
    var lobe = sh_zero();
    add_rotated_zonal(CLAMPED_COSINE, n, &lobe);
    var cosine = lobe;
    let baked = (params.options & SHADE_TRANSFER) != 0u && (vertex_info[2u * i + 1u] & FLAG_BAKED_TRANSFER) != 0u;
    if baked {
        for (var k = 0u; k < N; k++) {
            cosine[k] = world_transfer[N * i + k];
        }
    }
    var v: Sh;
    for (var k = 0u; k < N; k++) {
        v[k] = visibility[N * i + k];
    }
    // The visibility window on the product's visibility (the sun reads `v` unwindowed).
    var window = array<f32, 6>(
        1.0, params.window_1, params.window_2, params.window_3, params.window_4, params.window_5,
    );
    var windowed = v;
    for (var l = 1u; l < ORDER; l++) {
        for (var k = l * l; k < (l + 1u) * (l + 1u); k++) {
            windowed[k] = v[k] * window[l];
        }
    }
    let weighted = sh_product(windowed, cosine);
    // The sun: the visibility toward it times the cosine (or the baked transfer) toward it.
    let s = vec3<f32>(sun[0].direction[0], sun[0].direction[1], sun[0].direction[2]);
    let irradiance = vec3<f32>(sun[0].irradiance[0], sun[0].irradiance[1], sun[0].irradiance[2]);
    let has_sun = any(irradiance != vec3<f32>(0.0));
    var sun_shadowed = 0.0;
    var sun_cosine = 0.0;
    if has_sun {
        let basis = sh_eval(s);
        sun_cosine = max(n.x * s.x + n.y * s.y + n.z * s.z, 0.0);
        var visible = 0.0;
        var facing = 0.0;
        for (var k = 0u; k < N; k++) {
            visible += v[k] * basis[k];
            facing += cosine[k] * basis[k];
        }
        if !baked {
            facing = sun_cosine;
        }
        visible = clamp(visible, 0.0, 1.0);
        if (params.options & SHADE_SUN_VISIBILITY) != 0u {
            visible = sun_visibility[i];
        }
        sun_shadowed = visible * min(max(facing, 0.0), sun_cosine);
    }
    var rgb = vec3<f32>(0.0);
    var largest_move = 0.0;
    for (var c = 0u; c < 3u; c++) {
        var incident = 0.0;
        var unshadowed = 0.0;
        for (var k = 0u; k < N; k++) {
            incident += light[c * N + k] * weighted[k];
            unshadowed += light[c * N + k] * lobe[k];
        }
        if (params.options & SHADE_LOCAL_LIGHTS) != 0u {
            for (var k = 0u; k < N; k++) {
                incident += vertex_light[(3u * i + c) * N + k] * weighted[k];
                unshadowed += vertex_light[(3u * i + c) * N + k] * lobe[k];
            }
        }
        incident += irradiance[c] * sun_shadowed;
        unshadowed += irradiance[c] * sun_cosine;
        let scale = albedo[4u * i + c] * (1.0 / PI);
        let value = scale * incident;
        let bound = scale * unshadowed;
        let kept = clamp(value, 0.0, max(bound, 0.0));
        let moved = abs(kept - value);
        let floor = max(abs(bound), 1e-3);
        if moved > CLAMP_TOLERANCE * floor {
            largest_move = max(largest_move, moved / floor);
        }
        rgb[c] = kept;
    }
    if (params.options & SHADE_LOCAL_LIGHTS) != 0u {
        let e = vec3<f32>(emission[4u * i], emission[4u * i + 1u], emission[4u * i + 2u]);
        if e.x > 0.0 || e.y > 0.0 || e.z > 0.0 {
            rgb = e;
            largest_move = 0.0;
        }
    }
    out_clamped[i] = bitcast<u32>(largest_move);
    out_radiance[4u * i] = rgb.x;
    out_radiance[4u * i + 1u] = rgb.y;
    out_radiance[4u * i + 2u] = rgb.z;
    out_radiance[4u * i + 3u] = 0.0;
}

//// raster
struct Camera {
    view_projection: mat4x4<f32>,
}
@group(0) @binding(0) var<storage, read> positions: array<f32>;
@group(0) @binding(1) var<storage, read> colors: array<f32>;
@group(0) @binding(2) var<uniform> camera: Camera;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec3<f32>,
}

@vertex
fn vertex_main(@builtin(vertex_index) v: u32) -> VertexOut {
    let m = camera.view_projection;
    let p = vec4<f32>(positions[4u * v], positions[4u * v + 1u], positions[4u * v + 2u], 1.0);
    var out: VertexOut;
    out.clip = m * p;
    out.color = vec3<f32>(colors[4u * v], colors[4u * v + 1u], colors[4u * v + 2u]);
    return out;
}

@fragment
fn fragment_main(in: VertexOut) -> @location(0) vec4<f32> {
    return vec4<f32>(in.color, 1.0);
}
