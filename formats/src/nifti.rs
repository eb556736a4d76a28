//! NIfTI-1 single files (`.nii`, and `.nii.gz` detected by its gzip magic).

use nifti::{Endianness, NiftiHeader};

use crate::compress::{self, is_gzip, trailing_note};
use crate::convert::{self, Endian, ScalarType};
use crate::error::widen;
use crate::geometry;
use crate::limits::{Declared, Limits};
use crate::{Format, FormatError, Loaded};
use voxcast_core::{Modality, Orientation};

const F: Format = Format::Nifti;
const HEADER: usize = 348;

/// Where the voxels are and what they are.
struct Layout {
    dims: [usize; 3],
    count: usize,
    ty: ScalarType,
    offset: usize,
    bytes: usize,
    extra_volumes: usize,
    /// Where the voxels of the volume read start, after `offset`.
    frame_offset: usize,
}

/// Parses a NIfTI-1 file, plain or gzip-compressed (told by the first two bytes).
///
/// The 348-byte header is decoded by the `nifti` crate (`NiftiHeader::from_reader` over the
/// in-memory bytes; it builds for wasm32 and, without default features, brings no ndarray or
/// nalgebra). Everything after the header — sizes, data offset, conversion — is done here, so
/// every size is checked against the data before anything is allocated and gzip inflation is
/// bounded by `vox_offset` plus the voxel bytes.
///
/// # Accepted
/// - magic `n+1\0` at offset 344, either byte order (told by `dim[0]`, as `nifti_io` does).
/// - datatypes uint8, int8, int16, uint16, int32, uint32, int64, uint64, float32, float64
///   (converted per the crate's type policy).
/// - `dim[0]` 1..=7; a 4-D or higher file (fMRI, diffusion) loads one 3-D volume, by default
///   its first ([`crate::detect_and_parse_frame`] picks another), with a note naming the count
///   ([`Loaded::frames`]).
/// - spacing from `pixdim[1..=3]` (zero means unknown: 1, with a note; negative keeps the
///   magnitude); NaN, infinite, or a magnitude outside
///   [`crate::MIN_SPACING`]..=[`crate::MAX_SPACING`] is refused.
/// - `scl_slope`/`scl_inter`: applied (giving f32) unless the slope is 0 (no scaling, per the
///   standard) or `slope == 1 && inter == 0`.
/// - orientation (converted from NIfTI's RAS to LPS by negating `x` and `y`): the sform when
///   `sform_code > 0` (its columns' directions; the spacing stays `pixdim`'s), else the qform
///   when `qform_code > 0` (quaternion `b, c, d` with `a = sqrt(1 - b² - c² - d²)`, `qfac` from
///   `pixdim[0]`, `qoffset`), else the standard's method 1 (voxel axes along R, A, S, origin 0,
///   with a note). A malformed matrix (non-finite, zero or coplanar axes) is refused.
///
/// # Rejected
/// NIfTI pairs (`ni1`, `.hdr`/`.img`), NIfTI-2, Analyze 7.5 (no magic), complex and RGB
/// datatypes, `dim[0]` outside 1..=7 in both byte orders, negative dims, dims past the voxel
/// limit or the byte budget of [`Limits`] (checked from the header, before the gzip stream is
/// inflated past it), `vox_offset` inside the header, truncated data, and non-finite float
/// voxels.
pub fn parse_nifti(bytes: &[u8]) -> Result<Loaded, FormatError> {
    parse(bytes, &Limits::default())
}

/// [`parse_nifti`] within `limits`.
pub(crate) fn parse(bytes: &[u8], limits: &Limits) -> Result<Loaded, FormatError> {
    parse_frame(bytes, limits, 0)
}

/// [`parse`] of the volume `frame` (0-based) of a 4-D file.
pub(crate) fn parse_frame(bytes: &[u8], limits: &Limits, frame: usize) -> Result<Loaded, FormatError> {
    let mut notes = Vec::new();
    if is_gzip(bytes) {
        let mut z = compress::gzip(F, bytes, &limits.inflation);
        let head = z.read_exact_vec(HEADER, "header")?;
        let h = header(&head)?;
        let layout = layout(&h, limits, frame, &mut notes)?;
        // What a .nii.gz inflates: the header, its extensions, the frames before and the voxels.
        let inflated = widen(layout.offset)
            .checked_add(widen(layout.frame_offset))
            .and_then(|n| n.checked_add(widen(layout.bytes)));
        let dims = layout.dims.map(widen);
        limits.check_bytes(
            F,
            &dims,
            || format!("vox_offset {} plus the voxels of {dims:?}", layout.offset),
            inflated,
        )?;
        z.skip(layout.offset.saturating_sub(HEADER), "header extensions")?;
        z.skip(layout.frame_offset, "the frames before the one read")?;
        let data = z.read_exact_vec(layout.bytes, "voxel data")?;
        if layout.extra_volumes == 0 {
            trailing_note(z.finish()?, "voxel data", &mut notes);
        }
        build(&h, &layout, &data, notes)
    } else {
        let h = header(bytes)?;
        let layout = layout(&h, limits, frame, &mut notes)?;
        // The offset is below 1e9 and the bytes within the budget: no overflow on 64-bit targets.
        let start = layout.offset.saturating_add(layout.frame_offset);
        let end = start.saturating_add(layout.bytes);
        if bytes.len() < end {
            return Err(FormatError::truncated(
                F,
                format!("voxel data (vox_offset {} + {} bytes)", start, layout.bytes),
                end,
                bytes.len(),
            ));
        }
        if layout.extra_volumes == 0 {
            trailing_note(bytes.len().saturating_sub(end), "voxel data", &mut notes);
        }
        build(&h, &layout, bytes.get(start..end).unwrap_or_default(), notes)
    }
}

/// Checks the magic (with a precise message for look-alikes) and decodes the header.
fn header(bytes: &[u8]) -> Result<NiftiHeader, FormatError> {
    if matches!(bytes.get(4..8), Some(b"n+2\0" | b"ni2\0")) {
        return Err(FormatError::unsupported(F, "version", "NIfTI-2 (only NIfTI-1 is read)"));
    }
    let Some(head) = bytes.get(..HEADER) else {
        return Err(FormatError::truncated(F, "header", HEADER, bytes.len()));
    };
    match head.get(344..348).unwrap_or_default() {
        b"n+1\0" => {}
        b"ni1\0" => {
            return Err(FormatError::unsupported(
                F,
                "layout",
                "NIfTI pair (`ni1`, .hdr + .img); only single .nii files are read",
            ));
        }
        m => {
            let four = field4(head, 0);
            let size_le = i32::from_le_bytes(four);
            let size_be = i32::from_be_bytes(four);
            let detail = if size_le == 348 || size_be == 348 {
                "sizeof_hdr is 348 but there is no `n+1` magic at offset 344 (Analyze 7.5 is not read)".to_owned()
            } else {
                format!("no `n+1` magic at offset 344 (found {m:02x?})")
            };
            return Err(FormatError::BadMagic { format: F, detail });
        }
    }
    // The byte order is told by dim[0] (offset 40), as nifti_io does: 1..=7 in one of them.
    // Checked here so a bad dim[0] is reported as such, not as a byte-swapped sizeof_hdr.
    let two = field2(head, 40);
    let (dim0_le, dim0_be) = (i16::from_le_bytes(two), i16::from_be_bytes(two));
    if !(1..=7).contains(&dim0_le) && !(1..=7).contains(&dim0_be) {
        return Err(FormatError::field(
            F,
            0,
            "dim[0]",
            format!(
                "{dim0_le} (little-endian) or {dim0_be} (big-endian) is not a dimensionality in 1..=7; \
                 dim[0] also tells the byte order"
            ),
        ));
    }
    let h = NiftiHeader::from_reader(head).map_err(|e| FormatError::BadMagic { format: F, detail: e.to_string() })?;
    if h.sizeof_hdr != 348 {
        return Err(FormatError::field(F, 0, "sizeof_hdr", format!("{} (expected 348)", h.sizeof_hdr)));
    }
    Ok(h)
}

/// Four header bytes at `at` (zeros past the end; the caller has checked the length).
fn field4(head: &[u8], at: usize) -> [u8; 4] {
    let mut out = [0; 4];
    for (o, b) in out.iter_mut().zip(head.iter().skip(at)) {
        *o = *b;
    }
    out
}

/// Two header bytes at `at`.
fn field2(head: &[u8], at: usize) -> [u8; 2] {
    let [a, b, _, _] = field4(head, at);
    [a, b]
}

fn layout(h: &NiftiHeader, limits: &Limits, frame: usize, notes: &mut Vec<String>) -> Result<Layout, FormatError> {
    let ndim = usize::from(h.dim[0]);
    if !(1..=7).contains(&ndim) {
        return Err(FormatError::field(F, 0, "dim[0]", format!("{ndim} is not a dimensionality in 1..=7")));
    }
    let mut all = [1u64; 7];
    for (i, (slot, &raw)) in all.iter_mut().zip(h.dim.iter().skip(1)).enumerate().take(ndim) {
        let d = i16::from_ne_bytes(raw.to_ne_bytes());
        let Ok(d) = u64::try_from(d).map_err(|_| ()).and_then(|d| if d >= 1 { Ok(d) } else { Err(()) }) else {
            return Err(FormatError::field(
                F,
                0,
                format!("dim[{}]", i.saturating_add(1)),
                format!("{d} is not a positive size"),
            ));
        };
        *slot = d;
    }
    let [x, y, z, rest @ ..] = all;
    let dims = [x, y, z];
    // Reject absurd files as a whole, not only the first volume.
    limits.voxels(F, all.get(..ndim.max(3)).unwrap_or(&all))?;
    let extra: u64 = rest.iter().product(); // within the voxel limit, checked just above
    let extra_volumes = usize::try_from(extra.saturating_sub(1)).unwrap_or(usize::MAX);
    if frame > extra_volumes {
        return Err(FormatError::field(
            F,
            0,
            "frame",
            format!("frame {frame} asked for; the file holds frames 0 to {extra_volumes}"),
        ));
    }
    if extra_volumes > 0 {
        notes.push(format!("{ndim}-D NIfTI with {extra} volumes: volume {frame} loaded (frames 0 to {extra_volumes})"));
    }
    let ty = match h.datatype {
        2 => ScalarType::U8,
        4 => ScalarType::I16,
        8 => ScalarType::I32,
        16 => ScalarType::F32,
        64 => ScalarType::F64,
        256 => ScalarType::I8,
        512 => ScalarType::U16,
        768 => ScalarType::U32,
        1024 => ScalarType::I64,
        1280 => ScalarType::U64,
        code => {
            let name = match code {
                1 => "binary (1)",
                32 => "complex64 (32)",
                128 => "RGB24 (128)",
                1536 => "float128 (1536)",
                1792 => "complex128 (1792)",
                2048 => "complex256 (2048)",
                2304 => "RGBA32 (2304)",
                _ => "",
            };
            let value = if name.is_empty() { format!("code {code}") } else { name.to_owned() };
            return Err(FormatError::unsupported(F, "datatype", value));
        }
    };
    if usize::try_from(h.bitpix).ok() != ty.size().checked_mul(8) {
        notes.push(format!("bitpix {} disagrees with datatype {}: using the datatype", h.bitpix, ty.name()));
    }
    let vox = h.vox_offset;
    if !vox.is_finite() || vox.fract() != 0.0 || vox < HEADER as f32 || vox > 1.0e9 {
        return Err(FormatError::field(
            F,
            0,
            "vox_offset",
            format!("{vox} is not a byte offset at or after the 348-byte header"),
        ));
    }
    let offset = vox as usize; // integral, in 348..=1e9: exact
    let Declared { count, bytes } = limits.declare(F, &dims, ty)?;
    let (slope, inter) = (f64::from(h.scl_slope), f64::from(h.scl_inter));
    if scaled(slope, inter) {
        let decoded = widen(count).checked_mul(4);
        limits.check_bytes(F, &dims, || format!("dims {dims:?} scaled to float"), decoded)?;
    }
    let dims = dims.map(|d| usize::try_from(d).unwrap_or(usize::MAX));
    // Within the voxel limit checked above for the whole file.
    let frame_offset = frame.checked_mul(bytes).ok_or_else(|| FormatError::field(F, 0, "frame", "overflows"))?;
    Ok(Layout { dims, count, ty, offset, bytes, extra_volumes, frame_offset })
}

/// Whether `scl_slope`/`scl_inter` scale the voxels (per the standard, a zero slope does not).
fn scaled(slope: f64, inter: f64) -> bool {
    slope != 0.0 && slope.is_finite() && !(slope == 1.0 && inter == 0.0)
}

fn build(h: &NiftiHeader, layout: &Layout, data: &[u8], mut notes: Vec<String>) -> Result<Loaded, FormatError> {
    let endian = match h.endianness {
        Endianness::Little => Endian::Little,
        Endianness::Big => Endian::Big,
    };
    // A zero pixdim (or one past dim[0]) is unknown; NaN, infinity and absurd magnitudes are
    // given values and refused by `geometry::spacing`.
    let pix = |i: usize| {
        let p = f64::from(h.pixdim.get(i).copied().unwrap_or(0.0));
        if p == 0.0 || i > usize::from(h.dim[0]) { None } else { Some(p) }
    };
    let spacing = geometry::spacing(F, "pixdim", 0, [pix(1), pix(2), pix(3)], &mut notes)?;
    let orientation = orientation(h, &mut notes)?;

    let (slope, inter) = (f64::from(h.scl_slope), f64::from(h.scl_inter));
    let voxels = if scaled(slope, inter) {
        let inter = if inter.is_finite() { inter } else { 0.0 };
        convert::decode_scaled(F, data, layout.ty, endian, layout.count, (slope, inter), &mut notes)?
    } else {
        convert::decode(F, data, layout.ty, endian, layout.count, &mut notes)?
    };
    let volume = convert::make_volume(F, layout.dims, spacing, voxels)?.with_orientation(orientation);
    let name = String::from_utf8_lossy(&h.descrip).trim_matches(|c: char| c == '\0' || c.is_whitespace()).to_owned();
    let frames = layout.extra_volumes.saturating_add(1);
    Ok(Loaded {
        volume,
        name,
        format: F,
        source_type: layout.ty,
        notes,
        modality: stated_modality(h.intent_code),
        frames,
    })
}

/// `NIFTI_INTENT_LABEL` (a label map: each value a structure) and `NIFTI_INTENT_NEURONAME` (the
/// same, the values indices into a table of anatomical names) in `intent_code`.
const LABEL_INTENTS: [i16; 2] = [1002, 1003];

/// The modality the header states: a label map for the label intents. NIfTI has no modality
/// field, and its other intents (statistics, vectors, ...) name no kind of scan.
fn stated_modality(intent_code: i16) -> Option<Modality> {
    LABEL_INTENTS.contains(&intent_code).then_some(Modality::Label)
}

/// The orientation the header states: sform when `sform_code > 0`, else qform when
/// `qform_code > 0`, else NIfTI's method 1 (the voxel grid along the RAS axes).
fn orientation(h: &NiftiHeader, notes: &mut Vec<String>) -> Result<Orientation, FormatError> {
    let ras = geometry::Frame::RAS;
    if h.sform_code > 0 {
        let [x, y, z] = [h.srow_x, h.srow_y, h.srow_z].map(|r| r.map(f64::from));
        let columns = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]];
        let field = format!("sform (sform_code {})", h.sform_code);
        return geometry::orientation(F, &field, 0, ras, columns, [x[3], y[3], z[3]], notes);
    }
    if h.qform_code > 0 {
        let (mut b, mut c, mut d) = (f64::from(h.quatern_b), f64::from(h.quatern_c), f64::from(h.quatern_d));
        let field = format!("qform (qform_code {})", h.qform_code);
        if ![b, c, d].iter().all(|v| v.is_finite()) {
            return Err(FormatError::field(F, 0, field, format!("quaternion ({b}, {c}, {d}) is not finite")));
        }
        let bcd = b * b + c * c + d * d;
        // nifti1_io: a rounding-error unit quaternion has a = 0 and b, c, d renormalised.
        let a = if bcd > 1.0 {
            let n = bcd.sqrt();
            (b, c, d) = (b / n, c / n, d / n);
            0.0
        } else {
            (1.0 - bcd).sqrt()
        };
        let r = [
            [a * a + b * b - c * c - d * d, 2.0 * (b * c - a * d), 2.0 * (b * d + a * c)],
            [2.0 * (b * c + a * d), a * a + c * c - b * b - d * d, 2.0 * (c * d - a * b)],
            [2.0 * (b * d - a * c), 2.0 * (c * d + a * b), a * a + d * d - c * c - b * b],
        ];
        let qfac = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let [r0, r1, r2] = r;
        let columns = [[r0[0], r1[0], r2[0]], [r0[1], r1[1], r2[1]], [r0[2] * qfac, r1[2] * qfac, r2[2] * qfac]];
        let origin = [h.quatern_x, h.quatern_y, h.quatern_z].map(f64::from);
        return geometry::orientation(F, &field, 0, ras, columns, origin, notes);
    }
    notes.push(
        "no orientation (qform_code and sform_code are 0): NIfTI method 1, voxel axes along R, A, S with voxel \
         (0, 0, 0) at the origin"
            .into(),
    );
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut quiet = Vec::new();
    geometry::orientation(F, "method 1", 0, ras, identity, [0.0; 3], &mut quiet)
}
