//! Writing a volume as an OME-Zarr 0.5 multiscale image (Zarr version 3): level 0 the voxels
//! as they are, each further level the mean of 2x2x2 (or 2x2 where an axis is already coarser)
//! voxels, chunked and compressed with gzip, until a level fits in one chunk.
//!
//! Not a parser: its input is a validated [`Volume`], whose dims bound every index and product
//! below (`Volume::new` refused any whose voxel count overflows), hence the allowances.
#![allow(clippy::arithmetic_side_effects, clippy::indexing_slicing)]

use serde_json::{Value, json};
use voxcast_core::{Volume, VoxelData};

use crate::zarr::ngff;
use crate::{BoxError, Format, FormatError};

const F: Format = Format::Zarr;

/// How to write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ZarrWriteOptions {
    /// The chunk edge, voxels (a chunk is at most this on every axis).
    pub chunk: usize,
    /// Most levels, level 0 included.
    pub max_levels: usize,
}

impl Default for ZarrWriteOptions {
    fn default() -> Self {
        Self { chunk: 64, max_levels: 8 }
    }
}

/// What was written.
#[derive(Clone, Debug, PartialEq)]
pub struct ZarrWritten {
    /// Each level's dims `[x, y, z]`.
    pub levels: Vec<[usize; 3]>,
    /// Chunk files written (all levels).
    pub chunks: usize,
    /// Bytes written (metadata and chunks).
    pub bytes: u64,
    /// What the image could not keep (an oblique orientation's rotation).
    pub notes: Vec<String>,
}

/// One level's voxels, x fastest.
enum Level {
    U8(Vec<u8>),
    U16(Vec<u16>),
    F32(Vec<f32>),
}

impl Level {
    fn data_type(&self) -> &'static str {
        match self {
            Self::U8(_) => "uint8",
            Self::U16(_) => "uint16",
            Self::F32(_) => "float32",
        }
    }

    /// The little-endian bytes of voxels `from..to` (a row).
    fn row_bytes(&self, from: usize, to: usize, out: &mut Vec<u8>) {
        match self {
            Self::U8(v) => out.extend_from_slice(v.get(from..to).unwrap_or_default()),
            Self::U16(v) => {
                v.get(from..to).unwrap_or_default().iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes()))
            }
            Self::F32(v) => {
                v.get(from..to).unwrap_or_default().iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes()))
            }
        }
    }
}

/// Where [`write_ome_zarr`] puts each file: `(key, bytes)`.
pub type ZarrSink<'s> = dyn FnMut(&str, &[u8]) -> Result<(), BoxError> + 's;

/// Writes `volume` as an OME-Zarr image named `name`: every file goes to `sink(key, bytes)`
/// (`zarr.json`, `0/zarr.json`, `0/c/0/0/0`, ...), metadata first, so a reader never finds a
/// level without its description. The sink decides where (a folder, a zip, an object store).
pub fn write_ome_zarr(
    volume: &Volume,
    name: &str,
    options: ZarrWriteOptions,
    sink: &mut ZarrSink<'_>,
) -> Result<ZarrWritten, FormatError> {
    let chunk = options.chunk.clamp(1, 1024);
    let fail = |key: &str, e: BoxError| FormatError::Resolve { format: F, name: key.to_owned(), source: e };
    let mut notes = Vec::new();
    let o = volume.orientation();
    let dir = o.direction();
    let directions = [dir.x_axis, dir.y_axis, dir.z_axis].map(|c| c.to_array());
    let anatomical: Option<Vec<&str>> = if o.is_axis_aligned() {
        directions.iter().map(|&d| ngff::value_of(d)).collect()
    } else {
        notes.push(format!(
            "the volume is oblique (axes {}): OME-Zarr 0.5 keeps no rotation, only the axes' spacing and origin",
            o.code()
        ));
        None
    };
    let origin = o.origin().to_array();
    // Each voxel axis's translation: the origin's component along it.
    let along: Vec<f64> = directions
        .iter()
        .map(|d| d.iter().zip(&origin).map(|(&a, &b)| f64::from(a) * f64::from(b)).sum::<f64>())
        .collect();
    let mut dims = volume.dims();
    let mut spacing = volume.spacing().to_array().map(f64::from);
    let base = spacing;
    let mut level = match volume.data() {
        VoxelData::U8(v) => Level::U8(v.clone()),
        VoxelData::U16(v) => Level::U16(v.clone()),
        VoxelData::F32(v) => Level::F32(v.clone()),
    };
    // Plan the levels first (the group's metadata lists them all and is written first).
    let mut plan = vec![(dims, spacing)];
    {
        let (mut d, mut s) = (dims, spacing);
        while plan.len() < options.max_levels.max(1) {
            let Some((nd, ns, _)) = halve_plan(d, s, chunk) else { break };
            plan.push((nd, ns));
            d = nd;
            s = ns;
        }
    }
    let axes_json: Vec<Value> = ["z", "y", "x"]
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let voxel_axis = 2usize.saturating_sub(i);
            let mut a = json!({"name": n, "type": "space", "unit": "millimeter"});
            if let (Some(v), Some(obj)) = (anatomical.as_ref().and_then(|a| a.get(voxel_axis)), a.as_object_mut()) {
                obj.insert("orientation".into(), json!({"type": "anatomical", "value": v}));
            }
            a
        })
        .collect();
    let datasets: Vec<Value> = plan
        .iter()
        .enumerate()
        .map(|(l, (_, s))| {
            let t: Vec<f64> = (0..3).map(|k| along.get(k).copied().unwrap_or(0.0) + (s[k] - base[k]) / 2.0).collect();
            json!({"path": l.to_string(), "coordinateTransformations": [
                {"type": "scale", "scale": [s[2], s[1], s[0]]},
                {"type": "translation", "translation": [t[2], t[1], t[0]]}
            ]})
        })
        .collect();
    // The value range of level 0 (the others' lie within it), for readers that map values by it.
    let (vlo, vhi) = volume.value_range();
    let omero = json!({
        "channels": [{"label": name, "active": true, "color": "FFFFFF",
                      "window": {"min": vlo, "max": vhi, "start": vlo, "end": vhi}}],
        "rdefs": {"model": "greyscale"}
    });
    let group = json!({
        "zarr_format": 3,
        "node_type": "group",
        "attributes": {"ome": {"version": "0.5", "multiscales": [{"name": name, "axes": axes_json, "datasets": datasets}], "omero": omero}}
    });
    let mut written = ZarrWritten { levels: Vec::new(), chunks: 0, bytes: 0, notes: Vec::new() };
    let mut put = |key: &str, bytes: &[u8], w: &mut ZarrWritten| -> Result<(), FormatError> {
        sink(key, bytes).map_err(|e| fail(key, e))?;
        w.bytes = w.bytes.saturating_add(u64::try_from(bytes.len()).unwrap_or(u64::MAX));
        Ok(())
    };
    put("zarr.json", &pretty(&group), &mut written)?;
    for l in 0..plan.len() {
        let prefix = l.to_string();
        let shape = [dims[2], dims[1], dims[0]];
        let c = shape.map(|d| d.min(chunk).max(1));
        let array = json!({
            "zarr_format": 3,
            "node_type": "array",
            "shape": shape,
            "data_type": level.data_type(),
            "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": c}},
            "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
            "fill_value": 0,
            "codecs": [{"name": "bytes", "configuration": {"endian": "little"}}, {"name": "gzip", "configuration": {"level": 1}}],
            "dimension_names": ["z", "y", "x"],
            "attributes": {}
        });
        put(&format!("{prefix}/zarr.json"), &pretty(&array), &mut written)?;
        let grid = [0, 1, 2].map(|a| shape[a].div_ceil(c[a]));
        let mut buf = Vec::new();
        for cz in 0..grid[0] {
            for cy in 0..grid[1] {
                for cx in 0..grid[2] {
                    buf.clear();
                    // A whole chunk, the fill value (0) past the array's edge.
                    for z in cz.saturating_mul(c[0])..cz.saturating_add(1).saturating_mul(c[0]) {
                        for y in cy.saturating_mul(c[1])..cy.saturating_add(1).saturating_mul(c[1]) {
                            let x0 = cx.saturating_mul(c[2]);
                            let x1 = x0.saturating_add(c[2]);
                            let inside_x = x1.min(dims[0]);
                            if z < dims[2] && y < dims[1] && x0 < inside_x {
                                let row = z.saturating_mul(dims[1]).saturating_add(y).saturating_mul(dims[0]);
                                level.row_bytes(row.saturating_add(x0), row.saturating_add(inside_x), &mut buf);
                            }
                            let have = if z < dims[2] && y < dims[1] { inside_x.saturating_sub(x0) } else { 0 };
                            let pad = c[2].saturating_sub(have).saturating_mul(element_size(&level));
                            buf.resize(buf.len().saturating_add(pad), 0);
                        }
                    }
                    let compressed = gzip(&buf).map_err(|e| fail("a chunk", e.into()))?;
                    put(&format!("{prefix}/c/{cz}/{cy}/{cx}"), &compressed, &mut written)?;
                    written.chunks = written.chunks.saturating_add(1);
                }
            }
        }
        written.levels.push(dims);
        if let Some((next_dims, next_spacing, halves)) =
            halve_plan(dims, spacing, chunk).filter(|_| l.saturating_add(1) < plan.len())
        {
            level = downsample(&level, dims, halves);
            dims = next_dims;
            spacing = next_spacing;
        }
    }
    written.notes = notes;
    Ok(written)
}

/// `data` as a gzip stream at level 1 (the pure-Rust Zstandard encoder implements its fastest
/// level only, which compressed CT less and more slowly in a one-off comparison).
fn gzip(data: &[u8]) -> std::io::Result<Vec<u8>> {
    use std::io::Write as _;
    let mut e = flate2::write::GzEncoder::new(Vec::with_capacity(data.len() / 2), flate2::Compression::new(1));
    e.write_all(data)?;
    e.finish()
}

fn element_size(l: &Level) -> usize {
    match l {
        Level::U8(_) => 1,
        Level::U16(_) => 2,
        Level::F32(_) => 4,
    }
}

fn pretty(v: &Value) -> Vec<u8> {
    serde_json::to_vec_pretty(v).unwrap_or_default()
}

/// The next level's dims and spacing and which axes halve, or `None` when the level fits in one
/// chunk (or no axis can halve). An axis halves while it is longer than one voxel and not
/// already coarser than twice the finest spacing of the level (so thick slices keep their count
/// until the others catch up).
fn halve_plan(dims: [usize; 3], spacing: [f64; 3], chunk: usize) -> Option<([usize; 3], [f64; 3], [bool; 3])> {
    if dims.iter().all(|&d| d <= chunk) {
        return None;
    }
    let finest = spacing.iter().copied().fold(f64::INFINITY, f64::min);
    let halves = [0, 1, 2].map(|a| dims[a] > 1 && spacing[a] < 2.0 * finest);
    if !halves.iter().any(|&h| h) {
        return None;
    }
    let nd = [0, 1, 2].map(|a| if halves[a] { dims[a].div_ceil(2) } else { dims[a] });
    let ns = [0, 1, 2].map(|a| if halves[a] { spacing[a] * 2.0 } else { spacing[a] });
    Some((nd, ns, halves))
}

/// The mean of each 2x2x2 block (over the axes that halve; a block at an odd edge holds fewer
/// voxels), integers rounded half up.
fn downsample(level: &Level, dims: [usize; 3], halves: [bool; 3]) -> Level {
    let nd = [0, 1, 2].map(|a| if halves[a] { dims[a].div_ceil(2) } else { dims[a] });
    let f = halves.map(|h| if h { 2usize } else { 1 });
    let count = nd[0].saturating_mul(nd[1]).saturating_mul(nd[2]);
    let mean = |get: &dyn Fn(usize) -> f64| -> Vec<f64> {
        let mut out = Vec::with_capacity(count);
        for z in 0..nd[2] {
            for y in 0..nd[1] {
                for x in 0..nd[0] {
                    let (mut sum, mut n) = (0.0, 0u32);
                    for dz in 0..f[2] {
                        for dy in 0..f[1] {
                            for dx in 0..f[0] {
                                let (sx, sy, sz) = (x * f[0] + dx, y * f[1] + dy, z * f[2] + dz);
                                if sx < dims[0] && sy < dims[1] && sz < dims[2] {
                                    sum += get((sz * dims[1] + sy) * dims[0] + sx);
                                    n += 1;
                                }
                            }
                        }
                    }
                    out.push(if n == 0 { 0.0 } else { sum / f64::from(n) });
                }
            }
        }
        out
    };
    match level {
        Level::U8(v) => Level::U8(
            mean(&|i| v.get(i).map_or(0.0, |&x| f64::from(x))).iter().map(|&m| (m + 0.5).floor() as u8).collect(),
        ),
        Level::U16(v) => Level::U16(
            mean(&|i| v.get(i).map_or(0.0, |&x| f64::from(x))).iter().map(|&m| (m + 0.5).floor() as u16).collect(),
        ),
        Level::F32(v) => {
            Level::F32(mean(&|i| v.get(i).map_or(0.0, |&x| f64::from(x))).iter().map(|&m| m as f32).collect())
        }
    }
}
