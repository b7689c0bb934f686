//! The lane arithmetic ([`LaneMath`]): every operation of the AVX2 and AVX-512 registers lane
//! for lane the scalar one, bit for bit, NaNs and signed zeros included (the kernels' decisions rest on it).

use sh_core::lanes::{Isa, LaneMath, Lanes, Portable};

/// Values that tell the operations apart: signed zeros, NaN, infinities, tiny and ordinary.
const SPECIAL: [f32; 12] = [
    0.0,
    -0.0,
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    1.0,
    -1.0,
    f32::MIN_POSITIVE,
    2.5,
    -3.75,
    0.414_213_57,
    1e-30,
];

/// Every pair of special values, `N` lanes at a time, through `m` and through scalars.
fn check<const N: usize, M: LaneMath<N>>(m: M) {
    let bits = |v: Lanes<N>| v.0.map(f32::to_bits);
    let pairs: Vec<(f32, f32)> = SPECIAL
        .iter()
        .flat_map(|&a| SPECIAL.iter().map(move |&b| (a, b)))
        .collect();
    for chunk in pairs.chunks(N) {
        let a = Lanes::<N>::from_fn(|k| chunk.get(k).map_or(0.5, |p| p.0));
        let b = Lanes::<N>::from_fn(|k| chunk.get(k).map_or(-0.5, |p| p.1));
        let (va, vb) = (m.load(a), m.load(b));
        let lane = |f: fn(f32, f32) -> f32| Lanes::<N>::from_fn(|k| f(a.0[k], b.0[k]));
        assert_eq!(bits(m.store(va + vb)), bits(lane(|x, y| x + y)));
        assert_eq!(bits(m.store(va - vb)), bits(lane(|x, y| x - y)));
        assert_eq!(bits(m.store(va * vb)), bits(lane(|x, y| x * y)));
        assert_eq!(bits(m.store(va / vb)), bits(lane(|x, y| x / y)));
        assert_eq!(bits(m.store(-va)), bits(lane(|x, _| -x)));
        assert_eq!(
            bits(m.store(m.min(va, vb))),
            bits(lane(f32::min)),
            "min {a:?} {b:?}"
        );
        assert_eq!(
            bits(m.store(m.max(va, vb))),
            bits(lane(f32::max)),
            "max {a:?} {b:?}"
        );
        for (lo, hi) in [(-1.0f32, 1.0f32), (0.5, 2.5), (-3.75, -1.0), (1.0, 1.0)] {
            assert_eq!(
                bits(m.store(m.clamp(va, lo, hi))),
                bits(Lanes::<N>::from_fn(|k| a.0[k].max(lo).min(hi))),
                "clamp {a:?} to [{lo}, {hi}]"
            );
        }
        assert_eq!(bits(m.store(m.sqrt(va))), bits(lane(|x, _| x.sqrt())));
        assert_eq!(bits(m.store(m.trunc(va))), bits(lane(|x, _| x.trunc())));
        let mask = |f: fn(f32, f32) -> bool| {
            (0..N).fold(0u64, |bits, k| bits | u64::from(f(a.0[k], b.0[k])) << k)
        };
        assert_eq!(m.lt(va, vb), mask(|x, y| x < y));
        assert_eq!(m.le(va, vb), mask(|x, y| x <= y));
        let picked = Lanes::<N>::from_fn(|k| if a.0[k] < b.0[k] { a.0[k] } else { -b.0[k] });
        assert_eq!(
            bits(m.store(m.select_lt(va, vb, va, -vb))),
            bits(picked),
            "select_lt {a:?} {b:?}"
        );
        let every = u64::MAX >> (64 - N);
        for select in [0u64, every, 0b1010_0110_1100_0101 & every, 1] {
            let want = Lanes::<N>::from_fn(|k| if select >> k & 1 != 0 { a.0[k] } else { b.0[k] });
            assert_eq!(bits(m.store(m.select(select, va, vb))), bits(want));
        }
    }
    // The quadrant arc tangent: as `Lanes` computes it.
    let y = Lanes::<N>::from_fn(|k| [0.0, 0.1, 0.5, 1.0, 2.0, 1e-20, 0.3, 7.0][k % 8]);
    let x = Lanes::<N>::from_fn(|k| [1.0, 1.0, 0.4, 1.0, 0.0, 1.0, 0.3, 1e-3][(k + k / 8) % 8]);
    assert_eq!(
        bits(m.store(m.atan2_first_quadrant(m.load(y), m.load(x)))),
        bits(Lanes::atan2_first_quadrant(y, x))
    );
    // Rows of a table of width 3.
    let values: Vec<f32> = (0..30).map(|v| v as f32).collect();
    // Every row number of the 10 (row 9, the last, in lane 0).
    let rows = Lanes::<N>::from_fn(|k| ((3 * k + 9) % 10) as f32);
    let mut out = [m.splat(0.0); 3];
    m.gather_rows(&values, m.load(rows), &mut out);
    for (w, o) in out.iter().enumerate() {
        assert_eq!(m.store(*o), Lanes::from_fn(|k| 3.0 * rows.0[k] + w as f32));
    }
    row_pairs::<N, M, 1>(m);
    row_pairs::<N, M, 3>(m);
    strided_rows::<N, M, 3>(m, 4);
    strided_rows::<N, M, 4>(m, 4);
    strided_rows::<N, M, 4>(m, 7);
    strided_rows::<N, M, 12>(m, 13);
    strided_rows::<N, M, 36>(m, 36);
    strided_rows::<N, M, 16>(m, 16);
    strided_rows::<N, M, 16>(m, 48);
    strided_rows::<N, M, 25>(m, 25);
    // With the widths 1 and 3 above, every width the log tables have (orders 2..=8): pairs
    // shorter than 8 values, one block, and two.
    row_pairs::<N, M, 2>(m);
    row_pairs::<N, M, 4>(m);
    row_pairs::<N, M, 5>(m);
    row_pairs::<N, M, 6>(m);
    row_pairs::<N, M, 7>(m);
    row_pairs::<N, M, 8>(m);
}

/// Row pairs of a table of width `W` (the last pair among them, read where fewer than 8
/// values follow a row), against the rows one by one.
fn row_pairs<const N: usize, M: LaneMath<N>, const W: usize>(m: M) {
    let values: Vec<f32> = (0..10 * W).map(|v| v as f32 * 0.5).collect();
    // Rows 0..=8, the last pair (rows 8 and 9) in lane 2.
    let rows = Lanes::<N>::from_fn(|k| ((7 * k + 3) % 9) as f32);
    let (mut lo, mut hi) = ([m.splat(0.0); W], [m.splat(0.0); W]);
    m.gather_row_pairs(&values, m.load(rows), &mut lo, &mut hi);
    for w in 0..W {
        let at = |row: f32| values[row as usize * W + w];
        assert_eq!(m.store(lo[w]), Lanes::from_fn(|k| at(rows.0[k])), "W {W}");
        assert_eq!(
            m.store(hi[w]),
            Lanes::from_fn(|k| at(rows.0[k] + 1.0)),
            "W {W}"
        );
    }
}

/// `N` rows of `W` values `stride` apart to lanes, the last row ending the slice (so a load
/// past it would be out of bounds), and adjacent rows back.
fn strided_rows<const N: usize, M: LaneMath<N>, const W: usize>(m: M, stride: usize) {
    let values: Vec<f32> = (0..(N - 1) * stride + W)
        .map(|v| v as f32 * 0.25 - 3.0)
        .collect();
    let mut lanes = [m.splat(0.0); W];
    m.load_rows(&values, stride, &mut lanes);
    for (w, lane) in lanes.iter().enumerate() {
        let want = Lanes::<N>::from_fn(|k| values[k * stride + w]);
        assert_eq!(m.store(*lane), want, "W {W}, stride {stride}, value {w}");
    }
    let mut rows = vec![f32::NAN; N * W];
    m.store_rows(&lanes, &mut rows);
    for (k, row) in rows.chunks_exact(W).enumerate() {
        assert_eq!(
            row,
            &values[k * stride..][..W],
            "W {W}, stride {stride}, row {k}"
        );
    }
    let short = &values[..values.len() - 1];
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        m.load_rows(short, stride, &mut lanes)
    }));
    assert!(caught.is_err(), "a row past the end was read (W {W})");
}

#[test]
fn portable_lanes_compute_what_scalars_compute() {
    check::<8, _>(Portable);
    check::<16, _>(Portable);
}

#[cfg(target_arch = "x86_64")]
#[test]
fn avx2_registers_compute_what_scalars_compute() {
    let avx2 = sh_core::avx2::Avx2::detect().expect("this CPU has no AVX2: nothing to compare");
    check(avx2);
    rows_past_the_table_panic(avx2);
}

/// The 16-lane registers, where `Isa::lanes_to_test` has AVX-512 (it fails on a CPU without
/// it unless the run allows that loudly).
#[cfg(target_arch = "x86_64")]
#[test]
fn avx512_registers_compute_what_scalars_compute() {
    if !Isa::lanes_to_test().contains(&Isa::Avx512) {
        return;
    }
    let avx512 = sh_core::avx512::Avx512::detect().expect("lanes_to_test found AVX-512");
    check(avx512);
    rows_past_the_table_panic(avx512);
}

/// A row past the table's end panics instead of reading out of bounds (the gathers read
/// memory unchecked).
fn rows_past_the_table_panic<const N: usize, M: LaneMath<N> + std::panic::RefUnwindSafe>(m: M) {
    let values = [0.0f32; 12];
    // A bad row in either half of a 16-lane register.
    for (bad, lane) in [4.0, -1.0, f32::NAN, 1e9]
        .into_iter()
        .flat_map(|b| [(b, 5), (b, N - 3)])
    {
        let rows = Lanes::<N>::from_fn(|k| if k == lane { bad } else { 1.0 });
        let caught = std::panic::catch_unwind(|| {
            let mut out = [m.splat(0.0); 3];
            m.gather_rows(&values, m.load(rows), &mut out);
        });
        assert!(caught.is_err(), "row {bad} was read");
        // A pair needs the next row too: the last row has none.
        let rows = Lanes::<N>::from_fn(|k| if k == lane { bad.min(3.0) } else { 1.0 });
        let caught = std::panic::catch_unwind(|| {
            let (mut lo, mut hi) = ([m.splat(0.0); 3], [m.splat(0.0); 3]);
            m.gather_row_pairs(&values, m.load(rows), &mut lo, &mut hi);
        });
        assert!(caught.is_err(), "row pair {} was read", bad.min(3.0));
    }
}
