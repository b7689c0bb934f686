//! The baked file format: round trips, and every kind of damage or mismatch refused with its own error.

use field_bake::format::{Array, BakeFile, FormatError, Kind, FORMAT_VERSION};
use sh_core::sampling::SplitMix64;

fn sample() -> BakeFile {
    BakeFile {
        kind: Kind::Transfer,
        order: 4,
        dims: [3, 0, 0, 0],
        source_hash: 0x1234_5678_9abc_def0,
        sections: vec![
            (
                "positions".into(),
                Array::F32((0..9).map(|i| i as f32 * 0.5).collect()),
            ),
            (
                "transfer".into(),
                Array::F32((0..48).map(|i| (i as f32).sin()).collect()),
            ),
            ("error_estimate".into(), Array::F64(vec![1e-3])),
        ],
    }
}

#[test]
fn round_trips_through_bytes_and_files() {
    let file = sample();
    assert_eq!(BakeFile::from_bytes(&file.to_bytes()).unwrap(), file);
    let path = std::env::temp_dir().join(format!("field-bake-{}.prtbake", std::process::id()));
    file.write(&path).unwrap();
    assert_eq!(
        BakeFile::read(&path, Kind::Transfer, Some(4)).unwrap(),
        file
    );
    assert!(
        !path.with_extension("prtbake.tmp").exists(),
        "the temporary file is renamed away"
    );
    assert_eq!(
        BakeFile::read(&path, Kind::OcclusionField, None).unwrap_err(),
        FormatError::WrongKind {
            found: Kind::Transfer,
            expected: Kind::OcclusionField
        }
    );
    assert_eq!(
        BakeFile::read(&path, Kind::Transfer, Some(6)).unwrap_err(),
        FormatError::WrongOrder {
            found: 4,
            expected: 6
        }
    );
    std::fs::remove_file(&path).ok();
    assert!(matches!(
        BakeFile::read(&path, Kind::Transfer, None),
        Err(FormatError::Io(_))
    ));
}

#[test]
fn each_kind_of_damage_gives_its_error() {
    let good = sample().to_bytes();
    assert!(matches!(
        BakeFile::from_bytes(&good[..40]),
        Err(FormatError::Truncated(_))
    ));
    assert!(matches!(
        BakeFile::from_bytes(&good[..good.len() - 3]),
        Err(FormatError::Truncated(_))
    ));
    let mut magic = good.clone();
    magic[0] = b'X';
    assert_eq!(
        BakeFile::from_bytes(&magic).unwrap_err(),
        FormatError::BadMagic
    );
    let mut version = good.clone();
    version[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    assert_eq!(
        BakeFile::from_bytes(&version).unwrap_err(),
        FormatError::WrongVersion {
            found: FORMAT_VERSION + 1,
            expected: FORMAT_VERSION
        }
    );
    let mut kind = good.clone();
    kind[12..16].copy_from_slice(&9u32.to_le_bytes());
    assert_eq!(
        BakeFile::from_bytes(&kind).unwrap_err(),
        FormatError::UnknownKind(9)
    );
    let mut payload = good.clone();
    let last = payload.len() - 1;
    payload[last] ^= 0x40;
    assert!(matches!(
        BakeFile::from_bytes(&payload),
        Err(FormatError::Checksum { .. })
    ));
    let mut extra = good.clone();
    extra.push(0);
    assert!(matches!(
        BakeFile::from_bytes(&extra),
        Err(FormatError::Malformed(_))
    ));
}

/// Property: any truncation or corruption of a valid file is an error, never a panic and
/// never a silently different file.
#[test]
fn random_damage_never_panics_or_passes() {
    let good = sample().to_bytes();
    let mut rng = SplitMix64::new(11);
    for _ in 0..5000 {
        let mut bytes = good.clone();
        match rng.next_u64() % 3 {
            0 => bytes.truncate((rng.uniform() * good.len() as f64) as usize),
            1 => {
                let at = (rng.uniform() * good.len() as f64) as usize;
                bytes[at] ^= 1 << (rng.next_u64() % 8);
            }
            _ => {
                for _ in 0..4 {
                    let at = (rng.uniform() * good.len() as f64) as usize;
                    bytes[at] = rng.next_u64() as u8;
                }
            }
        }
        if bytes == good {
            continue;
        }
        let result = std::panic::catch_unwind(|| BakeFile::from_bytes(&bytes));
        let parsed = result.expect("the reader panicked");
        assert!(parsed.is_err(), "damaged bytes parsed: {parsed:?}");
    }
}
