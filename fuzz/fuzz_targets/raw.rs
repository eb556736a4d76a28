//! Raw voxels: the first 8 bytes choose the layout (dims 1..=16 each, type, byte order,
//! header bytes, spacing exponent), the rest is the file (plain or gzip).
#![no_main]
use voxcast_formats::{Endian, RawSpec, ScalarType, parse_raw};

const TYPES: [ScalarType; 10] = [
    ScalarType::I8,
    ScalarType::U8,
    ScalarType::I16,
    ScalarType::U16,
    ScalarType::I32,
    ScalarType::U32,
    ScalarType::I64,
    ScalarType::U64,
    ScalarType::F32,
    ScalarType::F64,
];

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((head, body)) = data.split_first_chunk::<8>() else { return };
    let dims = [head[0], head[1], head[2]].map(|d| usize::from(d % 16) + 1);
    let mut spec = RawSpec::new(dims, TYPES[usize::from(head[3]) % TYPES.len()]);
    spec.endian = if head[4] & 1 == 0 { Endian::Little } else { Endian::Big };
    spec.header_bytes = if head[5] == 255 { usize::MAX } else { usize::from(head[5]) };
    spec.spacing = [1.0, 10f32.powi(i32::from(head[6] as i8) / 2), f32::from_bits(u32::from(head[7]) << 23)];
    let _ = parse_raw(body, &spec);
});
