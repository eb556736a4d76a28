//! Siemens mosaics: an MR volume (one time point of an fMRI or diffusion run) stored as one image
//! whose tiles are its slices, row by row. The tile count comes from the CSA image header's
//! `NumberOfImagesInMosaic` (0029,1010), else the private (0019,100A); the grid is the smallest
//! square that holds them. Image Position (Patient) is the top-left corner of the whole mosaic: the
//! first slice's is found by moving half the difference of the mosaic's and a tile's sizes along
//! the row and column directions (as dcm2niix does), the others one Spacing Between Slices (else
//! Slice Thickness) further each along the CSA header's `SliceNormalVector` (else the normal of
//! the orientation).

/// Where a slice's tile lies in its mosaic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Tile {
    /// The mosaic's size in pixels.
    pub rows: u16,
    pub columns: u16,
    /// Tiles a row of the mosaic.
    pub grid: usize,
    /// This slice's tile, row by row.
    pub index: usize,
}

/// What a mosaic file states about itself.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct MosaicInfo {
    pub images: Option<usize>,
    pub normal: Option<[f64; 3]>,
}

/// `NumberOfImagesInMosaic` and `SliceNormalVector` from a CSA header (the `SV10` layout, or the
/// older one without it). Anything malformed is nothing found.
pub(crate) fn csa(bytes: &[u8]) -> MosaicInfo {
    let mut out = MosaicInfo::default();
    let le32 =
        |at: usize| -> Option<u32> { bytes.get(at..at.checked_add(4)?)?.try_into().ok().map(u32::from_le_bytes) };
    let (mut at, count) = if bytes.starts_with(b"SV10") { (16usize, le32(8)) } else { (8usize, le32(0)) };
    let count = count.unwrap_or(0).min(1024);
    for _ in 0..count {
        let Some(name) = bytes.get(at..at.saturating_add(64)) else { return out };
        let name_end = name.iter().position(|&b| b == 0).unwrap_or(name.len());
        let name = String::from_utf8_lossy(name.get(..name_end).unwrap_or_default()).into_owned();
        let Some(items) = le32(at.saturating_add(76)) else { return out };
        at = at.saturating_add(84);
        let mut values = Vec::new();
        for _ in 0..items.min(64) {
            let Some(len) = le32(at.saturating_add(4)) else { return out };
            let len = usize::try_from(len).unwrap_or(usize::MAX);
            let start = at.saturating_add(16);
            let Some(v) = bytes.get(start..start.saturating_add(len)) else { return out };
            let end = v.iter().position(|&b| b == 0).unwrap_or(v.len());
            values.push(String::from_utf8_lossy(v.get(..end).unwrap_or_default()).trim().to_owned());
            // Values are padded to 4 bytes.
            at = start.saturating_add(len.div_ceil(4).saturating_mul(4));
        }
        match name.as_str() {
            "NumberOfImagesInMosaic" => {
                out.images = values.first().and_then(|v| v.parse::<f64>().ok()).map(|v| v as usize)
            }
            "SliceNormalVector" => {
                let v: Vec<f64> = values.iter().filter_map(|v| v.parse().ok()).collect();
                if let &[x, y, z] = v.as_slice() {
                    out.normal = Some([x, y, z]);
                }
            }
            _ => {}
        }
    }
    out
}

/// The pixels of tile `tile` (little-endian samples of `bytes_per_sample`) cut out of the whole
/// mosaic's `mosaic`.
pub(crate) fn cut(mosaic: &[u8], tile: Tile, rows: usize, columns: usize, bytes_per_sample: usize) -> Vec<u8> {
    let grid = tile.grid.max(1);
    let r0 = (tile.index.checked_div(grid).unwrap_or(0)).saturating_mul(rows);
    let c0 = (tile.index.checked_rem(grid).unwrap_or(0)).saturating_mul(columns);
    let stride = usize::from(tile.columns).saturating_mul(bytes_per_sample);
    let mut out = Vec::with_capacity(rows.saturating_mul(columns).saturating_mul(bytes_per_sample));
    for r in 0..rows {
        let start = (r0.saturating_add(r)).saturating_mul(stride).saturating_add(c0.saturating_mul(bytes_per_sample));
        let end = start.saturating_add(columns.saturating_mul(bytes_per_sample));
        out.extend_from_slice(mosaic.get(start..end).unwrap_or_default());
    }
    out
}
