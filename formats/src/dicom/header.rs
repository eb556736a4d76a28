//! One DICOM file: its encoding, and the attributes a volume needs, read into a [`Slice`].

use super::body::{Body, inflate_first};
use super::element::{
    self, Dataset, ElementError, Encoding, Found, PIXEL_DATA, Tag, items, preamble, read_dataset, read_in, tag_name,
};
use super::mosaic::{MosaicInfo, Tile};
use super::syntax::{Compression, TransferSyntax};
use crate::{FormatError, Limits};

pub(crate) const IMAGE_TYPE: Tag = 0x0008_0008;
pub(crate) const MODALITY: Tag = 0x0008_0060;
/// Siemens' private NumberOfImagesInMosaic, and its CSA image header.
const SIEMENS_MOSAIC_IMAGES: Tag = 0x0019_100A;
const SIEMENS_CSA_IMAGE: Tag = 0x0029_1010;
pub(crate) const SERIES_DESCRIPTION: Tag = 0x0008_103E;
pub(crate) const SLICE_THICKNESS: Tag = 0x0018_0050;
pub(crate) const SPACING_BETWEEN_SLICES: Tag = 0x0018_0088;
pub(crate) const SERIES_UID: Tag = 0x0020_000E;
pub(crate) const SERIES_NUMBER: Tag = 0x0020_0011;
pub(crate) const INSTANCE_NUMBER: Tag = 0x0020_0013;
pub(crate) const POSITION: Tag = 0x0020_0032;
pub(crate) const ORIENTATION: Tag = 0x0020_0037;
pub(crate) const SAMPLES_PER_PIXEL: Tag = 0x0028_0002;
pub(crate) const PHOTOMETRIC: Tag = 0x0028_0004;
pub(crate) const NUMBER_OF_FRAMES: Tag = 0x0028_0008;
pub(crate) const ROWS: Tag = 0x0028_0010;
pub(crate) const COLUMNS: Tag = 0x0028_0011;
pub(crate) const PIXEL_SPACING: Tag = 0x0028_0030;
pub(crate) const BITS_ALLOCATED: Tag = 0x0028_0100;
pub(crate) const BITS_STORED: Tag = 0x0028_0101;
pub(crate) const HIGH_BIT: Tag = 0x0028_0102;
pub(crate) const PIXEL_REPRESENTATION: Tag = 0x0028_0103;
pub(crate) const RESCALE_INTERCEPT: Tag = 0x0028_1052;
pub(crate) const RESCALE_SLOPE: Tag = 0x0028_1053;
pub(crate) const RESCALE_TYPE: Tag = 0x0028_1054;
/// Enhanced (multi-frame) objects: the functional groups every frame shares, and each frame's.
pub(crate) const SHARED_GROUPS: Tag = 0x5200_9229;
pub(crate) const PER_FRAME_GROUPS: Tag = 0x5200_9230;
const PLANE_POSITION: Tag = 0x0020_9113;
const PLANE_ORIENTATION: Tag = 0x0020_9116;
const PIXEL_MEASURES: Tag = 0x0028_9110;
const VALUE_TRANSFORMATION: Tag = 0x0028_9145;
/// Most frames one file may hold.
const MAX_FRAMES: usize = 1 << 16;

const KEPT: &[Tag] = &[
    IMAGE_TYPE,
    MODALITY,
    SIEMENS_MOSAIC_IMAGES,
    SERIES_DESCRIPTION,
    SLICE_THICKNESS,
    SPACING_BETWEEN_SLICES,
    SERIES_UID,
    SERIES_NUMBER,
    INSTANCE_NUMBER,
    POSITION,
    ORIENTATION,
    SAMPLES_PER_PIXEL,
    PHOTOMETRIC,
    NUMBER_OF_FRAMES,
    ROWS,
    COLUMNS,
    PIXEL_SPACING,
    BITS_ALLOCATED,
    BITS_STORED,
    HIGH_BIT,
    PIXEL_REPRESENTATION,
    RESCALE_INTERCEPT,
    RESCALE_SLOPE,
    RESCALE_TYPE,
    SIEMENS_CSA_IMAGE,
    SHARED_GROUPS,
    PER_FRAME_GROUPS,
    PIXEL_DATA,
];

/// `(gggg,eeee) Name` for the attributes this reader uses.
pub(crate) fn attr(tag: Tag) -> String {
    let name = match tag {
        MODALITY => "Modality",
        SERIES_DESCRIPTION => "Series Description",
        SLICE_THICKNESS => "Slice Thickness",
        SPACING_BETWEEN_SLICES => "Spacing Between Slices",
        SERIES_UID => "Series Instance UID",
        SERIES_NUMBER => "Series Number",
        INSTANCE_NUMBER => "Instance Number",
        POSITION => "Image Position (Patient)",
        ORIENTATION => "Image Orientation (Patient)",
        SAMPLES_PER_PIXEL => "Samples per Pixel",
        PHOTOMETRIC => "Photometric Interpretation",
        NUMBER_OF_FRAMES => "Number of Frames",
        IMAGE_TYPE => "Image Type",
        SHARED_GROUPS => "Shared Functional Groups Sequence",
        PER_FRAME_GROUPS => "Per-frame Functional Groups Sequence",
        ROWS => "Rows",
        COLUMNS => "Columns",
        PIXEL_SPACING => "Pixel Spacing",
        BITS_ALLOCATED => "Bits Allocated",
        BITS_STORED => "Bits Stored",
        HIGH_BIT => "High Bit",
        PIXEL_REPRESENTATION => "Pixel Representation",
        RESCALE_INTERCEPT => "Rescale Intercept",
        RESCALE_SLOPE => "Rescale Slope",
        RESCALE_TYPE => "Rescale Type",
        PIXEL_DATA => "Pixel Data",
        element::TRANSFER_SYNTAX => "Transfer Syntax UID",
        _ => "",
    };
    if name.is_empty() { tag_name(tag) } else { format!("{} {name}", tag_name(tag)) }
}

/// The error for `file` at `tag`.
pub(crate) fn err(file: &str, tag: Option<Tag>, message: impl Into<String>) -> FormatError {
    FormatError::Dicom {
        file: file.to_owned(),
        tag: tag.map_or_else(|| "data set".to_owned(), attr),
        message: message.into(),
    }
}

/// One file of a set, read up to (not into) its pixels.
#[derive(Clone, Debug)]
pub(crate) struct Slice<'a> {
    pub file: String,
    /// The data set's bytes (the file itself, or its deflated data set, inflated when read).
    pub body: Body<'a>,
    pub syntax: TransferSyntax,
    pub dataset: Dataset,
    pub series_uid: Option<String>,
    pub description: String,
    pub modality: Option<String>,
    pub series_number: Option<i64>,
    pub instance: Option<i64>,
    pub rows: Option<u16>,
    pub columns: Option<u16>,
    pub samples_per_pixel: Option<u16>,
    pub bits_allocated: Option<u16>,
    pub bits_stored: Option<u16>,
    pub high_bit: Option<u16>,
    pub pixel_representation: Option<u16>,
    pub photometric: Option<String>,
    pub frames: Option<i64>,
    pub position: Option<[f64; 3]>,
    pub orientation: Option<[f64; 6]>,
    pub pixel_spacing: Option<[f64; 2]>,
    pub thickness: Option<f64>,
    pub spacing_between: Option<f64>,
    pub slope: Option<f64>,
    pub intercept: Option<f64>,
    pub rescale_type: Option<String>,
    /// The frame of a multi-frame file this slice is (0 for a single-frame file), and the
    /// file's frame count.
    pub frame_index: usize,
    pub frames_in_file: usize,
    /// A Siemens mosaic (Image Type MOSAIC): what it says of its tiles; once split, each slice's
    /// tile.
    pub mosaic: Option<MosaicInfo>,
    pub tile: Option<Tile>,
}

impl Slice<'_> {
    /// Whether the file carries Pixel Data (native or encapsulated).
    pub(crate) fn has_pixels(&self) -> bool {
        self.dataset.fragments.is_some() || self.dataset.get(PIXEL_DATA).is_some()
    }
}

/// Reads `bytes` (named `file`) as DICOM. `Ok(None)`: not a DICOM file at all. A file that starts
/// like DICOM but cannot be read is an error naming it.
pub(crate) fn read_slice<'a>(file: &str, bytes: &'a [u8], limits: &Limits) -> Result<Option<Slice<'a>>, FormatError> {
    let elem = |e: ElementError| err(file, e.tag, e.message);
    let Some(pre) = preamble(bytes).map_err(elem)? else {
        return Ok(None);
    };
    let syntax = match (&pre.transfer_syntax, pre.guessed) {
        (Some(uid), _) => TransferSyntax::from_uid(uid),
        (None, Some(enc)) => TransferSyntax::guessed(enc),
        (None, None) => {
            return Err(err(file, Some(element::TRANSFER_SYNTAX), "the file meta information has no transfer syntax"));
        }
    };
    // A deflated data set is inflated here to read its header, then dropped: its pixels are
    // inflated again, one file at a time, when the volume is assembled.
    let rest = bytes.get(pre.start..).unwrap_or_default();
    let (inflated, body, start) = if syntax.compression == Compression::Deflate {
        let out = inflate_first(file, rest, limits)?;
        let len = out.len();
        (Some(out), Body::Deflated { compressed: rest, len }, 0)
    } else {
        (None, Body::Plain(bytes), pre.start)
    };
    let read: &[u8] = inflated.as_deref().unwrap_or(bytes);
    let dataset = match read_dataset(read, start, syntax.encoding, |t| KEPT.contains(&t)) {
        Ok(d) => d,
        // Without `DICM` the first bytes were only a guess: a file that does not walk as a data
        // set is not DICOM (skipped), not a broken DICOM file.
        Err(_) if pre.guessed.is_some() => return Ok(None),
        Err(e) => return Err(elem(e)),
    };
    let v = Values { file, body: read, dataset: &dataset, big: syntax.encoding.big_endian };
    let slice = Slice {
        series_uid: v.string(SERIES_UID),
        description: v.string(SERIES_DESCRIPTION).unwrap_or_default(),
        modality: v.string(MODALITY),
        series_number: v.int(SERIES_NUMBER)?,
        instance: v.int(INSTANCE_NUMBER)?,
        rows: v.us(ROWS)?,
        columns: v.us(COLUMNS)?,
        samples_per_pixel: v.us(SAMPLES_PER_PIXEL)?,
        bits_allocated: v.us(BITS_ALLOCATED)?,
        bits_stored: v.us(BITS_STORED)?,
        high_bit: v.us(HIGH_BIT)?,
        pixel_representation: v.us(PIXEL_REPRESENTATION)?,
        photometric: v.string(PHOTOMETRIC),
        frames: v.int(NUMBER_OF_FRAMES)?,
        position: v.decimals::<3>(POSITION)?,
        orientation: v.decimals::<6>(ORIENTATION)?,
        pixel_spacing: v.decimals::<2>(PIXEL_SPACING)?,
        thickness: v.decimals::<1>(SLICE_THICKNESS)?.map(|[x]| x),
        spacing_between: v.decimals::<1>(SPACING_BETWEEN_SLICES)?.map(|[x]| x),
        slope: v.decimals::<1>(RESCALE_SLOPE)?.map(|[x]| x),
        intercept: v.decimals::<1>(RESCALE_INTERCEPT)?.map(|[x]| x),
        rescale_type: v.string(RESCALE_TYPE),
        file: file.to_owned(),
        syntax,
        dataset: Dataset::default(),
        body: Body::Plain(&[]),
        frame_index: 0,
        frames_in_file: 1,
        mosaic: None,
        tile: None,
    };
    let mosaic = v.string(IMAGE_TYPE).filter(|t| t.split('\\').any(|p| p.trim() == "MOSAIC")).map(|_| {
        let mut info = v.raw(SIEMENS_CSA_IMAGE).map(|(_, b)| super::mosaic::csa(b)).unwrap_or_default();
        if info.images.is_none() {
            info.images = v.us(SIEMENS_MOSAIC_IMAGES).ok().flatten().map(usize::from);
        }
        info
    });
    let slice = Slice { mosaic, ..slice };
    Ok(Some(Slice { body, dataset, ..slice }))
}

/// The frames of a file as slices: the file itself when it holds one frame; else one slice a
/// frame, each with its own position, orientation, pixel spacing, thickness and rescale (the
/// per-frame functional groups over the shared ones, as enhanced CT and MR objects state them),
/// or, for a multi-frame file without functional groups, positions one Spacing Between Slices
/// apart along the normal from the file's position. The frame count is checked against the pixel
/// data before a slice is made.
pub(crate) fn split_frames<'a>(slice: Slice<'a>, notes: &mut Vec<String>) -> Result<Vec<Slice<'a>>, FormatError> {
    let file = slice.file.clone();
    let n = match slice.frames {
        None | Some(1) => return Ok(vec![slice]),
        Some(n) => usize::try_from(n)
            .ok()
            .filter(|&n| (1..=MAX_FRAMES).contains(&n))
            .ok_or_else(|| err(&file, Some(NUMBER_OF_FRAMES), format!("{n} frames; 1 to {MAX_FRAMES} are read")))?,
    };
    if !slice.has_pixels() {
        return Ok(vec![slice]);
    }
    // Every frame must be there: the fragments (one a frame), or the native bytes.
    let frame_bytes = usize::from(slice.rows.unwrap_or(0))
        .saturating_mul(usize::from(slice.columns.unwrap_or(0)))
        .saturating_mul(usize::from(slice.bits_allocated.unwrap_or(8) / 8).max(1))
        .saturating_mul(usize::from(slice.samples_per_pixel.unwrap_or(1)).max(1));
    match &slice.dataset.fragments {
        Some(f) if f.len() != n => {
            return Err(err(
                &file,
                Some(PIXEL_DATA),
                format!("{} fragments for {n} frames: a multi-frame file is read one fragment a frame", f.len()),
            ));
        }
        Some(_) => {}
        None => {
            let len = slice.dataset.get(PIXEL_DATA).map_or(0, |f| f.value.len());
            let need = frame_bytes.saturating_mul(n);
            if len < need {
                return Err(err(&file, Some(PIXEL_DATA), format!("{len} bytes for {n} frames of {frame_bytes} bytes")));
            }
        }
    }
    let body = slice.body.bytes(&file)?;
    let enc = slice.syntax.encoding;
    let elem = |e: ElementError| err(&file, e.tag, e.message);
    let groups = |tag: Tag| -> Result<Vec<std::ops::Range<usize>>, FormatError> {
        match slice.dataset.get(tag) {
            Some(f) => items(&body, f.value.clone(), enc, tag, n).map_err(elem),
            None => Ok(Vec::new()),
        }
    };
    let shared = groups(SHARED_GROUPS)?;
    let per_frame = groups(PER_FRAME_GROUPS)?;
    if !per_frame.is_empty() && per_frame.len() != n {
        return Err(err(&file, Some(PER_FRAME_GROUPS), format!("{} items for {n} frames", per_frame.len())));
    }
    let shared = shared.first().cloned();
    let mut out = Vec::with_capacity(n);
    let mut from_groups = false;
    for k in 0..n {
        let mut s = slice.clone();
        s.frame_index = k;
        s.frames_in_file = n;
        s.frames = Some(1);
        s.instance = Some(i64::try_from(k).unwrap_or(i64::MAX).saturating_add(1));
        s.file = format!("{file} (frame {})", k.saturating_add(1));
        // The shared groups first, then this frame's over them.
        for item in shared.iter().chain(per_frame.get(k)) {
            from_groups |= apply_groups(&mut s, &body, item.clone(), enc)?;
        }
        out.push(s);
    }
    if from_groups {
        notes.push(format!("`{file}`: a multi-frame object of {n} frames, their geometry from its functional groups"));
    } else {
        // A multi-frame file without functional groups: frames one spacing apart along the normal.
        let (Some(p), Some(o)) = (slice.position, slice.orientation) else {
            return Err(err(
                &file,
                Some(PER_FRAME_GROUPS),
                format!(
                    "{n} frames without per-frame positions (no functional groups, no Image Position and Orientation)"
                ),
            ));
        };
        let step = slice.spacing_between.or(slice.thickness).filter(|s| *s > 0.0).ok_or_else(|| {
            err(
                &file,
                Some(SPACING_BETWEEN_SLICES),
                format!("{n} frames without per-frame positions and no spacing between them"),
            )
        })?;
        let normal = cross3([o[0], o[1], o[2]], [o[3], o[4], o[5]]);
        for (k, s) in out.iter_mut().enumerate() {
            let t = step * k as f64;
            s.position = Some([p[0] + normal[0] * t, p[1] + normal[1] * t, p[2] + normal[2] * t]);
        }
        notes.push(format!("`{file}`: {n} frames without functional groups, taken {step} mm apart along the normal"));
    }
    Ok(out)
}

/// The slices of the mosaic `slice` (`images` tiles), each placed in patient space.
pub(crate) fn split_mosaic<'a>(
    slice: Slice<'a>,
    info: &MosaicInfo,
    notes: &mut Vec<String>,
) -> Result<Vec<Slice<'a>>, FormatError> {
    let file = slice.file.clone();
    let Some(n) = info.images.filter(|&n| (1..=1024).contains(&n)) else {
        return Err(err(
            &file,
            Some(IMAGE_TYPE),
            "a MOSAIC without NumberOfImagesInMosaic (CSA header or (0019,100A))",
        ));
    };
    let grid = (1..=32usize).find(|g| g.saturating_mul(*g) >= n).unwrap_or(32);
    let (rows, columns) = (slice.rows.unwrap_or(0), slice.columns.unwrap_or(0));
    let g16 = u16::try_from(grid).unwrap_or(u16::MAX);
    let (tr, tc) = (rows.checked_div(g16).unwrap_or(0), columns.checked_div(g16).unwrap_or(0));
    if tr == 0 || tc == 0 || tr.saturating_mul(g16) != rows || tc.saturating_mul(g16) != columns {
        return Err(err(
            &file,
            Some(ROWS),
            format!("a {rows} x {columns} mosaic is not a {grid} x {grid} grid of {n} tiles"),
        ));
    }
    let (Some(p), Some(o), Some(ps)) = (slice.position, slice.orientation, slice.pixel_spacing) else {
        return Err(err(&file, Some(POSITION), "a mosaic needs Image Position, Orientation and Pixel Spacing"));
    };
    let row = [o[0], o[1], o[2]];
    let col = [o[3], o[4], o[5]];
    let [r0, r1, r2] = row;
    let [c0, c1, c2] = col;
    let cross = [r1 * c2 - r2 * c1, r2 * c0 - r0 * c2, r0 * c1 - r1 * c0];
    let normal = info.normal.unwrap_or(cross);
    let step = slice.spacing_between.or(slice.thickness).filter(|s| *s > 0.0).ok_or_else(|| {
        err(&file, Some(SPACING_BETWEEN_SLICES), "a mosaic needs Spacing Between Slices or Slice Thickness")
    })?;
    // The first tile's corner: half the size difference along rows (columns direction) and columns.
    let dx = f64::from(columns.saturating_sub(tc)) / 2.0 * ps[1];
    let dy = f64::from(rows.saturating_sub(tr)) / 2.0 * ps[0];
    let mut first = [0.0; 3];
    for (((f, &pa), &ra), &ca) in first.iter_mut().zip(&p).zip(&row).zip(&col) {
        *f = pa + ra * dx + ca * dy;
    }
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let mut s = slice.clone();
        let t = step * k as f64;
        let mut at = first;
        for (x, &d) in at.iter_mut().zip(&normal) {
            *x += d * t;
        }
        s.position = Some(at);
        s.rows = Some(tr);
        s.columns = Some(tc);
        s.tile = Some(Tile { rows, columns, grid, index: k });
        s.instance = Some(i64::try_from(k).unwrap_or(i64::MAX).saturating_add(1));
        s.file = format!("{file} (tile {})", k.saturating_add(1));
        out.push(s);
    }
    let from = if info.normal.is_some() { "the CSA header's slice normal" } else { "the orientation's normal" };
    notes.push(format!(
        "`{file}`: a Siemens mosaic of {n} slices ({grid} x {grid} tiles of {tc} x {tr}), {step} mm apart along {from}"
    ));
    Ok(out)
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// Applies the functional groups of one item (`bytes[item]`) to `s`; whether it held any.
fn apply_groups(
    s: &mut Slice<'_>,
    bytes: &[u8],
    item: std::ops::Range<usize>,
    enc: Encoding,
) -> Result<bool, FormatError> {
    let file = s.file.clone();
    let elem = |e: ElementError| err(&file, e.tag, e.message);
    let groups = [PLANE_POSITION, PLANE_ORIENTATION, PIXEL_MEASURES, VALUE_TRANSFORMATION];
    let outer = read_in(bytes, item, enc, |t| groups.contains(&t)).map_err(elem)?;
    let mut any = false;
    for g in groups {
        let Some(f) = outer.get(g) else { continue };
        let Some(first) = items(bytes, f.value.clone(), enc, g, 1).map_err(elem)?.into_iter().next() else { continue };
        let inner = read_in(bytes, first, enc, |t| KEPT.contains(&t)).map_err(elem)?;
        let v = Values { file: &file, body: bytes, dataset: &inner, big: enc.big_endian };
        any = true;
        match g {
            PLANE_POSITION => s.position = v.decimals::<3>(POSITION)?.or(s.position),
            PLANE_ORIENTATION => s.orientation = v.decimals::<6>(ORIENTATION)?.or(s.orientation),
            PIXEL_MEASURES => {
                s.pixel_spacing = v.decimals::<2>(PIXEL_SPACING)?.or(s.pixel_spacing);
                s.thickness = v.decimals::<1>(SLICE_THICKNESS)?.map(|[x]| x).or(s.thickness);
                s.spacing_between = v.decimals::<1>(SPACING_BETWEEN_SLICES)?.map(|[x]| x).or(s.spacing_between);
            }
            _ => {
                s.slope = v.decimals::<1>(RESCALE_SLOPE)?.map(|[x]| x).or(s.slope);
                s.intercept = v.decimals::<1>(RESCALE_INTERCEPT)?.map(|[x]| x).or(s.intercept);
                s.rescale_type = v.string(RESCALE_TYPE).or(s.rescale_type.take());
            }
        }
    }
    Ok(any)
}

/// Typed access to the kept elements.
struct Values<'b> {
    file: &'b str,
    body: &'b [u8],
    dataset: &'b Dataset,
    big: bool,
}

impl Values<'_> {
    fn raw(&self, tag: Tag) -> Option<(&Found, &[u8])> {
        let f = self.dataset.get(tag)?;
        Some((f, self.body.get(f.value.clone()).unwrap_or_default()))
    }

    fn string(&self, tag: Tag) -> Option<String> {
        self.raw(tag).map(|(_, b)| element::text(b)).filter(|s| !s.is_empty())
    }

    /// An unsigned short (US). An empty value is absent.
    fn us(&self, tag: Tag) -> Result<Option<u16>, FormatError> {
        let Some((f, b)) = self.raw(tag) else { return Ok(None) };
        if b.is_empty() {
            return Ok(None);
        }
        if f.vr.is_some_and(|vr| &vr != b"US" && &vr != b"SS") {
            return Err(err(self.file, Some(tag), format!("value representation {} instead of US", vr_text(f.vr))));
        }
        let Ok([a, c]) = <[u8; 2]>::try_from(b) else {
            return Err(err(self.file, Some(tag), format!("{} bytes where a 2-byte US value belongs", b.len())));
        };
        Ok(Some(if self.big { u16::from_be_bytes([a, c]) } else { u16::from_le_bytes([a, c]) }))
    }

    /// An integer string (IS).
    fn int(&self, tag: Tag) -> Result<Option<i64>, FormatError> {
        let Some(s) = self.string(tag) else { return Ok(None) };
        let first = s.split('\\').next().unwrap_or_default().trim();
        first
            .parse::<i64>()
            .map(Some)
            .map_err(|_| err(self.file, Some(tag), format!("`{}` is not an integer string", crate::error::shown(&s))))
    }

    /// `N` decimal strings (DS) separated by `\`, each finite.
    fn decimals<const N: usize>(&self, tag: Tag) -> Result<Option<[f64; N]>, FormatError> {
        let Some(s) = self.string(tag) else { return Ok(None) };
        let bad = |why: &str| err(self.file, Some(tag), format!("`{}` {why}", crate::error::shown(&s)));
        let mut out = [0.0; N];
        let mut parts = s.split('\\');
        for o in &mut out {
            let p = parts.next().ok_or_else(|| bad(&format!("has fewer than {N} values")))?;
            let x: f64 = p.trim().parse().map_err(|_| bad("is not a list of decimal strings"))?;
            if !x.is_finite() {
                return Err(bad("has a value that is not finite"));
            }
            *o = x;
        }
        if N > 1 && parts.next().is_some() {
            return Err(bad(&format!("has more than {N} values")));
        }
        Ok(Some(out))
    }
}

fn vr_text(vr: Option<[u8; 2]>) -> String {
    vr.map_or_else(String::new, |v| String::from_utf8_lossy(&v).into_owned())
}
