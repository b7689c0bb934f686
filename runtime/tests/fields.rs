//! The field cache: baked on first use, read back after, stale and corrupt files rebuilt.

use field_bake::oof::OofParams;
use runtime::fields::{FieldCache, Provenance};
use sphere_fit::Mesh;

#[test]
fn cached_fields_are_reused_and_bad_ones_rebuilt() {
    let dir = std::env::temp_dir().join(format!("prt-field-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let cache = FieldCache {
        dir: Some(dir.clone()),
    };
    let mesh = Mesh::cuboid(glam::DVec3::new(0.4, 0.2, 0.1));
    let params = OofParams {
        shells: 4,
        face: 4,
        rays: 64,
        ..OofParams::default()
    };
    let (baked, provenance) = cache.field(&mesh, 3, params, None);
    assert_eq!(provenance, Provenance::Baked { rejected: None });
    let (cached, provenance) = cache.field(&mesh, 3, params, None);
    let Provenance::Cached(path) = provenance else {
        panic!("not cached: {provenance:?}");
    };
    assert_eq!(cached.ocv, baked.ocv);
    // Corrupt one payload byte: the checksum rejects it and the field is baked again.
    let mut bytes = std::fs::read(&path).unwrap();
    let last = bytes.len() - 3;
    bytes[last] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let (again, provenance) = cache.field(&mesh, 3, params, None);
    assert!(
        matches!(&provenance, Provenance::Baked { rejected: Some(r) } if r.contains("checksum")),
        "{provenance:?}"
    );
    assert_eq!(again.ocv, baked.ocv);
    assert!(matches!(
        cache.field(&mesh, 3, params, None).1,
        Provenance::Cached(_)
    ));
    // A stale file (another mesh's field under this key) is rejected by its source hash.
    let other = Mesh::cuboid(glam::DVec3::new(0.1, 0.1, 0.1));
    let (_, _) = cache.field(&other, 3, params, None);
    let other_key = FieldCache::key(
        &other,
        field_bake::format::Kind::OcclusionField,
        3,
        &params,
        [0.0; 3],
    );
    let other_path = dir.join(format!("oof-{other_key:016x}.bake"));
    std::fs::copy(&other_path, &path).unwrap();
    let (_, provenance) = cache.field(&mesh, 3, params, None);
    assert!(
        matches!(&provenance, Provenance::Baked { rejected: Some(r) } if r.contains("source hash")),
        "{provenance:?}"
    );
    // Other parameters or order: another file.
    let finer = OofParams { face: 5, ..params };
    assert_eq!(
        cache.field(&mesh, 3, finer, None).1,
        Provenance::Baked { rejected: None }
    );
    assert_eq!(
        cache.field(&mesh, 4, params, None).1,
        Provenance::Baked { rejected: None }
    );
    let _ = std::fs::remove_dir_all(&dir);
}
