//! What a render of a multiscale volume reads: the level its view needs (the coarsest whose
//! voxel spans at most a pixel where the volume is nearest the eye) and the box of it the view
//! sees, within the brick budget (a coarser level when the box would not fit), with the request
//! moved into the frame of that box. Requests address the volume in its finest level's frame (its
//! centre and bounding sphere), whatever level renders them; a render of the whole finest level
//! renders the request as it is, so it equals the render of that level held in memory exactly.

use std::sync::Arc;

use glam::Vec3;
use voxcast_core::lod::{level_for, visible_box};
use voxcast_request::RenderRequest;

use crate::entry::VolumeEntry;
use crate::error::AppError;
use crate::hash::Hasher128;

/// Voxels read around the visible box, for the reconstructions' and gradients' neighbours.
const MARGIN: usize = 3;

/// The level and box a render read, and its hold on the box's bytes (kept while it renders).
#[derive(Clone, Debug)]
pub struct LevelChoice {
    pub level: usize,
    /// The level the view needed, when the brick budget made it coarser.
    pub wanted: usize,
    /// The box, voxels `lo..hi` of the level.
    pub lo: [usize; 3],
    pub hi: [usize; 3],
    pub levels: usize,
    /// Chunks this render read from the store, and took from the brick cache.
    pub bricks_read: u64,
    pub bricks_cached: u64,
    pub lease: Option<Arc<crate::pyramid::BoxLease>>,
}

/// For a render of a multiscale entry: the entry of the box to render, the request in its frame
/// and what was chosen; `None` for other entries (and when the view sees none of the volume).
pub fn frame_entry(
    entry: &Arc<VolumeEntry>,
    params: &RenderRequest,
) -> Result<Option<(Arc<VolumeEntry>, RenderRequest, LevelChoice)>, AppError> {
    let Some(p) = entry.pyramid.as_ref() else { return Ok(None) };
    let Some(l0) = p.levels.first() else { return Ok(None) };
    let dims0 = Vec3::from_array(l0.level.dims.map(|d| d as f32));
    let spacing0 = l0.corner.spacing();
    let r0 = (dims0 * spacing0 * 0.5).length();
    let c0 = l0.corner.patient_from_voxel((dims0 - Vec3::ONE) * 0.5);
    let s = &params.settings;
    let view = params
        .camera
        .view(r0, s.width, s.height)
        .map_err(|e| AppError::bad_request("invalid_parameter", e.to_string()))?;
    let spacings: Vec<f32> = p.levels.iter().map(|l| l.corner.spacing().min_element()).collect();
    let wanted = level_for(&view, r0, &spacings, 1.0);
    let element = entry.volume.voxel_type().size();
    for level in wanted..p.levels.len() {
        let Some(g) = p.levels.get(level) else { break };
        let dims = g.level.dims;
        let corner = &g.corner;
        let offset = corner.patient_centre() - c0;
        let to_world = |v: Vec3| corner.world_from_voxel(v) + offset;
        let to_voxel = |w: Vec3| corner.voxel_from_world(w - offset);
        let n = Vec3::from_array(dims.map(|d| d as f32));
        let Some((a, b)) = visible_box(&view, Vec3::splat(-0.5), n - Vec3::splat(0.5), to_world, to_voxel) else {
            return Ok(None);
        };
        let crop = s.crop;
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        for m in 0..3 {
            let nm = dims[m];
            // The voxel holding a coordinate: floor(x + 0.5); the crop box's ends likewise.
            let index = |x: f32| (x + 0.5).floor().max(0.0) as usize;
            let (va, vb) = (index(a[m]).saturating_sub(MARGIN), index(b[m]).saturating_add(1 + MARGIN));
            let (ca, cb) = (
                index(crop.lo[m] * nm as f32 - 0.5).saturating_sub(MARGIN),
                index(crop.hi[m] * nm as f32 - 0.5).saturating_add(1 + MARGIN),
            );
            lo[m] = va.max(ca).min(nm);
            hi[m] = vb.min(cb).min(nm);
            if lo[m] >= hi[m] {
                return Ok(None);
            }
        }
        let bytes = (0..3).fold(element, |acc, m| acc.saturating_mul(hi[m] - lo[m]));
        let whole = lo == [0; 3] && hi == dims;
        // The held level is in memory already; any other box is leased first (with the boxes of
        // the renders in flight, half the budget at most), else a coarser level.
        let lease = if whole && level == p.held {
            None
        } else {
            match crate::pyramid::lease(p, bytes) {
                Some(l) => Some(Arc::new(l)),
                None => continue,
            }
        };
        let mut choice =
            LevelChoice { level, wanted, lo, hi, levels: p.levels.len(), bricks_read: 0, bricks_cached: 0, lease };
        let box_entry = if whole && level == p.held {
            entry.clone()
        } else {
            let (loaded, read, cached) = p.read_box(level, lo, hi, bytes).map_err(|e| {
                AppError::new_status(
                    axum::http::StatusCode::BAD_GATEWAY,
                    "multiscale_read_failed",
                    format!("{}: a level of the multiscale store could not be read: {e}", entry.name),
                )
            })?;
            (choice.bricks_read, choice.bricks_cached) = (read, cached);
            Arc::new(box_entry(entry, loaded.volume.covering_range(p.range.0, p.range.1), &choice))
        };
        // The finest level whole: the request as it is, as on that level held in memory.
        if whole && level == 0 {
            return Ok(Some((box_entry, params.clone(), choice)));
        }
        let Some(moved) = moved(params, &box_entry.volume, r0, c0, &lo, &dims) else { return Ok(None) };
        return Ok(Some((box_entry, moved, choice)));
    }
    Ok(None)
}

/// The entry of a box: the pyramid entry's name, defaults and histogram (its transfer function is
/// resolved already), the box's voxels, an identity of its own.
fn box_entry(entry: &VolumeEntry, volume: voxcast_core::Volume, choice: &LevelChoice) -> VolumeEntry {
    let mut h = Hasher128::default();
    h.write(&entry.hash.to_le_bytes());
    h.write(format!("level {} box {:?}..{:?}", choice.level, choice.lo, choice.hi).as_bytes());
    VolumeEntry {
        id: entry.id.clone(),
        name: entry.name.clone(),
        source: entry.source.clone(),
        format: entry.format.clone(),
        volume,
        hash: h.finish(),
        default_preset: entry.default_preset,
        notes: Vec::new(),
        histogram: entry.histogram.clone(),
        stated_modality: entry.stated_modality,
        defaults: entry.defaults.clone(),
        classified: voxcast_core::KeptClassification::default(),
        pyramid: None,
    }
}

/// `params` (in the finest level's frame: bounding radius `r0`, centre `c0` in patient space) in
/// the frame of `volume`, the box from voxel `lo` of a level of `dims`: the same eye and view
/// (camera target moved by the centres' difference, zoom scaled by the radii), the crop box in
/// the box's normalised coordinates, the clip plane at the same place. `None` when the crop leaves
/// nothing of the box or the zoom would leave its range.
fn moved(
    params: &RenderRequest,
    volume: &voxcast_core::Volume,
    r0: f32,
    c0: Vec3,
    lo: &[usize; 3],
    dims: &[usize; 3],
) -> Option<RenderRequest> {
    let mut out = params.clone();
    let cb = volume.patient_centre();
    let rb = volume.world_half_extent().length();
    out.camera.target = params.camera.target + (c0 - cb);
    out.camera.zoom = params.camera.zoom * rb / r0;
    if !(0.01..=1000.0).contains(&out.camera.zoom) {
        return None;
    }
    let nb = volume.dims();
    let crop = &mut out.settings.crop;
    for m in 0..3 {
        let to_box = |x: f32| ((x * dims[m] as f32 - lo[m] as f32) / nb[m] as f32).clamp(0.0, 1.0);
        crop.lo[m] = to_box(params.settings.crop.lo[m]);
        crop.hi[m] = to_box(params.settings.crop.hi[m]);
        if crop.lo[m] >= crop.hi[m] {
            return None;
        }
    }
    if let Some(plane) = crop.plane.as_mut() {
        let n = Vec3::from_array(plane.normal).normalize_or_zero();
        plane.offset = ((plane.offset * r0 - n.dot(cb - c0)) / rb).clamp(-1.0, 1.0);
    }
    Some(out)
}
