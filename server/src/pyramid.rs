//! A multiscale volume read out of core: an OME-Zarr pyramid (a folder or an `http://` store)
//! whose finest level does not fit the volume budget. The service holds the finest level that
//! fits (the entry's volume, for slices, downloads and the listing); a render reads the box of
//! the level its view needs ([`crate::lod`]) through a brick cache of decoded chunks under
//! `--brick-budget-mb`, least recently used out.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use voxcast_core::Volume;
use voxcast_formats::{Limits, Loaded, ZarrChunkCache, ZarrLevel, ZarrPyramid, ZarrStore};

/// Where a pyramid's keys are.
#[derive(Debug, Clone)]
pub enum PyramidSource {
    Dir(PathBuf),
    Url(String),
}

/// Decoded chunks kept between renders, at most `budget` bytes, least recently used out.
#[derive(Debug, Default)]
pub struct BrickCache {
    map: HashMap<String, (Arc<Vec<u8>>, u64)>,
    bytes: usize,
    budget: usize,
    /// Bytes of the budget a read in progress needs for its box (its bytes as assembled and as
    /// decoded): the cache keeps at most the rest.
    reserved: usize,
    clock: u64,
    /// Chunks served from the cache, and read from the store, since the pyramid opened.
    pub hits: u64,
    pub misses: u64,
}

impl BrickCache {
    #[must_use]
    pub fn new(budget: usize) -> Self {
        Self { budget, ..Self::default() }
    }

    /// Bytes held now.
    #[must_use]
    pub fn bytes(&self) -> usize {
        self.bytes
    }
}

impl ZarrChunkCache for BrickCache {
    fn get(&mut self, key: &str) -> Option<Arc<Vec<u8>>> {
        self.clock = self.clock.saturating_add(1);
        let clock = self.clock;
        let found = self.map.get_mut(key).map(|(b, used)| {
            *used = clock;
            b.clone()
        });
        if found.is_some() {
            self.hits = self.hits.saturating_add(1);
        } else {
            self.misses = self.misses.saturating_add(1);
        }
        found
    }

    fn put(&mut self, key: &str, bytes: Arc<Vec<u8>>) {
        let n = bytes.len();
        let room = self.budget.saturating_sub(self.reserved);
        if n > room {
            return;
        }
        self.evict_to(room.saturating_sub(n));
        self.clock = self.clock.saturating_add(1);
        if let Some((old, _)) = self.map.insert(key.to_owned(), (bytes, self.clock)) {
            self.bytes = self.bytes.saturating_sub(old.len());
        }
        self.bytes = self.bytes.saturating_add(n);
    }
}

impl BrickCache {
    /// Drops the least recently used chunks until at most `keep` bytes are held.
    fn evict_to(&mut self, keep: usize) {
        while self.bytes > keep {
            let Some(oldest) = self.map.iter().min_by_key(|(_, (_, used))| *used).map(|(k, _)| k.clone()) else {
                break;
            };
            if let Some((b, _)) = self.map.remove(&oldest) {
                self.bytes = self.bytes.saturating_sub(b.len());
            }
        }
    }
}

/// One level's place in patient space: a one-voxel read of its first voxel.
#[derive(Debug)]
pub struct LevelGeometry {
    pub level: ZarrLevel,
    /// The level's voxel (0, 0, 0) as a volume: its orientation (directions, origin) and spacing.
    pub corner: Volume,
}

/// An opened pyramid: its levels, which one the entry holds, the brick cache.
#[derive(Debug)]
pub struct Pyramid {
    pub source: PyramidSource,
    image: ZarrPyramid,
    pub levels: Vec<LevelGeometry>,
    /// The level the entry's volume is.
    pub held: usize,
    /// The brick budget, bytes: the cache and the box of one render each stay within it.
    pub budget: usize,
    /// The value range every level and box renders with (the image's stated range, else the
    /// held level's, widened by each box's own).
    pub range: (f32, f32),
    cache: Mutex<BrickCache>,
    /// One read at a time (the cache's budget is not exceeded by reads racing).
    reading: Mutex<()>,
    /// Bytes of the boxes renders in flight hold ([`BoxLease`]): with the cache, within the budget.
    in_flight: Mutex<usize>,
}

/// A render's hold on the bytes of its box, given back when it is dropped.
#[derive(Debug)]
pub struct BoxLease {
    pyramid: Arc<Pyramid>,
    bytes: usize,
}

impl Drop for BoxLease {
    fn drop(&mut self) {
        if let Ok(mut n) = self.pyramid.in_flight.lock() {
            *n = n.saturating_sub(self.bytes);
        }
    }
}

/// Takes `bytes` for a box of `pyramid`, when the boxes in flight and it stay within half the
/// budget (the other half is the cache's and the read's); `None` otherwise: the render reads a
/// coarser level, never more memory.
#[must_use]
pub fn lease(pyramid: &Arc<Pyramid>, bytes: usize) -> Option<BoxLease> {
    let mut n = pyramid.in_flight.lock().ok()?;
    let next = n.checked_add(bytes).filter(|&t| t.saturating_mul(2) <= pyramid.budget)?;
    *n = next;
    Some(BoxLease { pyramid: pyramid.clone(), bytes })
}

impl Pyramid {
    /// Opens the pyramid at `source`; the entry holds `held`.
    pub fn open(source: PyramidSource, held: usize, budget: usize) -> anyhow::Result<Self> {
        let mut store = open_store(&source, budget)?;
        let image = ZarrPyramid::open(store.as_mut()).map_err(|e| anyhow::anyhow!("{e}"))?;
        let limits = Limits::with_max_bytes(u64::try_from(budget).unwrap_or(u64::MAX));
        let levels = image
            .levels()
            .into_iter()
            .enumerate()
            .map(|(l, level)| {
                let corner = image
                    .read_box(store.as_mut(), l, [0; 3], [1; 3], &limits, None)
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                Ok(LevelGeometry { level, corner: corner.volume })
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let range = image.value_range().map_or((f32::INFINITY, f32::NEG_INFINITY), |(a, b)| (a as f32, b as f32));
        Ok(Self {
            source,
            image,
            levels,
            held,
            budget,
            range,
            cache: Mutex::new(BrickCache::new(budget)),
            reading: Mutex::new(()),
            in_flight: Mutex::new(0),
        })
    }

    /// The pyramid, its entry holding `held` of value range `range` (covered by the pyramid's).
    #[must_use]
    pub fn holding(self, held: usize, range: (f32, f32)) -> Self {
        let range = (self.range.0.min(range.0), self.range.1.max(range.1));
        Self { held, range, ..self }
    }

    /// The voxels `lo..hi` of `level`, through the brick cache, and the chunks it read from the
    /// store and took from the cache. `box_bytes`: the box's voxels, leased ([`lease`]); the cache
    /// first makes room for the boxes in flight and this one's second copy while it is decoded,
    /// so the cache, the boxes and the read stay within the budget together.
    pub fn read_box(
        &self,
        level: usize,
        lo: [usize; 3],
        hi: [usize; 3],
        box_bytes: usize,
    ) -> anyhow::Result<(Loaded, u64, u64)> {
        let _one = self.reading.lock().map_err(|_| anyhow::anyhow!("the pyramid's reader failed before"))?;
        let mut store = open_store(&self.source, self.budget)?;
        let limits = Limits::with_max_bytes(u64::try_from(self.budget).unwrap_or(u64::MAX));
        let mut cache = self.cache.lock().map_err(|_| anyhow::anyhow!("the brick cache failed before"))?;
        let (hits, misses) = (cache.hits, cache.misses);
        let in_flight = self.in_flight.lock().map_or(self.budget, |n| *n);
        cache.reserved = in_flight.saturating_add(box_bytes).min(self.budget);
        let keep = self.budget.saturating_sub(cache.reserved);
        cache.evict_to(keep);
        let loaded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            self.image.read_box(store.as_mut(), level, lo, hi, &limits, Some(&mut *cache))
        }))
        .map_err(|_| anyhow::anyhow!("the Zarr reader failed on this box (a bug, reported above)"));
        cache.reserved = in_flight.min(self.budget);
        let loaded = loaded?;
        let loaded = loaded.map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok((loaded, cache.misses.saturating_sub(misses), cache.hits.saturating_sub(hits)))
    }

    /// `(hits, misses, bytes held)` of the brick cache.
    #[must_use]
    pub fn cache_counts(&self) -> (u64, u64, usize) {
        self.cache.lock().map_or((0, 0, 0), |c| (c.hits, c.misses, c.bytes()))
    }
}

/// A store over `source`: the folder (keys never leave it) or the URL.
fn open_store(source: &PyramidSource, budget: usize) -> anyhow::Result<Box<dyn ZarrStore>> {
    Ok(match source {
        PyramidSource::Dir(dir) => {
            let root = dir.canonicalize().map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
            Box::new(move |key: &str| crate::zarr::read_key(&root, key))
        }
        PyramidSource::Url(url) => Box::new(crate::zarr_http::HttpStore::new(url, budget)?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_brick_cache_keeps_the_most_recent_within_its_budget_and_the_room_a_read_needs() {
        let mut c = BrickCache::new(100);
        for k in ["a", "b", "c"] {
            c.put(k, Arc::new(vec![0; 40]));
        }
        // 120 bytes put into 100: the oldest, `a`, went.
        assert_eq!(c.bytes(), 80);
        assert!(c.get("a").is_none() && c.get("b").is_some());
        // `b` was used last: `c` goes for `d`.
        c.put("d", Arc::new(vec![0; 40]));
        assert!(c.get("c").is_none() && c.get("b").is_some() && c.get("d").is_some());
        // A read reserving 70 bytes leaves 30: one chunk of 40 is not kept, and the cache shrinks.
        c.reserved = 70;
        c.evict_to(30);
        assert_eq!(c.bytes(), 0);
        c.put("e", Arc::new(vec![0; 40]));
        assert!(c.get("e").is_none());
        c.put("f", Arc::new(vec![0; 20]));
        assert_eq!(c.bytes(), 20);
        // Larger than the budget: never kept.
        c.reserved = 0;
        c.put("g", Arc::new(vec![0; 101]));
        assert!(c.get("g").is_none());
        assert_eq!((c.hits, c.misses), (3, 4));
    }
}
