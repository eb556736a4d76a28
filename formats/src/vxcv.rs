//! VXCV, voxcast's own compact binary volume form: what `GET /api/volumes/{id}/data` sends and
//! the viewer reads, encoded and decoded here once for both.
//!
//! # Layout (`application/x-voxcast-volume`, version 2)
//! A 128-byte header, then the voxels. All numbers little-endian. Version 1 (64-byte header,
//! no orientation: the identity) is still read.
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | `[u8; 4]` | magic `VXCV` |
//! | 4 | `u32` | version, 2 |
//! | 8 | `u32` | voxel type: 0 = u8, 1 = u16, 2 = f32 |
//! | 12 | `u32 x 3` | dims `nx, ny, nz` |
//! | 24 | `f32 x 3` | spacing `sx, sy, sz` (world units per voxel) |
//! | 36 | `f32 x 2` | value range `min, max` |
//! | 44 | `u32` | offset of the voxels in bytes (128 in version 2, 64 in version 1; readers must honour it) |
//! | 48 | `u64` | byte length of the voxels, `nx * ny * nz * bytes_per_voxel` |
//! | 56 | `[u8; 8]` | reserved, zero |
//! | 64 | `f32 x 9` | direction in LPS: the unit vectors of voxel axes `i`, `j`, `k`, three each (version 2) |
//! | 100 | `f32 x 3` | LPS position (mm) of voxel `(0, 0, 0)` (version 2) |
//! | 112 | `[u8; 16]` | reserved, zero |
//! | 128 | | voxels, x fastest, then y, then z |
//!
//! The offset 128 keeps the voxels aligned for a `Uint16Array`/`Float32Array` view in a browser.
//! The server's volume store keeps its files in this header with `version = 3` and the reserved
//! words at 56 used ([`header`] writes its fixed part).
//!
//! # Checks on decoding
//! [`decode`] refuses, naming what is wrong: a short input or another magic, a version other than
//! 1 and 2, a truncated version 2 header, an unknown voxel type, dims with a zero or past
//! [`Limits`], a voxel length that is not the dims' (or a voxel offset inside the header), fewer
//! or more bytes than the header says, a spacing that is not positive or outside
//! [`crate::MIN_SPACING`]..=[`crate::MAX_SPACING`], an orientation that is not one (a zero axis,
//! coplanar axes, a non-finite value), and non-finite float voxels. The value range is not read:
//! the volume computes its own.

use crate::convert::{self, Endian, ScalarType};
use crate::error::widen;
use crate::geometry;
use crate::limits::{Declared, Limits};
use crate::{Format, FormatError, Loaded};
use voxcast_core::{Orientation, Volume, VoxelData, VoxelType};

const F: Format = Format::Vxcv;

/// Magic bytes of the form.
pub const MAGIC: &[u8; 4] = b"VXCV";
/// The version [`encode`] writes.
pub const VERSION: u32 = 2;
/// Header bytes of version 2; the voxels follow.
pub const HEADER_BYTES: usize = 128;
/// Header bytes of version 1 (no orientation).
pub const HEADER_V1_BYTES: usize = 64;
/// Media type of the form.
pub const MEDIA_TYPE: &str = "application/x-voxcast-volume";

/// The code of a voxel type in the header (byte 8).
#[must_use]
pub const fn type_code(t: VoxelType) -> u32 {
    match t {
        VoxelType::U8 => 0,
        VoxelType::U16 => 1,
        VoxelType::F32 => 2,
    }
}

/// The voxel type of a header code, `None` for an unknown one.
#[must_use]
pub const fn voxel_type_of(code: u32) -> Option<VoxelType> {
    match code {
        0 => Some(VoxelType::U8),
        1 => Some(VoxelType::U16),
        2 => Some(VoxelType::F32),
        _ => None,
    }
}

/// The 128 header bytes of `volume` with `version` and the voxels at `voxel_offset`, reserved
/// words zero: the fixed part of every version from 2 on.
#[must_use]
pub fn header(volume: &Volume, version: u32, voxel_offset: u32) -> [u8; HEADER_BYTES] {
    let (lo, hi) = volume.value_range();
    let o = volume.orientation();
    let mut out = Vec::with_capacity(HEADER_BYTES);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&type_code(volume.voxel_type()).to_le_bytes());
    for d in volume.dims() {
        // Dims fit u32: a volume holds at most 2^31 voxels.
        out.extend_from_slice(&u32::try_from(d).unwrap_or(u32::MAX).to_le_bytes());
    }
    for x in volume.spacing().to_array().into_iter().chain([lo, hi]) {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out.extend_from_slice(&voxel_offset.to_le_bytes());
    out.extend_from_slice(&(volume.byte_size() as u64).to_le_bytes());
    out.resize(HEADER_V1_BYTES, 0);
    for x in o.direction().to_cols_array().into_iter().chain(o.origin().to_array()) {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out.resize(HEADER_BYTES, 0);
    <[u8; HEADER_BYTES]>::try_from(out.as_slice()).unwrap_or([0; HEADER_BYTES])
}

/// The version 2 header of `volume` (its voxels follow at byte 128).
#[must_use]
pub fn encode_header(volume: &Volume) -> [u8; HEADER_BYTES] {
    header(volume, VERSION, HEADER_BYTES as u32)
}

/// `volume` in the form, version 2: [`encode_header`] and then every voxel.
#[must_use]
pub fn encode(volume: &Volume) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_BYTES.saturating_add(volume.byte_size()));
    out.extend_from_slice(&encode_header(volume));
    out.extend_from_slice(&voxel_bytes(volume, 0, volume.voxel_count()));
    out
}

/// Voxels `from .. to` (indices, clamped to the volume) as little-endian bytes, x fastest: the
/// form's voxels, and how the viewer hands a volume to its workers.
#[must_use]
pub fn voxel_bytes(volume: &Volume, from: usize, to: usize) -> Vec<u8> {
    let to = to.min(volume.voxel_count());
    let from = from.min(to);
    match volume.data() {
        VoxelData::U8(v) => v.get(from..to).unwrap_or_default().to_vec(),
        VoxelData::U16(v) => v.get(from..to).unwrap_or_default().iter().flat_map(|x| x.to_le_bytes()).collect(),
        VoxelData::F32(v) => v.get(from..to).unwrap_or_default().iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}

/// A volume from little-endian voxels as [`voxel_bytes`] writes them (exactly the dims' bytes),
/// with `dims` and `spacing`, within [`Limits::default`]. What [`decode`] does after the header.
pub fn volume_from_voxel_bytes(
    dims: [usize; 3],
    spacing: [f32; 3],
    voxel_type: VoxelType,
    bytes: &[u8],
) -> Result<Volume, FormatError> {
    volume_from_voxels(dims, spacing, voxel_type, bytes, &Limits::default())
}

fn scalar(t: VoxelType) -> ScalarType {
    match t {
        VoxelType::U8 => ScalarType::U8,
        VoxelType::U16 => ScalarType::U16,
        VoxelType::F32 => ScalarType::F32,
    }
}

fn volume_from_voxels(
    dims: [usize; 3],
    spacing: [f32; 3],
    voxel_type: VoxelType,
    bytes: &[u8],
    limits: &Limits,
) -> Result<Volume, FormatError> {
    let ty = scalar(voxel_type);
    let Declared { count, bytes: n } = limits.declare(F, &dims.map(widen), ty)?;
    if bytes.len() != n {
        let what = format!("voxels of dims {dims:?} of {}", voxel_type.name());
        return Err(if bytes.len() < n {
            FormatError::truncated(F, what, n, bytes.len())
        } else {
            FormatError::inconsistent(F, format!("{} bytes of {what}, which take exactly {n}", bytes.len()))
        });
    }
    if let Some((axis, s)) = spacing.iter().enumerate().find(|(_, s)| **s <= 0.0) {
        return Err(FormatError::field(F, 0, "spacing", format!("spacing {s} on axis {axis} is not positive")));
    }
    let spacing = geometry::spacing(F, "spacing", 0, spacing.map(|s| Some(f64::from(s))), &mut Vec::new())?;
    let data = convert::decode(F, bytes, ty, Endian::Little, count, &mut Vec::new())?;
    convert::make_volume(F, dims, spacing, data)
}

/// Decodes the form, version 1 or 2, within [`Limits::default`]; the inverse of [`encode`]. The
/// checks are the module's.
pub fn decode(bytes: &[u8]) -> Result<Volume, FormatError> {
    decode_with(bytes, &Limits::default())
}

/// [`decode`] within the caller's [`Limits`].
pub fn decode_with(bytes: &[u8], limits: &Limits) -> Result<Volume, FormatError> {
    let word = |o: usize| bytes.get(o..o.saturating_add(4)).and_then(|b| b.try_into().ok()).map(u32::from_le_bytes);
    let u32_at = |o: usize| word(o).unwrap_or(0);
    let f32_at = |o: usize| f32::from_bits(u32_at(o));
    if bytes.len() < HEADER_V1_BYTES || bytes.get(..4) != Some(MAGIC.as_slice()) {
        return Err(FormatError::BadMagic {
            format: F,
            detail: format!("expected the magic `VXCV` and a header of 64 or 128 bytes, got {} bytes", bytes.len()),
        });
    }
    let version = u32_at(4);
    let header_bytes = match version {
        1 => HEADER_V1_BYTES,
        2 if bytes.len() >= HEADER_BYTES => HEADER_BYTES,
        2 => return Err(FormatError::truncated(F, "version 2 header", HEADER_BYTES, bytes.len())),
        v => return Err(FormatError::unsupported(F, "version", format!("{v} (versions 1 and 2 are read)"))),
    };
    let voxel_type = voxel_type_of(u32_at(8)).ok_or_else(|| {
        FormatError::unsupported(F, "voxel type", format!("{} (0 = u8, 1 = u16, 2 = f32)", u32_at(8)))
    })?;
    let dims = [12, 16, 20].map(|o| u32_at(o) as usize);
    let spacing = [24, 28, 32].map(f32_at);
    let offset = u32_at(44) as usize;
    let len = bytes.get(48..56).and_then(|b| b.try_into().ok()).map_or(0, u64::from_le_bytes);
    let declared = limits.declare(F, &dims.map(widen), scalar(voxel_type))?;
    if len != widen(declared.bytes) {
        return Err(FormatError::inconsistent(
            F,
            format!("{len} voxel bytes, but dims {dims:?} of {} take {}", voxel_type.name(), declared.bytes),
        ));
    }
    if offset < header_bytes {
        return Err(FormatError::field(
            F,
            0,
            "voxel offset",
            format!("{offset} is inside the {header_bytes}-byte header of version {version}"),
        ));
    }
    let voxels = bytes.get(offset..).unwrap_or_default();
    let orientation = if version == 2 {
        let v: [f32; 12] = std::array::from_fn(|i| f32_at(64usize.saturating_add(i.saturating_mul(4))));
        let [a, b, c, d, e, f, g, h, i, x, y, z] = v;
        Orientation::new([[a, b, c], [d, e, f], [g, h, i]], [x, y, z])
            .map_err(|e| geometry::orientation_error(F, 0, "orientation", e))?
    } else {
        Orientation::IDENTITY
    };
    Ok(volume_from_voxels(dims, spacing, voxel_type, voxels, limits)?.with_orientation(orientation))
}

/// [`decode_with`] as a [`Loaded`].
pub(crate) fn loaded(bytes: &[u8], limits: &Limits) -> Result<Loaded, FormatError> {
    let volume = decode_with(bytes, limits)?;
    let source_type = scalar(volume.voxel_type());
    Ok(Loaded { volume, name: String::new(), format: F, source_type, notes: Vec::new(), modality: None, frames: 1 })
}
