//! Finding the volume a request names: in memory, else in the shared store (read on a blocking
//! thread, since it may be gigabytes), so any replica serves any stored volume.

use crate::AppState;
use crate::entry::VolumeEntry;
use crate::error::AppError;
use std::sync::Arc;

/// The volume `id` (or the default one for `None`); a 404 naming the known ids otherwise.
pub async fn resolve(s: &AppState, id: Option<&str>) -> Result<Arc<VolumeEntry>, AppError> {
    let Some(id) = id else { return s.volumes.resolve(None) };
    if s.volumes.store().is_none() {
        return s.volumes.resolve(Some(id));
    }
    // A stored volume deleted by another process must not be served from memory.
    if let Some(e) = s.volumes.get_current(id) {
        return Ok(e);
    }
    let (state, key) = (s.clone(), id.to_owned());
    let found =
        tokio::task::spawn_blocking(move || state.volumes.load_stored(&key)).await.map_err(AppError::internal)??;
    match found {
        Some(e) => Ok(e),
        None => s.volumes.resolve(Some(id)),
    }
}
