//! Zarr arrays and OME-Zarr (OME-NGFF) multiscale images, read from a [`ZarrStore`] into one
//! volume, and written ([`write_ome_zarr`]) as a pyramid.
//!
//! # Read
//! - Zarr version 2 (`.zgroup`, `.zattrs`, `.zarray`) and version 3 (`zarr.json`): regular chunk
//!   grids, both chunk key encodings and separators, C and F order, `transpose`, either byte
//!   order, `sharding_indexed` (nested too) with its index at either end, and the compressors
//!   `blosc` (BloscLZ, LZ4, zlib, Zstandard; byte or bit shuffle), `zstd`, `gzip`, `zlib`,
//!   numcodecs' `lz4`, and the `crc32c` checksum. A chunk never written holds the fill value.
//! - OME-NGFF 0.1 to 0.5 `multiscales` (0.4 in `.zattrs`, 0.5 under `ome` in `zarr.json`), and
//!   a `bioformats2raw.layout` root (its image `0`): the level read is the one asked for, or
//!   the finest that fits the [`Limits`] (a note names it and the levels skipped). Three `space`
//!   axes make the volume; any other axis (time, channel) is read at index 0, with a note when it
//!   holds more. Scale and translation (a level's, then the image's) give the spacing and the
//!   position of voxel `(0, 0, 0)`, in millimetres when the axes' unit is a length NGFF names
//!   (UDUNITS-2), as stated otherwise (with a note). Axes that state an anatomical orientation
//!   (`"orientation": {"type": "anatomical", "value": "left-to-right"}`, as the NGFF proposal
//!   for it writes) give the volume's orientation in LPS patient space.
//! - A bare array (no NGFF): its last three axes are z, y, x (x fastest), any axis before them
//!   is read at index 0; a 2-D array is one slice.
//!
//! # Refused
//! Other chunk grids, codecs, filters and data types (float16, complex, strings); metadata that
//! contradicts itself (ranks, a shard that is not a whole number of inner chunks, a chunk
//! that decodes to another size than its shape, an inner chunk outside its shard, a bad
//! checksum); NGFF transformations stored in files. Every chunk's decoded size is checked
//! against the [`Limits`] before it is decoded, and every decoded byte counts against the
//! parse's inflation budget.

mod assemble;
mod blosc;
mod codec;
mod metadata;
mod ngff;
mod store;
mod write;

pub(crate) use store::is_zarr_zip;
pub use store::{ZarrChunkCache, ZarrStore, ZipStore};
pub use write::{ZarrSink, ZarrWriteOptions, ZarrWritten, write_ome_zarr};

use serde_json::Value;
use voxcast_core::Orientation;

use crate::convert::{self, Endian};
use crate::geometry;
use crate::limits::Limits;
use crate::{Format, FormatError, Loaded};
use assemble::Selection;
use metadata::ArrayMeta;
use ngff::{Axis, AxisKind, Multiscale};

const F: Format = Format::Zarr;

/// Which level of a pyramid to read.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ZarrOptions {
    /// The level (0 is the finest); `None`: the finest that fits the limits.
    pub level: Option<usize>,
}

/// Reads the image at the root of `store` (an OME-Zarr multiscale image or a bare array) into
/// one volume; see the [module docs](self).
pub fn parse_zarr(store: &mut dyn ZarrStore, options: ZarrOptions, limits: &Limits) -> Result<Loaded, FormatError> {
    let pyramid = ZarrPyramid::open(store)?;
    let levels = pyramid.levels();
    let fits = |l: &ZarrLevel| limits.declare(F, &l.dims.map(|d| d as u64), l.scalar).is_ok();
    let chosen = match options.level {
        Some(l) if l < levels.len() => l,
        Some(l) => {
            return Err(FormatError::field(
                F,
                0,
                "level",
                format!("level {l} asked for; the image has levels 0 to {}", levels.len().saturating_sub(1)),
            ));
        }
        // None fits: the coarsest, refused naming its size.
        None => levels.iter().position(fits).unwrap_or(levels.len().saturating_sub(1)),
    };
    let mut notes = pyramid.notes.clone();
    if levels.len() > 1 || chosen > 0 {
        let all: Vec<String> =
            pyramid.levels.iter().enumerate().map(|(i, l)| format!("{i}: {}", shape_text(&l.meta))).collect();
        let why = if options.level.is_some() {
            "as asked"
        } else if chosen > 0 {
            "the finest that fits this server's volume budget"
        } else {
            "the finest"
        };
        notes.push(format!(
            "OME-Zarr {}: level {chosen} read ({why}) of {} ({})",
            pyramid.version.as_deref().unwrap_or("(version unstated)"),
            levels.len(),
            all.join(", ")
        ));
    }
    let dims = levels.get(chosen).map_or([1; 3], |l| l.dims);
    pyramid.read_region(store, chosen, [0; 3], dims, limits, None, notes)
}

fn shape_text(m: &ArrayMeta) -> String {
    m.shape.iter().map(u64::to_string).collect::<Vec<_>>().join("x")
}

/// One level of a [`ZarrPyramid`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZarrLevel {
    /// Voxels along i, j, k (x fastest).
    pub dims: [usize; 3],
    /// The voxel spacing along i, j, k: millimetres when the axes' unit is a known length.
    pub spacing: [f64; 3],
    /// The element type as stored.
    pub scalar: crate::ScalarType,
}

impl ZarrLevel {
    /// Bytes of the level's voxels as stored.
    #[must_use]
    pub fn stored_bytes(&self) -> u64 {
        self.dims.iter().fold(self.scalar.size() as u64, |a, &d| a.saturating_mul(d as u64))
    }
}

/// One level as read from the metadata.
#[derive(Clone, Debug)]
struct Level {
    path: String,
    meta: ArrayMeta,
    scale: Vec<f64>,
    shift: Vec<f64>,
}

/// An image opened for reading one box of one level at a time: the pyramid of an OME-Zarr image
/// (or a bare array, one level), its metadata read once.
#[derive(Clone, Debug)]
pub struct ZarrPyramid {
    levels: Vec<Level>,
    axes: Vec<Axis>,
    layout: Layout,
    name: Option<String>,
    version: Option<String>,
    /// The value range the image states (OMERO metadata's first channel window `min`, `max`).
    range: Option<(f64, f64)>,
    /// What opening it said (its layout, the images it holds).
    pub notes: Vec<String>,
}

impl ZarrPyramid {
    /// Reads the metadata of the image at the root of `store`.
    pub fn open(store: &mut dyn ZarrStore) -> Result<Self, FormatError> {
        let mut notes = Vec::new();
        let (prefix, root) = match node(store, "")? {
            Node::Array(meta) => return Self::bare("", meta, notes),
            Node::Group { attributes } => {
                if multiscales(&attributes).is_none() && attributes.get("bioformats2raw.layout").is_some() {
                    notes.push("a bioformats2raw layout: its image 0 read".to_owned());
                    match node(store, "0")? {
                        Node::Group { attributes } => ("0".to_owned(), attributes),
                        Node::Array(meta) => return Self::bare("0", meta, notes),
                    }
                } else {
                    (String::new(), attributes)
                }
            }
        };
        let (list, outer_version) = multiscales(&root).ok_or_else(|| {
            FormatError::inconsistent(
                F,
                "a Zarr group without OME-NGFF `multiscales` metadata: no image to read (open one of its arrays)",
            )
        })?;
        let ms = ngff::parse(list, outer_version.as_deref())?;
        if ms.images > 1 {
            notes.push(format!("the group holds {} multiscale images: the first read", ms.images));
        }
        let omero = root.get("ome").and_then(|o| o.get("omero")).or_else(|| root.get("omero"));
        let window = omero
            .and_then(|o| o.get("channels"))
            .and_then(Value::as_array)
            .and_then(|c| c.first())
            .and_then(|c| c.get("window"));
        let range = window
            .and_then(|w| Some((w.get("min")?.as_f64()?, w.get("max")?.as_f64()?)))
            .filter(|(a, b)| a.is_finite() && b.is_finite() && a <= b);
        Ok(Self { range, ..Self::multiscale(store, &prefix, &ms, notes)? })
    }

    /// The value range the image states (its OMERO window's `min` and `max`), if any.
    #[must_use]
    pub fn value_range(&self) -> Option<(f64, f64)> {
        self.range
    }

    fn multiscale(
        store: &mut dyn ZarrStore,
        prefix: &str,
        ms: &Multiscale,
        notes: Vec<String>,
    ) -> Result<Self, FormatError> {
        let mut levels = Vec::new();
        for d in &ms.datasets {
            let path = crate::safe_relative_path(&d.path).map_err(|reason| FormatError::UnsafePath {
                format: F,
                name: d.path.clone(),
                reason,
            })?;
            let full = join(prefix, &path);
            match node(store, &full)? {
                Node::Array(meta) => levels.push((full, meta, d)),
                Node::Group { .. } => {
                    return Err(FormatError::inconsistent(F, format!("the level `{full}` is a group, not an array")));
                }
            }
        }
        let rank = levels.first().map_or(0, |(_, m, _)| m.shape.len());
        if let Some((p, m, _)) = levels.iter().find(|(_, m, _)| m.shape.len() != rank) {
            return Err(FormatError::inconsistent(
                F,
                format!("the level `{p}` has {} dimensions, level 0 {rank}", m.shape.len()),
            ));
        }
        let axes: Vec<Axis> = match &ms.axes {
            Some(a) if a.len() == rank => a.clone(),
            Some(a) => {
                return Err(FormatError::inconsistent(F, format!("{} axes for arrays of {rank} dimensions", a.len())));
            }
            None => default_axes(rank),
        };
        let layout = layout(&axes, rank)?;
        let levels = levels
            .into_iter()
            .map(|(path, meta, d)| {
                let (scale, shift) = ngff::scale_and_translation(d, &ms.global, rank)?;
                Ok(Level { path, meta, scale, shift })
            })
            .collect::<Result<Vec<_>, FormatError>>()?;
        Ok(Self { levels, axes, layout, name: ms.name.clone(), version: ms.version.clone(), range: None, notes })
    }

    fn bare(path: &str, meta: ArrayMeta, mut notes: Vec<String>) -> Result<Self, FormatError> {
        let rank = meta.shape.len();
        if rank < 2 {
            return Err(FormatError::unsupported(
                F,
                "Zarr array",
                format!("{rank} dimension: a volume needs 3 (or 2 for one slice)"),
            ));
        }
        let mut axes = default_axes(rank);
        if rank == 2 {
            for a in &mut axes {
                a.kind = AxisKind::Space;
            }
        }
        if let Some(names) = &meta.dimension_names {
            for (a, n) in axes.iter_mut().zip(names) {
                if let Some(n) = n {
                    a.name.clone_from(n);
                }
            }
        }
        notes.push("a Zarr array without OME-NGFF metadata: its last axes taken as z, y, x".to_owned());
        let layout = layout(&axes, rank)?;
        let level = Level { path: path.to_owned(), meta, scale: vec![1.0; rank], shift: vec![0.0; rank] };
        Ok(Self { levels: vec![level], axes, layout, name: None, version: None, range: None, notes })
    }

    /// The levels, finest first.
    #[must_use]
    pub fn levels(&self) -> Vec<ZarrLevel> {
        self.levels
            .iter()
            .map(|l| {
                let space = self.volume_axes();
                let mut dims = [1usize; 3];
                let mut spacing = [1.0f64; 3];
                for ((d, s), &a) in dims.iter_mut().zip(spacing.iter_mut()).zip(&space) {
                    *d = l.meta.shape.get(a).map_or(1, |&n| usize::try_from(n).unwrap_or(usize::MAX));
                    let mm = self.axes.get(a).and_then(|x| x.mm_per_unit).unwrap_or(1.0);
                    *s = l.scale.get(a).copied().unwrap_or(1.0) * mm;
                }
                ZarrLevel { dims, spacing, scalar: l.meta.dtype.scalar }
            })
            .collect()
    }

    /// The array axes of volume axes i, j, k: the space axes from the fastest (the last) on.
    fn volume_axes(&self) -> Vec<usize> {
        self.layout.space.iter().rev().copied().collect()
    }

    /// The voxels `lo..hi` (i, j, k; `hi` exclusive, within the level's dims) of `level` as a
    /// volume placed in patient space where they lie in the image (its voxel `(0, 0, 0)` is the
    /// level's `lo`), reading only the chunks that meet the box; `cache` keeps decoded chunks
    /// for the next read.
    pub fn read_box(
        &self,
        store: &mut dyn ZarrStore,
        level: usize,
        lo: [usize; 3],
        hi: [usize; 3],
        limits: &Limits,
        cache: Option<&mut dyn ZarrChunkCache>,
    ) -> Result<Loaded, FormatError> {
        self.read_region(store, level, lo, hi, limits, cache, self.notes.clone())
    }

    #[allow(clippy::too_many_arguments)]
    fn read_region(
        &self,
        store: &mut dyn ZarrStore,
        level: usize,
        lo: [usize; 3],
        hi: [usize; 3],
        limits: &Limits,
        cache: Option<&mut dyn ZarrChunkCache>,
        notes: Vec<String>,
    ) -> Result<Loaded, FormatError> {
        let l = self.levels.get(level).ok_or_else(|| {
            FormatError::field(
                F,
                0,
                "level",
                format!("level {level}; the image has levels 0 to {}", self.levels.len().saturating_sub(1)),
            )
        })?;
        let dims = self.levels().get(level).map_or([1; 3], |x| x.dims);
        if lo.iter().zip(&hi).zip(&dims).any(|((&a, &b), &n)| a >= b || b > n) {
            return Err(FormatError::field(
                F,
                0,
                "box",
                format!("{lo:?}..{hi:?} is not a box within the level's dims {dims:?}"),
            ));
        }
        let mut region = [[0u64; 2]; 3];
        for ((r, &a), &b) in region.iter_mut().zip(&lo).zip(&hi) {
            *r = [a as u64, b as u64];
        }
        let mut loaded = read_array(
            store,
            &l.path,
            &l.meta,
            &self.axes,
            &self.layout,
            &l.scale,
            &l.shift,
            limits,
            notes,
            region,
            cache,
        )?;
        if let Some(name) = &self.name {
            loaded.name = name.clone();
        }
        Ok(loaded)
    }
}

/// A node of the hierarchy.
enum Node {
    Array(ArrayMeta),
    Group { attributes: Value },
}

fn join(prefix: &str, path: &str) -> String {
    match (prefix.is_empty(), path.is_empty()) {
        (true, _) => path.to_owned(),
        (false, true) => prefix.to_owned(),
        (false, false) => format!("{prefix}/{path}"),
    }
}

/// The node at `path`: version 3's `zarr.json`, else version 2's documents.
fn node(store: &mut dyn ZarrStore, path: &str) -> Result<Node, FormatError> {
    let shown_path = if path.is_empty() { "the root".to_owned() } else { format!("`{path}`") };
    if let Some(bytes) = store::get(store, &join(path, "zarr.json"))? {
        let v = metadata::json(&bytes, &join(path, "zarr.json"))?;
        if v.get("zarr_format").and_then(Value::as_u64) != Some(3) {
            return Err(FormatError::unsupported(
                F,
                "Zarr version",
                format!("{shown_path}: zarr.json without zarr_format 3"),
            ));
        }
        return match v.get("node_type").and_then(Value::as_str) {
            Some("array") => Ok(Node::Array(metadata::parse_v3(&v, if path.is_empty() { "/" } else { path })?)),
            Some("group") => Ok(Node::Group { attributes: v.get("attributes").cloned().unwrap_or(Value::Null) }),
            other => Err(FormatError::field(
                F,
                0,
                format!("{}: node_type", join(path, "zarr.json")),
                format!("{other:?}, expected \"array\" or \"group\""),
            )),
        };
    }
    if let Some(bytes) = store::get(store, &join(path, ".zarray"))? {
        return Ok(Node::Array(metadata::parse_v2(&bytes, if path.is_empty() { "/" } else { path })?));
    }
    let attrs = store::get(store, &join(path, ".zattrs"))?;
    let group = store::get(store, &join(path, ".zgroup"))?;
    if attrs.is_none() && group.is_none() {
        return Err(FormatError::inconsistent(
            F,
            format!("{shown_path} holds no Zarr metadata (zarr.json, .zarray, .zgroup or .zattrs)"),
        ));
    }
    let attributes = match attrs {
        Some(b) => metadata::json(&b, &join(path, ".zattrs"))?,
        None => Value::Null,
    };
    Ok(Node::Group { attributes })
}

/// The `multiscales` list of a group's attributes (NGFF 0.5 under `ome`, with its version).
fn multiscales(attributes: &Value) -> Option<(&Value, Option<String>)> {
    if let Some(ome) = attributes.get("ome") {
        if let Some(m) = ome.get("multiscales") {
            return Some((m, ome.get("version").and_then(Value::as_str).map(str::to_owned)));
        }
    }
    attributes.get("multiscales").map(|m| (m, None))
}

/// The spatial axes (array positions, C order); every other axis is read at index 0.
#[derive(Clone, Debug)]
struct Layout {
    space: Vec<usize>,
}

/// NGFF before 0.4 stated no axes: the last three are z, y, x.
fn default_axes(rank: usize) -> Vec<Axis> {
    let names = ["t", "c", "z", "y", "x"];
    (0..rank)
        .map(|i| {
            let from_end = rank.saturating_sub(i);
            let name = names.len().checked_sub(from_end).and_then(|k| names.get(k)).copied().unwrap_or("?");
            let kind = if from_end <= 3 { AxisKind::Space } else { AxisKind::Other };
            Axis { name: name.to_owned(), kind, mm_per_unit: None, unit: None, anatomical: None }
        })
        .collect()
}

fn layout(axes: &[Axis], rank: usize) -> Result<Layout, FormatError> {
    let space: Vec<usize> =
        axes.iter().enumerate().filter(|(_, a)| a.kind == AxisKind::Space).map(|(i, _)| i).collect();
    match space.len() {
        2 | 3 => Ok(Layout { space }),
        n => Err(FormatError::unsupported(
            F,
            "OME-Zarr axes",
            format!(
                "{n} space axes of {rank} ({}): a volume needs 3 (or 2 for one slice)",
                axes.iter().map(|a| a.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        )),
    }
}

#[allow(clippy::too_many_arguments)]
fn read_array(
    store: &mut dyn ZarrStore,
    path: &str,
    meta: &ArrayMeta,
    axes: &[Axis],
    layout: &Layout,
    scale: &[f64],
    shift: &[f64],
    limits: &Limits,
    mut notes: Vec<String>,
    region: [[u64; 2]; 3],
    cache: Option<&mut dyn ZarrChunkCache>,
) -> Result<Loaded, FormatError> {
    let rank = meta.shape.len();
    let mut sel = Selection { start: vec![0; rank], shape: vec![1; rank] };
    for (i, (a, &n)) in axes.iter().zip(&meta.shape).enumerate() {
        if !layout.space.contains(&i) && n > 1 {
            notes.push(format!("axis `{}` ({n} long) read at index 0", a.name));
        }
    }
    // Volume axes i, j, k: the space axes from the fastest (the last) on; the box along each.
    let mut space: Vec<usize> = layout.space.clone();
    space.reverse();
    let mut dims3 = [1u64; 3];
    let mut shift = shift.to_vec();
    for ((d, &a), &[lo, hi]) in dims3.iter_mut().zip(&space).zip(&region) {
        *d = hi.saturating_sub(lo);
        if let (Some(st), Some(sh)) = (sel.start.get_mut(a), sel.shape.get_mut(a)) {
            *st = lo;
            *sh = *d;
        }
        // The box's first voxel is `lo` voxels further along the axis.
        if let (Some(t), Some(&k)) = (shift.get_mut(a), scale.get(a)) {
            *t += lo as f64 * k;
        }
    }
    let shift = shift.as_slice();
    let declared = limits.declare(F, &dims3, meta.dtype.scalar)?;
    let (bytes, counts) = assemble::read(store, path, meta, &sel, limits, cache)?;
    if counts.missing > 0 {
        notes.push(format!("{} chunks not stored: the fill value there", counts.missing));
    }
    let dims = dims3.map(|d| usize::try_from(d).unwrap_or(usize::MAX));
    let voxels = convert::decode(F, &bytes, meta.dtype.scalar, Endian::Little, declared.count, &mut notes)?;
    if meta.dtype.boolean {
        notes.push("bool array read as uint8 0/1".to_owned());
    }
    // Spacing and origin, in millimetres where the unit says how.
    let mut raw_spacing = [None; 3];
    let mut origin = [0.0f64; 3];
    let mut units = Vec::new();
    for (k, &a) in space.iter().enumerate() {
        let axis = axes.get(a);
        let mm = axis.and_then(|x| x.mm_per_unit);
        if mm.is_none() {
            units.push(axis.map_or("?", |x| x.name.as_str()).to_owned());
        }
        let f = mm.unwrap_or(1.0);
        if let (Some(s), Some(&v)) = (raw_spacing.get_mut(k), scale.get(a)) {
            *s = Some(v * f);
        }
        if let (Some(o), Some(&v)) = (origin.get_mut(k), shift.get(a)) {
            *o = v * f;
        }
    }
    if !units.is_empty() && scale.iter().any(|&s| s != 1.0) {
        let stated: Vec<String> = space
            .iter()
            .filter_map(|&a| axes.get(a))
            .map(|x| format!("{} {}", x.name, x.unit.as_deref().unwrap_or("(none)")))
            .collect();
        notes.push(format!("axis units not a known length ({}): the scale taken as millimetres", stated.join(", ")));
    }
    let spacing = geometry::spacing(F, "coordinateTransformations.scale", 0, raw_spacing, &mut notes)?;
    let mut volume = convert::make_volume(F, dims, spacing, voxels)?;
    let directions: Vec<Option<[f64; 3]>> = space.iter().map(|&a| axes.get(a).and_then(|x| x.anatomical)).collect();
    if let [Some(i), Some(j), Some(k)] = directions.as_slice() {
        // The translation is along each axis; the origin in LPS is their sum.
        let mut lps = [0.0f64; 3];
        for (d, &o) in [i, j, k].iter().zip(&origin) {
            for (l, &c) in lps.iter_mut().zip(d.iter()) {
                *l += c * o;
            }
        }
        let o = geometry::orientation(F, "axes orientation", 0, geometry::Frame::LPS, [*i, *j, *k], lps, &mut notes)?;
        volume = volume.with_orientation(o);
    } else if origin.iter().any(|&o| o != 0.0) {
        let o = Orientation::new([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], origin.map(|v| v as f32))
            .map_err(|e| geometry::orientation_error(F, 0, "coordinateTransformations.translation", e))?;
        volume = volume.with_orientation(o);
    }
    notes.insert(
        0,
        format!(
            "Zarr v{} array `{}`: {} chunks read",
            meta.zarr_format,
            if path.is_empty() { "/" } else { path },
            counts.chunks
        ),
    );
    debug_assert_eq!(bytes.len(), declared.bytes);
    Ok(Loaded {
        volume,
        name: String::new(),
        format: F,
        source_type: meta.dtype.scalar,
        notes,
        modality: None,
        frames: 1,
    })
}
