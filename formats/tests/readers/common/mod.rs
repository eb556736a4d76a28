//! Test writers and checks shared by the round-trip and rejection tests.
#![allow(dead_code)]

use std::collections::HashMap;
use std::io::Write;

use voxcast_core::VoxelType;
use voxcast_formats::{Endian, Loaded, ScalarType};

/// Every stored type the parsers read.
pub const ALL_TYPES: [ScalarType; 10] = [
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

/// Small, non-cubic dims so that axis mix-ups show.
pub const DIMS: [usize; 3] = [3, 4, 5];

pub fn count(dims: [usize; 3]) -> usize {
    dims[0] * dims[1] * dims[2]
}

/// Distinct values for voxel `i` of type `ty`, covering negatives for signed types (unless
/// `nonneg`) and staying exactly representable as `f32`.
pub fn values(ty: ScalarType, n: usize, nonneg: bool) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let i = i as f64;
            let signed = |span: f64, step: f64| {
                if nonneg { (i * step) % (span / 2.0) } else { (i * step) % span - span / 2.0 }
            };
            match ty {
                ScalarType::U8 => (i * 37.0) % 256.0,
                ScalarType::I8 => signed(256.0, 37.0),
                ScalarType::U16 => (i * 1091.0) % 65536.0,
                ScalarType::I16 => signed(65536.0, 1091.0),
                ScalarType::U32 | ScalarType::U64 => i * 100_003.0,
                ScalarType::I32 | ScalarType::I64 => {
                    if nonneg {
                        i * 100_003.0
                    } else {
                        i * 100_003.0 - 3_000_000.0
                    }
                }
                ScalarType::F32 | ScalarType::F64 => {
                    let v = f64::from((i * 0.37 - 5.5) as f32);
                    if nonneg { v.abs() } else { v }
                }
                _ => unreachable!("unknown type"),
            }
        })
        .collect()
}

/// `values` as stored bytes.
pub fn encode(ty: ScalarType, values: &[f64], endian: Endian) -> Vec<u8> {
    let mut out = Vec::with_capacity(values.len() * ty.size());
    macro_rules! put {
        ($t:ty, $v:expr) => {{
            let x = $v as $t;
            match endian {
                Endian::Little => out.extend_from_slice(&x.to_le_bytes()),
                Endian::Big => out.extend_from_slice(&x.to_be_bytes()),
            }
        }};
    }
    for &v in values {
        match ty {
            ScalarType::I8 => put!(i8, v),
            ScalarType::U8 => put!(u8, v),
            ScalarType::I16 => put!(i16, v),
            ScalarType::U16 => put!(u16, v),
            ScalarType::I32 => put!(i32, v),
            ScalarType::U32 => put!(u32, v),
            ScalarType::I64 => put!(i64, v),
            ScalarType::U64 => put!(u64, v),
            ScalarType::F32 => put!(f32, v),
            ScalarType::F64 => put!(f64, v),
            _ => unreachable!("unknown type"),
        }
    }
    out
}

/// `values` as whitespace-separated text.
pub fn ascii(values: &[f64]) -> Vec<u8> {
    let mut s = String::new();
    for (i, v) in values.iter().enumerate() {
        s.push_str(&format!("{v}"));
        s.push(if i % 7 == 6 { '\n' } else { ' ' });
    }
    s.into_bytes()
}

/// The voxel type the crate's type policy gives `values` of `ty`.
pub fn policy(ty: ScalarType, values: &[f64]) -> VoxelType {
    let nonneg = values.iter().all(|&v| v >= 0.0);
    match ty {
        ScalarType::U8 => VoxelType::U8,
        ScalarType::I8 if nonneg => VoxelType::U8,
        ScalarType::U16 => VoxelType::U16,
        ScalarType::I16 if nonneg => VoxelType::U16,
        _ => VoxelType::F32,
    }
}

/// Checks dims, spacing, voxel type and every voxel.
#[track_caller]
pub fn assert_volume(l: &Loaded, dims: [usize; 3], spacing: [f32; 3], ty: ScalarType, values: &[f64], ctx: &str) {
    let v = &l.volume;
    assert_eq!(v.dims(), dims, "{ctx}: dims");
    assert_eq!(v.spacing().to_array(), spacing, "{ctx}: spacing");
    assert_eq!(v.voxel_type(), policy(ty, values), "{ctx}: voxel type (notes {:?})", l.notes);
    assert_eq!(l.source_type, ty, "{ctx}: source type");
    assert_eq!(v.voxel_count(), values.len(), "{ctx}: voxel count");
    for (i, &want) in values.iter().enumerate() {
        assert_eq!(v.data().get(i), want as f32, "{ctx}: voxel {i}");
    }
}

pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

pub fn zlib(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// A resolver over an in-memory folder that records what was asked for.
pub struct Files {
    pub files: HashMap<String, Vec<u8>>,
    pub asked: Vec<String>,
}

impl Files {
    pub fn new(files: &[(&str, Vec<u8>)]) -> Self {
        Self { files: files.iter().map(|(n, b)| ((*n).to_owned(), b.clone())).collect(), asked: Vec::new() }
    }

    pub fn resolver(&mut self) -> impl FnMut(&str) -> Result<Vec<u8>, String> + '_ {
        |name: &str| {
            self.asked.push(name.to_owned());
            self.files.get(name).cloned().ok_or_else(|| format!("no file `{name}`"))
        }
    }
}

// ---- writers -------------------------------------------------------------------------------

/// NRRD type names, one spelling each (others are tested separately).
pub fn nrrd_type(ty: ScalarType) -> &'static str {
    match ty {
        ScalarType::I8 => "int8",
        ScalarType::U8 => "uchar",
        ScalarType::I16 => "short",
        ScalarType::U16 => "ushort",
        ScalarType::I32 => "int",
        ScalarType::U32 => "uint",
        ScalarType::I64 => "int64",
        ScalarType::U64 => "uint64",
        ScalarType::F32 => "float",
        ScalarType::F64 => "double",
        _ => unreachable!(),
    }
}

pub fn endian_name(e: Endian) -> &'static str {
    match e {
        Endian::Little => "little",
        Endian::Big => "big",
    }
}

/// A NIfTI-1 single file with a 352-byte prefix (header + empty extension flag).
pub struct Nifti {
    pub dims: Vec<i16>,
    pub datatype: i16,
    pub bitpix: i16,
    pub pixdim: [f32; 3],
    pub slope: f32,
    pub inter: f32,
    pub vox_offset: f32,
    pub magic: [u8; 4],
    pub endian: Endian,
    /// `intent_code` (0: none).
    pub intent: i16,
}

impl Nifti {
    pub fn new(dims: [usize; 3], ty: ScalarType) -> Self {
        Self {
            dims: vec![3, dims[0] as i16, dims[1] as i16, dims[2] as i16],
            datatype: nifti_code(ty),
            bitpix: (ty.size() * 8) as i16,
            pixdim: [1.0; 3],
            slope: 0.0,
            inter: 0.0,
            vox_offset: 352.0,
            magic: *b"n+1\0",
            endian: Endian::Little,
            intent: 0,
        }
    }

    pub fn write(&self, data: &[u8]) -> Vec<u8> {
        let mut h = vec![0u8; 352];
        let e = self.endian;
        let put_i16 = |h: &mut [u8], at: usize, v: i16| {
            h[at..at + 2].copy_from_slice(&if e == Endian::Little { v.to_le_bytes() } else { v.to_be_bytes() })
        };
        let put_i32 = |h: &mut [u8], at: usize, v: i32| {
            h[at..at + 4].copy_from_slice(&if e == Endian::Little { v.to_le_bytes() } else { v.to_be_bytes() })
        };
        let put_f32 = |h: &mut [u8], at: usize, v: f32| {
            h[at..at + 4].copy_from_slice(&if e == Endian::Little { v.to_le_bytes() } else { v.to_be_bytes() })
        };
        put_i32(&mut h, 0, 348);
        for (i, &d) in self.dims.iter().enumerate() {
            put_i16(&mut h, 40 + 2 * i, d);
        }
        for i in self.dims.len()..8 {
            put_i16(&mut h, 40 + 2 * i, 1);
        }
        put_i16(&mut h, 68, self.intent);
        put_i16(&mut h, 70, self.datatype);
        put_i16(&mut h, 72, self.bitpix);
        put_f32(&mut h, 76, 1.0); // pixdim[0] = qfac
        for (i, &p) in self.pixdim.iter().enumerate() {
            put_f32(&mut h, 80 + 4 * i, p);
        }
        put_f32(&mut h, 108, self.vox_offset);
        put_f32(&mut h, 112, self.slope);
        put_f32(&mut h, 116, self.inter);
        h[148..148 + 9].copy_from_slice(b"test data");
        h[344..348].copy_from_slice(&self.magic);
        let off = self.vox_offset as usize;
        h.resize(off.max(352), 0);
        h.truncate(off.max(348));
        h.extend_from_slice(data);
        h
    }
}

pub fn nifti_code(ty: ScalarType) -> i16 {
    match ty {
        ScalarType::U8 => 2,
        ScalarType::I16 => 4,
        ScalarType::I32 => 8,
        ScalarType::F32 => 16,
        ScalarType::F64 => 64,
        ScalarType::I8 => 256,
        ScalarType::U16 => 512,
        ScalarType::U32 => 768,
        ScalarType::I64 => 1024,
        ScalarType::U64 => 1280,
        _ => unreachable!(),
    }
}

pub fn met_type(ty: ScalarType) -> &'static str {
    match ty {
        ScalarType::I8 => "MET_CHAR",
        ScalarType::U8 => "MET_UCHAR",
        ScalarType::I16 => "MET_SHORT",
        ScalarType::U16 => "MET_USHORT",
        ScalarType::I32 => "MET_INT",
        ScalarType::U32 => "MET_UINT",
        ScalarType::I64 => "MET_LONG_LONG",
        ScalarType::U64 => "MET_ULONG_LONG",
        ScalarType::F32 => "MET_FLOAT",
        ScalarType::F64 => "MET_DOUBLE",
        _ => unreachable!(),
    }
}

pub fn vtk_type(ty: ScalarType) -> &'static str {
    match ty {
        ScalarType::I8 => "char",
        ScalarType::U8 => "unsigned_char",
        ScalarType::I16 => "short",
        ScalarType::U16 => "unsigned_short",
        ScalarType::I32 => "int",
        ScalarType::U32 => "unsigned_int",
        ScalarType::I64 => "vtktypeint64",
        ScalarType::U64 => "vtktypeuint64",
        ScalarType::F32 => "float",
        ScalarType::F64 => "double",
        _ => unreachable!(),
    }
}

pub fn vtkjs_type(ty: ScalarType) -> &'static str {
    match ty {
        ScalarType::I8 => "Int8Array",
        ScalarType::U8 => "Uint8Array",
        ScalarType::I16 => "Int16Array",
        ScalarType::U16 => "Uint16Array",
        ScalarType::I32 => "Int32Array",
        ScalarType::U32 => "Uint32Array",
        ScalarType::I64 => "BigInt64Array",
        ScalarType::U64 => "BigUint64Array",
        ScalarType::F32 => "Float32Array",
        ScalarType::F64 => "Float64Array",
        _ => unreachable!(),
    }
}

pub fn npy_descr(ty: ScalarType, e: Endian) -> String {
    let o = if ty.size() == 1 {
        '|'
    } else if e == Endian::Little {
        '<'
    } else {
        '>'
    };
    let k = match ty {
        ScalarType::I8 | ScalarType::I16 | ScalarType::I32 | ScalarType::I64 => 'i',
        ScalarType::U8 | ScalarType::U16 | ScalarType::U32 | ScalarType::U64 => 'u',
        _ => 'f',
    };
    format!("{o}{k}{}", ty.size())
}

/// A `.npy` file (format 1.0 or 2.0) with the header padded to 64 bytes, as NumPy writes it.
pub fn npy(descr: &str, fortran: bool, shape: &[usize], data: &[u8], version: u8) -> Vec<u8> {
    let shape_s = match shape.len() {
        1 => format!("({},)", shape[0]),
        _ => format!("({})", shape.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ")),
    };
    let fo = if fortran { "True" } else { "False" };
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': {fo}, 'shape': {shape_s}, }}");
    let pre = if version == 1 { 10 } else { 12 };
    while (pre + dict.len() + 1) % 64 != 0 {
        dict.push(' ');
    }
    dict.push('\n');
    let mut out = b"\x93NUMPY".to_vec();
    out.push(version);
    out.push(0);
    if version == 1 {
        out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    } else {
        out.extend_from_slice(&(dict.len() as u32).to_le_bytes());
    }
    out.extend_from_slice(dict.as_bytes());
    out.extend_from_slice(data);
    out
}

/// A zip of `(name, bytes)` entries, deflated or stored.
pub fn zip(entries: &[(&str, &[u8])], deflate: bool) -> Vec<u8> {
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let method = if deflate { zip::CompressionMethod::Deflated } else { zip::CompressionMethod::Stored };
    let opts = zip::write::SimpleFileOptions::default().compression_method(method);
    for (name, bytes) in entries {
        w.start_file(*name, opts).unwrap();
        w.write_all(bytes).unwrap();
    }
    w.finish().unwrap().into_inner()
}

/// `Err` matching a pattern, whose message contains every needle; evaluates to the message.
#[allow(unused_macros)]
macro_rules! assert_err {
    ($result:expr, $pat:pat $(, $needle:expr)*) => {{
        match $result {
            Ok(_) => panic!("expected an error matching {}, got Ok", stringify!($pat)),
            Err(e) => {
                assert!(matches!(e, $pat), "expected {}, got {e:?}", stringify!($pat));
                let msg = e.to_string();
                $( assert!(msg.contains($needle), "message `{msg}` lacks `{}`", $needle); )*
                msg
            }
        }
    }};
}

/// A file of `header` followed by `data`.
pub fn cat(header: &str, data: &[u8]) -> Vec<u8> {
    let mut f = header.as_bytes().to_vec();
    f.extend_from_slice(data);
    f
}
