//! The service's cache of Levoy's RGBO volumes: the shared [`RgboCache`] (`voxcast-request`,
//! the viewer's workers use it too) keyed by volume content hash, with every entry within the
//! budget of `--rgbo-cache-mb` ([`RgboPolicy::shared`]), and the admission that keeps a render
//! from building an RGBO volume larger than that whole budget.

use crate::AppError;
use voxcast_core::RgboPrecision;
use voxcast_request::{RgboCache, RgboPolicy};

/// The service's cache, `budget_bytes` for every entry together.
#[must_use]
pub fn service_cache(budget_bytes: usize) -> RgboCache {
    RgboCache::new(RgboPolicy::shared(budget_bytes))
}

/// Refuses (413 naming `pipeline`) a Levoy render whose RGBO volume of `voxels` voxels at
/// `precision` would exceed `cache`'s whole budget: building it would allocate that much for one
/// frame, outside any bound. Checked before anything is built.
pub fn admit(cache: &RgboCache, voxels: usize, precision: RgboPrecision) -> Result<(), AppError> {
    let budget = cache.policy().budget_bytes;
    let need = voxels.saturating_mul(precision.voxel_bytes());
    if need > budget {
        return Err(AppError::too_large(
            "pipeline",
            format!(
                "Levoy's pipeline needs an RGBO volume of {need} bytes ({voxels} voxels at {} bytes, rgbo={}) for this \
                 volume, more than this server's RGBO budget of {budget} bytes (--rgbo-cache-mb)",
                precision.voxel_bytes(),
                precision.name(),
            ),
            "pipeline=fused (no intermediate volume), rgbo=u8, or a larger --rgbo-cache-mb",
        ));
    }
    Ok(())
}
