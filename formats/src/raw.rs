//! Headerless raw voxels, described by the caller in a [`RawSpec`] (or by a file name such as
//! `CThead_256x256x113_uint16_be.raw`, see [`RawSpec::from_file_name`]).

use crate::compress::{self, is_gzip};
use crate::convert::{self, Endian, ScalarType};
use crate::error::widen;
use crate::geometry;
use crate::limits::{Declared, Limits};
use crate::{Format, FormatError, Loaded};

const F: Format = Format::Raw;

/// What a raw file holds.
#[derive(Clone, Debug, PartialEq)]
pub struct RawSpec {
    /// Voxels per axis, x fastest.
    pub dims: [usize; 3],
    /// Element type as stored.
    pub scalar: ScalarType,
    /// Byte order of multi-byte elements.
    pub endian: Endian,
    /// Voxel spacing; must be positive and finite.
    pub spacing: [f32; 3],
    /// Bytes to skip before the voxels (after decompression, for gzip).
    pub header_bytes: usize,
}

impl RawSpec {
    /// Little-endian, spacing 1, no header bytes.
    #[must_use]
    pub fn new(dims: [usize; 3], scalar: ScalarType) -> Self {
        Self { dims, scalar, endian: Endian::Little, spacing: [1.0; 3], header_bytes: 0 }
    }

    /// Reads dims, type and byte order from a file name of the form
    /// `anything_<X>x<Y>x<Z>_<type>[_be|_le|_big|_little][.raw][.gz]`, e.g.
    /// `neghip_66x66x66_uint8.raw` or `CThead_256x256x113_uint16_be.raw`. The type is any name
    /// [`ScalarType::from_name`] accepts. Spacing is 1 (file names do not carry it).
    #[must_use]
    pub fn from_file_name(name: &str) -> Option<Self> {
        let base = name.rsplit(['/', '\\']).next()?;
        let lower = base.to_ascii_lowercase();
        let stem = lower.strip_suffix(".gz").unwrap_or(&lower);
        let stem = stem.rsplit_once('.').map_or(stem, |(s, _)| s);
        let parts: Vec<&str> = stem.split(['_', '-', '.']).collect();
        let mut dims = None;
        let mut scalar = None;
        let mut endian = Endian::Little;
        for p in &parts {
            let xyz: Vec<&str> = p.split('x').collect();
            if let [x, y, z] = xyz.as_slice() {
                if let (Ok(x), Ok(y), Ok(z)) = (x.parse(), y.parse(), z.parse()) {
                    dims = Some([x, y, z]);
                    continue;
                }
            }
            if let Some(t) = ScalarType::from_name(p) {
                scalar = Some(t);
            } else if matches!(*p, "be" | "big" | "bigendian" | "msb") {
                endian = Endian::Big;
            } else if matches!(*p, "le" | "little" | "littleendian" | "lsb") {
                endian = Endian::Little;
            }
        }
        Some(Self { endian, ..Self::new(dims?, scalar?) })
    }
}

/// Parses raw voxels per `spec`; gzip is detected by magic. Uses [`Limits::default`].
///
/// # Accepted
/// Exactly `header_bytes + dims product * type size` bytes, or a gzip stream (told by its magic,
/// when the length is not already exact) inflating to exactly that. x fastest.
///
/// # Rejected
/// Any other length (a raw file has no header to cross-check, so the exact size is the only
/// evidence that the dims are right), dims over the voxel limit or the byte budget of
/// [`Limits`], `header_bytes` past the file (or, for gzip, past the byte budget), a spacing
/// outside [`crate::MIN_SPACING`]..=[`crate::MAX_SPACING`], corrupt gzip, and non-finite float
/// voxels.
pub fn parse_raw(bytes: &[u8], spec: &RawSpec) -> Result<Loaded, FormatError> {
    parse_raw_with(bytes, spec, &Limits::default())
}

/// [`parse_raw`] within the caller's [`Limits`].
pub fn parse_raw_with(bytes: &[u8], spec: &RawSpec, limits: &Limits) -> Result<Loaded, FormatError> {
    let mut notes = Vec::new();
    let dims = spec.dims.map(widen);
    let Declared { count, bytes: n } = limits.declare(F, &dims, spec.scalar)?;
    let spacing = geometry::spacing(F, "spacing", 0, spec.spacing.map(|s| Some(f64::from(s))), &mut notes)?;
    let header = spec.header_bytes;
    let header_field = |message: String| FormatError::field(F, 0, "header_bytes", message);
    let owned;
    let data: &[u8] = if is_gzip(bytes) && bytes.len() != n.saturating_add(header) {
        if widen(header).checked_add(widen(n)).is_none_or(|total| total > limits.max_bytes) {
            return Err(header_field(format!(
                "{header} bytes to skip plus {n} voxel bytes is more than the {} bytes this parse may inflate",
                limits.max_bytes
            )));
        }
        let mut z = compress::gzip(F, bytes, &limits.inflation);
        z.skip(header, "header bytes")?;
        owned = z.read_exact_vec(n, "raw voxels")?;
        let extra = z.finish()?;
        if extra > 0 {
            return Err(FormatError::inconsistent(
                F,
                format!("gzip data has {extra} bytes more than the {header} header bytes and {n} voxel bytes"),
            ));
        }
        &owned
    } else {
        let Some(rest) = bytes.get(header..) else {
            return Err(header_field(format!("{header} bytes to skip, but the file has only {}", bytes.len())));
        };
        match rest.len().cmp(&n) {
            std::cmp::Ordering::Equal => rest,
            std::cmp::Ordering::Less => {
                return Err(FormatError::truncated(
                    F,
                    format!("raw voxels for {:?} {} after {header} header bytes", spec.dims, spec.scalar.name()),
                    n,
                    rest.len(),
                ));
            }
            std::cmp::Ordering::Greater => {
                return Err(FormatError::inconsistent(
                    F,
                    format!(
                        "{} bytes after {header} header bytes, but {:?} {} voxels need exactly {n}",
                        rest.len(),
                        spec.dims,
                        spec.scalar.name()
                    ),
                ));
            }
        }
    };
    let voxels = convert::decode(F, data, spec.scalar, spec.endian, count, &mut notes)?;
    let volume = convert::make_volume(F, spec.dims, spacing, voxels)?;
    Ok(Loaded { volume, name: String::new(), format: F, source_type: spec.scalar, notes, modality: None, frames: 1 })
}
