//! One DICOM file: its encoding, and the attributes a volume needs, read into a [`Slice`].

use super::body::{Body, inflate_first};
use super::element::{self, Dataset, ElementError, Found, PIXEL_DATA, Tag, preamble, read_dataset, tag_name};
use super::syntax::{Compression, TransferSyntax};
use crate::{FormatError, Limits};

pub(crate) const MODALITY: Tag = 0x0008_0060;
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

const KEPT: &[Tag] = &[
    MODALITY,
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
    };
    Ok(Some(Slice { body, dataset, ..slice }))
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
