//! VXCV, the server's download form: every voxel type and an oblique orientation round-trip
//! exactly, version 1 (written by hand from the table in `vxcv`) still decodes, and every
//! broken header is refused with what is wrong named.

use voxcast_core::{Orientation, Volume, VoxelData, VoxelType};
use voxcast_formats::vxcv::{self, HEADER_BYTES, decode, decode_with, encode, volume_from_voxel_bytes, voxel_bytes};
use voxcast_formats::{Format, FormatError, Limits};

fn volumes() -> Vec<Volume> {
    [
        VoxelData::U8(vec![1, 2, 3, 4, 5, 6]),
        VoxelData::U16(vec![1, 2, 300, 4, 5, 65535]),
        VoxelData::F32(vec![0.5, -2.0, 3.25, 4.0, 1e9, 6.0]),
    ]
    .into_iter()
    .map(|data| Volume::new([3, 2, 1], [1.0, 0.5, 2.0], data).unwrap())
    .collect()
}

fn message(bytes: &[u8]) -> String {
    let e = decode(bytes).unwrap_err();
    assert_eq!(e.format(), Some(Format::Vxcv), "{e}");
    e.to_string()
}

/// Version 1 as a reader written from the table would see it: a 64-byte header, then voxels.
fn v1(ty: u32, dims: [u32; 3], spacing: [f32; 3], voxels: &[u8]) -> Vec<u8> {
    let mut out = b"VXCV".to_vec();
    for v in [1, ty, dims[0], dims[1], dims[2]] {
        out.extend(u32::to_le_bytes(v));
    }
    for v in spacing.into_iter().chain([0.0, 1.0]) {
        out.extend(f32::to_le_bytes(v));
    }
    out.extend(64u32.to_le_bytes());
    out.extend((voxels.len() as u64).to_le_bytes());
    out.extend([0; 8]);
    out.extend(voxels);
    out
}

#[test]
fn every_type_and_an_oblique_orientation_round_trip_exactly() {
    let o = Orientation::new([[0.0, 0.6, 0.8], [-1.0, 0.0, 0.0], [0.0, -0.8, 0.6]], [1.0, -2.5, 3.0]).unwrap();
    for v in volumes() {
        let bytes = encode(&v);
        assert_eq!(bytes.len(), HEADER_BYTES + v.byte_size());
        assert_eq!(bytes[..HEADER_BYTES], vxcv::encode_header(&v));
        assert_eq!(decode(&bytes).unwrap(), v);
        let v = v.with_orientation(o);
        let back = decode(&encode(&v)).unwrap();
        assert_eq!(back, v);
        assert_eq!(back.orientation(), &o);
    }
}

#[test]
fn the_header_follows_the_table() {
    let v = &volumes()[1];
    let h = vxcv::encode_header(v);
    let u32_at = |o: usize| u32::from_le_bytes(h[o..o + 4].try_into().unwrap());
    assert_eq!(&h[..4], b"VXCV");
    assert_eq!((u32_at(4), u32_at(8)), (2, vxcv::type_code(VoxelType::U16)));
    assert_eq!([u32_at(12), u32_at(16), u32_at(20)], [3, 2, 1]);
    assert_eq!(f32::from_bits(u32_at(28)), 0.5);
    assert_eq!([f32::from_bits(u32_at(36)), f32::from_bits(u32_at(40))], [1.0, 65535.0]);
    assert_eq!(u32_at(44) as usize, HEADER_BYTES);
    assert_eq!(u64::from_le_bytes(h[48..56].try_into().unwrap()), 12);
    assert!(h[56..64].iter().chain(&h[112..]).all(|&b| b == 0), "reserved bytes are zero");
    assert_eq!(f32::from_bits(u32_at(64)), 1.0, "the identity's i axis");
    for t in [VoxelType::U8, VoxelType::U16, VoxelType::F32] {
        assert_eq!(vxcv::voxel_type_of(vxcv::type_code(t)), Some(t));
    }
    assert_eq!(vxcv::voxel_type_of(3), None);
}

#[test]
fn version_1_decodes_with_the_identity_orientation() {
    let voxels: Vec<u8> = [0u16, 1, 500, 65535].iter().flat_map(|v| v.to_le_bytes()).collect();
    let v = decode(&v1(1, [2, 2, 1], [0.5, 1.0, 2.0], &voxels)).unwrap();
    assert_eq!((v.dims(), v.spacing().to_array(), v.value_range()), ([2, 2, 1], [0.5, 1.0, 2.0], (0.0, 65535.0)));
    assert_eq!(v.orientation(), &Orientation::IDENTITY);
}

#[test]
fn version_2_carries_the_orientation_at_byte_64_and_refuses_one_that_is_not() {
    let good = v1(0, [2, 2, 2], [1.0; 3], &[7; 8]);
    let mut v2 = good[..64].to_vec();
    v2[4] = 2;
    v2[44] = 128;
    let (dir, origin) = ([0.0f32, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0], [5.0f32, -6.0, 7.5]);
    for x in dir.iter().chain(&origin) {
        v2.extend(x.to_le_bytes());
    }
    v2.resize(128, 0);
    v2.extend([7; 8]);
    let v = decode(&v2).unwrap();
    assert_eq!(v.orientation().code(), "SLP");
    assert_eq!(v.orientation().origin().to_array(), origin);
    // A zero i axis: not an orientation.
    v2[64..76].copy_from_slice(&[0; 12]);
    let e = message(&v2);
    assert!(e.contains("orientation") && e.contains("axis 0 is zero"), "{e}");
    assert!(message(&v2[..100]).contains("version 2 header"), "a version 2 header cut short");
}

#[test]
fn broken_headers_are_refused_with_what_is_wrong() {
    let good = v1(0, [2, 2, 2], [1.0; 3], &[7; 8]);
    let with = |at: usize, bytes: &[u8]| {
        let mut b = good.clone();
        b[at..at + bytes.len()].copy_from_slice(bytes);
        b
    };
    for (bytes, wanted) in [
        (good[..40].to_vec(), "not a VXCV file"),
        (with(0, b"VXCW"), "not a VXCV file"),
        (with(4, &3u32.to_le_bytes()), "unsupported version: 3"),
        (with(8, &9u32.to_le_bytes()), "unsupported voxel type: 9"),
        (with(12, &0u32.to_le_bytes()), "contain a zero"),
        (with(48, &9u64.to_le_bytes()), "9 voxel bytes, but dims [2, 2, 2] of u8 take 8"),
        (with(44, &60u32.to_le_bytes()), "inside the 64-byte header"),
        (good[..good.len() - 1].to_vec(), "truncated"),
        ([good.as_slice(), &[0]].concat(), "take exactly 8"),
        (with(24, &0f32.to_le_bytes()), "spacing 0 on axis 0 is not positive"),
        (with(28, &(-1f32).to_le_bytes()), "spacing -1 on axis 1 is not positive"),
        (with(32, &1e9f32.to_le_bytes()), "outside the accepted range"),
        (with(24, &f32::NAN.to_le_bytes()), "not a finite number"),
    ] {
        let e = message(&bytes);
        assert!(e.contains(wanted), "{wanted:?} in {e:?}");
    }
    let nan = v1(2, [1, 1, 2], [1.0; 3], &[1f32.to_le_bytes(), f32::NAN.to_le_bytes()].concat());
    assert!(matches!(decode(&nan), Err(FormatError::NonFinite { index: 1, .. })));
}

#[test]
fn the_limits_are_checked_before_the_voxels() {
    let v = &volumes()[2];
    let bytes = encode(v);
    let tight = Limits { max_voxels: 5, ..Limits::default() };
    assert!(matches!(decode_with(&bytes, &tight), Err(FormatError::TooLarge { unit: "voxels", .. })));
    // Dims far past the limit in a header of a few bytes: refused before any allocation.
    let mut huge = bytes[..HEADER_BYTES].to_vec();
    huge[12..24].copy_from_slice(&[0xff; 12]);
    assert!(matches!(decode(&huge), Err(FormatError::TooLarge { .. })));
}

#[test]
fn voxel_bytes_round_trip_every_type_and_ranges_clamp() {
    for v in volumes() {
        let bytes = voxel_bytes(&v, 0, v.voxel_count());
        let back = volume_from_voxel_bytes(v.dims(), v.spacing().to_array(), v.voxel_type(), &bytes).unwrap();
        assert_eq!(back, v);
        let size = v.voxel_type().size();
        assert_eq!(voxel_bytes(&v, 2, 4), bytes[2 * size..4 * size]);
        assert_eq!(voxel_bytes(&v, 5, 99), bytes[5 * size..]);
        assert!(voxel_bytes(&v, 9, 3).is_empty());
    }
    let e = volume_from_voxel_bytes([3, 2, 2], [1.0; 3], VoxelType::U16, &[0; 23]).unwrap_err().to_string();
    assert!(e.contains("expected 24 bytes, got 23"), "{e}");
}
