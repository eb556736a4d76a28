//! A set of DICOM files: grouped into series by Series Instance UID, one series checked
//! (sizes, orientation, positions, spacing) and stacked into a volume in LPS patient space.

use std::collections::BTreeMap;

use voxcast_core::{Modality, Orientation, VoxelData};

use super::element::PIXEL_DATA;
use super::header::{self as h, Slice, attr, err, read_slice};
use super::pixels::{self, Layout};
use super::regrid;
use crate::convert::make_volume;
use crate::error::widen;
use crate::{Format, FormatError, Limits, Loaded, ScalarType, geometry};

/// One series of a set of files, as [`crate::list_dicom_series`] lists it.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub struct DicomSeries {
    /// Series Instance UID (0020,000E); empty for files that lack it.
    pub uid: String,
    /// Series Description (0008,103E), or empty.
    pub description: String,
    /// Modality (0008,0060) as written (`CT`, `MR`, …), or empty.
    pub modality: String,
    /// Series Number (0020,0011).
    pub number: Option<i64>,
    /// Files with pixel data (slices).
    pub slices: usize,
    /// Files of the series without pixel data.
    pub non_image: usize,
    /// Columns, rows and slices, when the first image states its size.
    pub dims: Option<[usize; 3]>,
}

/// The series of a set and the files that were not DICOM.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub struct DicomListing {
    /// Series in the order [`crate::parse_dicom_series`] prefers them: the default first.
    pub series: Vec<DicomSeries>,
    /// Names of the files that are not DICOM (skipped).
    pub skipped: Vec<String>,
}

impl DicomSeries {
    /// The series as a reader names it: number, description, modality and image count, then the
    /// UID (what the API's series choice takes), e.g. `#7 "T1 small" (MR, 2 images; UID 1.2.3)`.
    #[must_use]
    pub fn label(&self) -> String {
        let mut s = String::new();
        if let Some(n) = self.number {
            s.push_str(&format!("#{n} "));
        }
        if !self.description.trim().is_empty() {
            s.push_str(&format!("\"{}\" ", crate::error::shown(self.description.trim())));
        }
        let modality = if self.modality.trim().is_empty() { "modality not stated" } else { self.modality.trim() };
        let images = if self.slices == 1 { "1 image".to_owned() } else { format!("{} images", self.slices) };
        let uid =
            if self.uid.is_empty() { "no UID".to_owned() } else { format!("UID {}", crate::error::shown(&self.uid)) };
        s.push_str(&format!("({modality}, {images}; {uid})"));
        s
    }
}

/// Reads every file; non-DICOM files are skipped, grouped per series UID.
struct Set<'a> {
    groups: BTreeMap<String, Vec<Slice<'a>>>,
    skipped: Vec<String>,
    /// What reading the files said (multi-frame objects split into their frames).
    notes: Vec<String>,
}

fn read_set<'a, S: AsRef<str>, B: AsRef<[u8]>>(files: &'a [(S, B)], limits: &Limits) -> Result<Set<'a>, FormatError> {
    let mut groups: BTreeMap<String, Vec<Slice<'a>>> = BTreeMap::new();
    let mut skipped = Vec::new();
    let mut notes = Vec::new();
    // A series of mosaics is a run of volumes (time points): its first by instance number is read.
    let mut mosaics: BTreeMap<String, (Slice<'a>, usize)> = BTreeMap::new();
    for (name, bytes) in files {
        match read_slice(name.as_ref(), bytes.as_ref(), limits)? {
            Some(s) if s.mosaic.is_some() && s.has_pixels() => {
                let uid = s.series_uid.clone().unwrap_or_default();
                match mosaics.get_mut(&uid) {
                    Some((kept, count)) => {
                        *count = count.saturating_add(1);
                        if (s.instance, &s.file) < (kept.instance, &kept.file) {
                            *kept = s;
                        }
                    }
                    None => {
                        mosaics.insert(uid, (s, 1));
                    }
                }
            }
            Some(s) => {
                let group = groups.entry(s.series_uid.clone().unwrap_or_default()).or_default();
                group.extend(super::header::split_frames(s, &mut notes)?);
            }
            None => skipped.push(name.as_ref().to_owned()),
        }
    }
    for (uid, (s, count)) in mosaics {
        if count > 1 {
            notes.push(format!("{count} mosaic volumes (time points) in the series: the first, `{}`, read", s.file));
        }
        let info = s.mosaic.clone().unwrap_or_default();
        let tiles = super::header::split_mosaic(s, &info, &mut notes)?;
        groups.entry(uid).or_default().extend(tiles);
    }
    if groups.is_empty() {
        return Err(FormatError::BadMagic {
            format: Format::Dicom,
            detail: format!(
                "none of the {} files is DICOM (no `DICM` at byte 128 and no data set at byte 0)",
                files.len()
            ),
        });
    }
    Ok(Set { groups, skipped, notes })
}

fn describe(uid: &str, slices: &[Slice<'_>]) -> DicomSeries {
    let images: Vec<&Slice<'_>> = slices.iter().filter(|s| s.has_pixels()).collect();
    let first = images.first().copied().or(slices.first());
    let dims = images.first().and_then(|s| Some([usize::from(s.columns?), usize::from(s.rows?), images.len()]));
    DicomSeries {
        uid: uid.to_owned(),
        description: first.map(|s| s.description.clone()).unwrap_or_default(),
        modality: first.and_then(|s| s.modality.clone()).unwrap_or_default(),
        number: first.and_then(|s| s.series_number),
        slices: images.len(),
        non_image: slices.len().saturating_sub(images.len()),
        dims,
    }
}

/// Default first: most slices, then lowest series number, then UID.
fn ordered(set: &Set<'_>) -> Vec<DicomSeries> {
    let mut v: Vec<DicomSeries> = set.groups.iter().map(|(uid, s)| describe(uid, s)).collect();
    v.sort_by(|a, b| {
        b.slices
            .cmp(&a.slices)
            .then(a.number.unwrap_or(i64::MAX).cmp(&b.number.unwrap_or(i64::MAX)))
            .then(a.uid.cmp(&b.uid))
    });
    v
}

pub(crate) fn list<S: AsRef<str>, B: AsRef<[u8]>>(
    files: &[(S, B)],
    limits: &Limits,
) -> Result<DicomListing, FormatError> {
    let set = read_set(files, limits)?;
    Ok(DicomListing { series: ordered(&set), skipped: set.skipped })
}

pub(crate) fn load<S: AsRef<str>, B: AsRef<[u8]>>(
    files: &[(S, B)],
    uid: Option<&str>,
    limits: &Limits,
) -> Result<Loaded, FormatError> {
    let mut set = read_set(files, limits)?;
    let order = ordered(&set);
    let chosen = match uid {
        Some(u) => u.to_owned(),
        None => order.first().map(|s| s.uid.clone()).unwrap_or_default(),
    };
    let mut notes = std::mem::take(&mut set.notes);
    if !set.skipped.is_empty() {
        let n = set.skipped.len();
        let what =
            if n == 1 { "1 file is not DICOM and was".to_owned() } else { format!("{n} files are not DICOM and were") };
        notes.push(format!("{what} skipped: {}", shown_list(&set.skipped)));
    }
    if order.len() > 1 {
        let loaded = order.iter().find(|s| s.uid == chosen).map_or_else(|| chosen.clone(), DicomSeries::label);
        let others: Vec<String> = order.iter().filter(|s| s.uid != chosen).map(DicomSeries::label).collect();
        notes.push(format!("the set holds {} series; loaded {loaded}, not {}", order.len(), others.join("; ")));
    }
    let Some(slices) = set.groups.remove(&chosen) else {
        let known: Vec<&str> = order.iter().map(|s| s.uid.as_str()).collect();
        return Err(FormatError::Dicom {
            file: "(the set)".into(),
            tag: attr(h::SERIES_UID),
            message: format!("no series `{}` in the set; it holds {}", crate::error::shown(&chosen), known.join(", ")),
        });
    };
    assemble(slices, limits, notes)
}

fn shown_list(names: &[String]) -> String {
    let mut s: Vec<&str> = names.iter().take(5).map(String::as_str).collect();
    if names.len() > 5 {
        s.push("…");
    }
    s.join(", ")
}

fn need<T: Copy>(s: &Slice<'_>, v: Option<T>, tag: u32) -> Result<T, FormatError> {
    v.ok_or_else(|| err(&s.file, Some(tag), "required attribute is missing"))
}

/// Geometry tolerances: positions and spacings agree when within 1 % of the slice spacing (at
/// least 0.001 mm); direction cosines when within 1e-4.
const REL_TOL: f64 = 0.01;
const ABS_TOL_MM: f64 = 1e-3;
const COSINE_TOL: f64 = 1e-4;

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[allow(clippy::indexing_slicing)] // fixed-size arrays indexed by constants only (checked at compile time)
fn split_iop(o: [f64; 6]) -> ([f64; 3], [f64; 3]) {
    ([o[0], o[1], o[2]], [o[3], o[4], o[5]])
}

fn assemble(mut slices: Vec<Slice<'_>>, limits: &Limits, mut notes: Vec<String>) -> Result<Loaded, FormatError> {
    // By name first, so that the reference file (the first) and the file an error names (the
    // first by name that differs from it) do not depend on the order the files came in.
    slices.sort_by(|a, b| a.file.cmp(&b.file));
    // Every file must be an image, and state what a volume needs.
    for s in &slices {
        if s.series_uid.is_none() {
            return Err(err(&s.file, Some(h::SERIES_UID), "required attribute is missing"));
        }
        if !s.has_pixels() {
            return Err(err(
                &s.file,
                Some(PIXEL_DATA),
                "missing: the file is not an image (a report, presentation state or other non-image object) \
                 but belongs to the image series",
            ));
        }
    }
    let first = slices.first().ok_or_else(|| err("(the set)", Some(h::SERIES_UID), "the series has no files"))?;
    let rows = need(first, first.rows, h::ROWS)?;
    let columns = need(first, first.columns, h::COLUMNS)?;
    let bits_allocated = need(first, first.bits_allocated, h::BITS_ALLOCATED)?;
    let pixel_rep = need(first, first.pixel_representation, h::PIXEL_REPRESENTATION)?;
    let photometric = need(first, first.photometric.as_deref(), h::PHOTOMETRIC)?.to_owned();
    let samples = need(first, first.samples_per_pixel, h::SAMPLES_PER_PIXEL)?;
    let bits_stored = first.bits_stored.unwrap_or(bits_allocated);
    let high_bit = first.high_bit.unwrap_or(bits_stored.saturating_sub(1));
    let file0 = first.file.clone();
    if samples != 1 {
        return Err(err(
            &file0,
            Some(h::SAMPLES_PER_PIXEL),
            format!("{samples}: only one sample a pixel (grey-scale) is read"),
        ));
    }
    if !matches!(photometric.as_str(), "MONOCHROME1" | "MONOCHROME2") {
        return Err(err(
            &file0,
            Some(h::PHOTOMETRIC),
            format!("`{photometric}`: only MONOCHROME1 and MONOCHROME2 are read"),
        ));
    }
    if photometric == "MONOCHROME1" {
        notes.push(
            "MONOCHROME1: values kept as stored (the display convention, white for low values, is not applied)".into(),
        );
    }
    if !matches!(bits_allocated, 8 | 16 | 32) {
        return Err(err(&file0, Some(h::BITS_ALLOCATED), format!("{bits_allocated}: only 8, 16 and 32 are read")));
    }
    if bits_stored == 0 || bits_stored > bits_allocated {
        return Err(err(&file0, Some(h::BITS_STORED), format!("{bits_stored} with Bits Allocated {bits_allocated}")));
    }
    if high_bit != bits_stored.saturating_sub(1) {
        return Err(err(&file0, Some(h::HIGH_BIT), format!("{high_bit}: only High Bit = Bits Stored - 1 is read")));
    }
    if pixel_rep > 1 {
        return Err(err(
            &file0,
            Some(h::PIXEL_REPRESENTATION),
            format!("{pixel_rep}: must be 0 (unsigned) or 1 (signed)"),
        ));
    }
    let pixel_spacing = first.pixel_spacing;
    let orientation0 = first.orientation;
    for s in &slices {
        let same = |tag: u32, a: Option<u16>, b: u16| -> Result<(), FormatError> {
            match a {
                None => Err(err(&s.file, Some(tag), "required attribute is missing")),
                Some(v) if v != b => Err(err(
                    &s.file,
                    Some(tag),
                    format!("{v} differs from the {b} of `{file0}`: the series mixes image sizes or types"),
                )),
                Some(_) => Ok(()),
            }
        };
        same(h::ROWS, s.rows, rows)?;
        same(h::COLUMNS, s.columns, columns)?;
        same(h::BITS_ALLOCATED, s.bits_allocated, bits_allocated)?;
        same(h::BITS_STORED, s.bits_stored.or(s.bits_allocated), bits_stored)?;
        same(h::PIXEL_REPRESENTATION, s.pixel_representation, pixel_rep)?;
        same(h::SAMPLES_PER_PIXEL, s.samples_per_pixel, samples)?;
        if s.photometric.as_deref() != Some(photometric.as_str()) {
            return Err(err(&s.file, Some(h::PHOTOMETRIC), format!("differs from `{photometric}` of `{file0}`")));
        }
        if let Some(frames) = s.frames.filter(|&f| f != 1) {
            return Err(err(
                &s.file,
                Some(h::NUMBER_OF_FRAMES),
                format!("{frames}: multi-frame images are not read; a series is one single-frame file a slice"),
            ));
        }
        match (s.orientation, orientation0) {
            (Some(a), Some(b)) if a.iter().zip(&b).any(|(x, y)| (x - y).abs() > COSINE_TOL) => {
                return Err(err(
                    &s.file,
                    Some(h::ORIENTATION),
                    format!("{a:?} differs from {b:?} of `{file0}`: the series mixes orientations"),
                ));
            }
            (None, _) if slices.len() > 1 => {
                return Err(err(&s.file, Some(h::ORIENTATION), "required attribute is missing"));
            }
            _ => {}
        }
        match (s.pixel_spacing, pixel_spacing) {
            (Some(a), Some(b)) if a.iter().zip(&b).any(|(x, y)| (x - y).abs() > 1e-4 * x.abs().max(1.0)) => {
                return Err(err(&s.file, Some(h::PIXEL_SPACING), format!("{a:?} differs from {b:?} of `{file0}`")));
            }
            (None, Some(_)) | (Some(_), None) => {
                return Err(err(
                    &s.file,
                    Some(h::PIXEL_SPACING),
                    format!("present in only some files (compare `{file0}`)"),
                ));
            }
            _ => {}
        }
        if slices.len() > 1 && s.position.is_none() {
            return Err(err(&s.file, Some(h::POSITION), "required attribute is missing"));
        }
    }

    // Directions: i along the row cosines, j along the column cosines, k along the positions.
    let (row, col) = match orientation0 {
        Some(o) => split_iop(o),
        None => {
            notes.push("no Image Orientation (Patient): axial assumed (rows along L, columns along P)".into());
            ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        }
    };
    let normal = cross(row, col);
    let nlen = dot(normal, normal).sqrt();
    let orthogonal = (dot(row, row).sqrt() - 1.0).abs() < 1e-2
        && (dot(col, col).sqrt() - 1.0).abs() < 1e-2
        && dot(row, col).abs() < 1e-2;
    if !(nlen > 0.5 && orthogonal) {
        return Err(err(&file0, Some(h::ORIENTATION), format!("{row:?} {col:?} are not two orthogonal unit vectors")));
    }
    let normal = scale(normal, 1.0 / nlen);
    // Sort along the normal (Instance Number breaks ties so that duplicates are reported stably).
    slices.sort_by(|a, b| {
        let da = a.position.map_or(0.0, |p| dot(p, normal));
        let db = b.position.map_or(0.0, |p| dot(p, normal));
        da.total_cmp(&db).then(a.instance.cmp(&b.instance)).then(a.file.cmp(&b.file))
    });
    let n = slices.len();
    let positions: Vec<[f64; 3]> = slices.iter().map(|s| s.position.unwrap_or([0.0; 3])).collect();
    let origin = positions.first().copied().unwrap_or([0.0; 3]);
    // The stack's direction and spacing, and when the slices are tilted or unevenly spaced their
    // heights along the normal, in-plane displacements and the regular grid's slice count (the
    // voxels are resampled below, onto a grid along the normal).
    let (kdir, kspacing, regridded) = if n > 1 {
        let gaps: Vec<f64> = positions
            .windows(2)
            .map(|p| match p {
                [a, b] => dot(sub(*b, *a), normal),
                _ => 0.0,
            })
            .collect();
        for ((pair, files), &gap) in positions.windows(2).zip(slices.windows(2)).zip(&gaps) {
            if let (Some(a), Some(fa), Some(fb)) = (pair.first(), files.first(), files.get(1)) {
                if gap < ABS_TOL_MM {
                    return Err(err(
                        &format!("{} and {}", fa.file, fb.file),
                        Some(h::POSITION),
                        format!(
                            "duplicate slice position {a:?} along the normal: the series holds the same slice twice"
                        ),
                    ));
                }
            }
        }
        // The smallest step is the reference: a missing slice shows as a step a whole number of
        // times larger between regular ones; steps of different sizes otherwise are resampled.
        let reference = gaps.iter().copied().fold(f64::INFINITY, f64::min);
        let tol = (REL_TOL * reference).max(ABS_TOL_MM);
        let spacing = regrid::classify(&gaps, tol);
        if let regrid::Spacing::Missing { index, multiple } = spacing {
            let (fa, fb) = (slices.get(index), slices.get(index.saturating_add(1)));
            let gap = gaps.get(index).copied().unwrap_or(reference);
            return Err(err(
                &format!("{} and {}", fa.map_or("?", |s| &s.file), fb.map_or("?", |s| &s.file)),
                Some(h::POSITION),
                format!(
                    "uneven slice spacing: these neighbours are {gap:.4} mm apart, {multiple} times the smallest step in \
                     the series ({reference:.4} mm, tolerance {tol:.4} mm): {} missing slice(s), or slices of different \
                     series",
                    multiple.saturating_sub(1)
                ),
            ));
        }
        let last = positions.last().copied().unwrap_or(origin);
        let span = dot(sub(last, origin), sub(last, origin)).sqrt();
        let dir = scale(sub(last, origin), 1.0 / span);
        // Every position on the line from the first to the last.
        for (&b, fb) in positions.iter().zip(&slices) {
            let t = dot(sub(b, origin), dir);
            let off = sub(sub(b, origin), scale(dir, t));
            if dot(off, off).sqrt() > tol {
                return Err(err(
                    &fb.file,
                    Some(h::POSITION),
                    format!("{b:?} is {:.4} mm off the line through the other slices' positions", dot(off, off).sqrt()),
                ));
            }
        }
        // Heights along the normal and displacements in the slices' plane: a gantry tilt
        // displaces each slice in its plane by its height times the tilt's tangent.
        let heights: Vec<f64> = positions.iter().map(|&p| dot(sub(p, origin), normal)).collect();
        let offsets: Vec<[f64; 2]> =
            positions.iter().map(|&p| [dot(sub(p, origin), row), dot(sub(p, origin), col)]).collect();
        let [ps_row, ps_col] = pixel_spacing.unwrap_or([1.0, 1.0]);
        let pixel = [ps_col, ps_row];
        let stack = regrid::Stack {
            heights: &heights,
            offsets: &offsets,
            pixel,
            columns: usize::from(columns),
            rows: usize::from(rows),
        };
        let tilt = dot(dir, normal).clamp(-1.0, 1.0).acos().to_degrees();
        let tilted = stack.tilted();
        let uneven = matches!(spacing, regrid::Spacing::Uneven { .. });
        if !tilted && !uneven {
            if tilt > 0.01 {
                notes.push(format!(
                    "slices are stacked {tilt:.2} degrees off their normal (less than a hundredth of a pixel \
                     across the stack): kept as they are"
                ));
            }
            let k = span / (n.saturating_sub(1).max(1) as f64);
            notes.push(format!(
                "{n} slices sorted by Image Position (Patient) along the slice normal; spacing {k:.4} mm from the positions"
            ));
            (dir, k, None)
        } else {
            let height = heights.last().copied().unwrap_or(0.0);
            let smallest = if uneven { reference } else { height / (n.saturating_sub(1).max(1) as f64) };
            let count = regrid::grid_count(height, smallest).ok_or_else(|| {
                err(
                    &file0,
                    Some(h::POSITION),
                    format!(
                        "uneven slice spacing over {height:.4} mm at a smallest step of {smallest:.4} mm: too many \
                         slices to resample"
                    ),
                )
            })?;
            let k = height / (count.saturating_sub(1).max(1) as f64);
            let largest = gaps.iter().copied().fold(0.0, f64::max);
            let how = match (tilted, uneven) {
                (true, true) => format!(
                    "stacked {tilt:.2} degrees off their normal (gantry tilt) and unevenly spaced ({reference:.4} to \
                     {largest:.4} mm apart along the normal)"
                ),
                (true, false) => format!("stacked {tilt:.2} degrees off their normal (gantry tilt)"),
                _ => format!("unevenly spaced ({reference:.4} to {largest:.4} mm apart)"),
            };
            notes.push(format!(
                "{n} slices sorted by Image Position (Patient) along the slice normal, {how}: resampled onto {count} \
                 slices {k:.4} mm apart along the normal (the smallest step, fitted to the stack's height), each \
                 voxel interpolated linearly between the two slices around it{}; the first and the last slice's \
                 heights kept",
                if tilted {
                    ", bilinearly within each slice, and set to the series' minimum where no slice covers it"
                } else {
                    ""
                }
            ));
            (normal, k, Some((heights.clone(), offsets.clone(), count)))
        }
    } else {
        let k = first_thickness(&slices, &mut notes);
        notes.push(format!(
            "{n} slices sorted by Image Position (Patient) along the slice normal; spacing {k:.4} mm from the positions"
        ));
        (normal, k, None)
    };
    let ps = pixel_spacing.unwrap_or_else(|| {
        notes.push("no Pixel Spacing (0028,0030): 1 mm assumed".into());
        [1.0, 1.0]
    });
    let [ps_row, ps_col] = ps;
    let spacing = geometry::spacing(
        Format::Dicom,
        "(0028,0030) Pixel Spacing / slice positions",
        0,
        [Some(ps_col), Some(ps_row), Some(kspacing)],
        &mut notes,
    )?;
    let to32 = |v: [f64; 3]| v.map(|x| x as f32);
    let orientation = Orientation::new([to32(row), to32(col), to32(kdir)], to32(origin))
        .map_err(|e| err(&file0, Some(h::ORIENTATION), e.to_string()))?;

    let lossy: Vec<&Slice<'_>> = slices.iter().filter(|s| s.syntax.lossy()).collect();
    if let Some(s) = lossy.first() {
        notes.push(format!(
            "{} of {n} slices decoded from lossy {} by {}: the values are what the compression left, not the \
             scanner's originals",
            lossy.len(),
            s.syntax.name(),
            s.syntax.decoder()
        ));
    }

    // Voxels.
    let layout = Layout {
        rows: usize::from(rows),
        columns: usize::from(columns),
        bytes_per_sample: usize::from(bits_allocated / 8),
        bits_stored: u32::from(bits_stored),
        signed: pixel_rep == 1,
    };
    let source_type = match (bits_allocated, layout.signed) {
        (8, false) => ScalarType::U8,
        (8, true) => ScalarType::I8,
        (16, false) => ScalarType::U16,
        (16, true) => ScalarType::I16,
        (_, false) => ScalarType::U32,
        (_, true) => ScalarType::I32,
    };
    let dims = [layout.columns, layout.rows, n];
    let declared = limits.declare(Format::Dicom, &dims.map(widen), source_type)?;
    // The regular grid is declared too, before any voxel is decoded.
    if let Some((_, _, count)) = &regridded {
        limits.declare(Format::Dicom, &[layout.columns, layout.rows, *count].map(widen), source_type)?;
    }
    let rescale: Vec<(f64, f64)> =
        slices.iter().map(|s| (s.slope.unwrap_or(1.0), s.intercept.unwrap_or(0.0))).collect();
    let scaled = rescale.iter().any(|&(m, b)| m != 1.0 || b != 0.0);
    let data = if scaled {
        let mut out = Vec::with_capacity(declared.count);
        for (s, &(m, b)) in slices.iter().zip(&rescale) {
            let f = pixels::frame(s, &layout, &limits.inflation)?;
            for c in f.chunks_exact(layout.bytes_per_sample) {
                let v = layout.value(c) as f64 * m + b;
                let v32 = v as f32;
                if !v32.is_finite() {
                    return Err(err(
                        &s.file,
                        Some(h::RESCALE_SLOPE),
                        format!("rescaled value {v} is not a finite f32"),
                    ));
                }
                out.push(v32);
            }
        }
        let kind = first_rescale_type(&slices);
        notes.push(format!(
            "Rescale Slope/Intercept applied ({}): stored as f32{}",
            describe_rescale(&rescale),
            kind.map_or(String::new(), |k| format!(", units {k}"))
        ));
        VoxelData::F32(out)
    } else {
        let mut min = i64::MAX;
        if layout.signed {
            for s in &slices {
                let f = pixels::frame(s, &layout, &limits.inflation)?;
                min = f.chunks_exact(layout.bytes_per_sample).map(|c| layout.value(c)).fold(min, i64::min);
            }
        }
        let negative = layout.signed && min < 0;
        let gather = |put: &mut dyn FnMut(i64)| -> Result<(), FormatError> {
            for s in &slices {
                let f = pixels::frame(s, &layout, &limits.inflation)?;
                for c in f.chunks_exact(layout.bytes_per_sample) {
                    put(layout.value(c));
                }
            }
            Ok(())
        };
        match (layout.bytes_per_sample, negative) {
            (1, false) => {
                let mut out = Vec::with_capacity(declared.count);
                gather(&mut |v| out.push(u8::try_from(v).unwrap_or(0)))?;
                if layout.signed {
                    notes.push("int8 voxels are all >= 0: stored as u8".into());
                }
                VoxelData::U8(out)
            }
            (2, false) => {
                let mut out = Vec::with_capacity(declared.count);
                gather(&mut |v| out.push(u16::try_from(v).unwrap_or(0)))?;
                if layout.signed {
                    notes.push("int16 voxels are all >= 0: stored as u16".into());
                }
                VoxelData::U16(out)
            }
            _ => {
                let mut out = Vec::with_capacity(declared.count);
                gather(&mut |v| out.push(v as f32))?;
                notes.push(format!("{} voxels stored as f32", source_type.name()));
                VoxelData::F32(out)
            }
        }
    };
    let (dims, data) = match &regridded {
        Some((heights, offsets, count)) => {
            let stack =
                regrid::Stack { heights, offsets, pixel: [ps_col, ps_row], columns: layout.columns, rows: layout.rows };
            let pad = match &data {
                VoxelData::U8(v) => v.iter().copied().min().map_or(0.0, f64::from),
                VoxelData::U16(v) => v.iter().copied().min().map_or(0.0, f64::from),
                VoxelData::F32(v) => v.iter().copied().fold(f32::INFINITY, f32::min).into(),
            };
            ([layout.columns, layout.rows, *count], regrid::resample(&data, &stack, *count, pad))
        }
        None => (dims, data),
    };
    let volume = make_volume(Format::Dicom, dims, spacing, data)?.with_orientation(orientation);
    let modality = slices.first().and_then(|s| s.modality.as_deref()).map(|m| match m {
        "CT" => Modality::Ct,
        "MR" => Modality::Mr,
        _ => Modality::Other,
    });
    let name = slices.first().map(|s| s.description.clone()).unwrap_or_default();
    Ok(Loaded { volume, name, format: Format::Dicom, source_type, notes, modality, frames: 1 })
}

fn first_thickness(slices: &[Slice<'_>], notes: &mut Vec<String>) -> f64 {
    let s = slices.first();
    if let Some(k) = s.and_then(|s| s.spacing_between).filter(|k| *k > 0.0) {
        notes.push("one slice: its thickness along the normal is Spacing Between Slices (0018,0088)".into());
        return k;
    }
    if let Some(k) = s.and_then(|s| s.thickness).filter(|k| *k > 0.0) {
        notes.push("one slice: its thickness along the normal is Slice Thickness (0018,0050)".into());
        return k;
    }
    notes.push("one slice without Slice Thickness: 1 mm assumed along the normal".into());
    1.0
}

fn first_rescale_type(slices: &[Slice<'_>]) -> Option<String> {
    let s = slices.first()?;
    s.rescale_type.clone().or_else(|| (s.modality.as_deref() == Some("CT")).then(|| "HU".to_owned()))
}

fn describe_rescale(r: &[(f64, f64)]) -> String {
    let first = r.first().copied().unwrap_or((1.0, 0.0));
    if r.iter().all(|&x| x == first) {
        format!("slope {}, intercept {}", first.0, first.1)
    } else {
        "per-slice slopes and intercepts".into()
    }
}
