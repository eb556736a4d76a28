//! A zip of DICOM files (an upload of a folder): its entries as `(name, bytes)`, bounded.

use std::io::{Cursor, Read};

use crate::error::widen;
use crate::{Format, FormatError, Limits};

/// Most entries read from one archive.
pub const MAX_ZIP_ENTRIES: usize = 100_000;

/// The files of a zip archive (folders and `__MACOSX/` resource forks left out), in archive
/// order. Every inflated byte counts against the inflation budget of `limits` (twice its volume
/// budget by default: pixels plus headers, with room for a second series), and inflation stops
/// there: a bomb costs no more.
pub fn unzip_files(bytes: &[u8], limits: &Limits) -> Result<Vec<(String, Vec<u8>)>, FormatError> {
    let f = Format::Dicom;
    let zip_err = |e: zip::result::ZipError| FormatError::Decompress { format: f, codec: "zip", detail: e.to_string() };
    let mut archive = zip::ZipArchive::new(Cursor::new(bytes)).map_err(zip_err)?;
    if archive.len() > MAX_ZIP_ENTRIES {
        return Err(FormatError::unsupported(
            f,
            "archive",
            format!("{} entries (at most {MAX_ZIP_ENTRIES})", archive.len()),
        ));
    }
    let budget = &limits.inflation;
    let mut out = Vec::new();
    for i in 0..archive.len() {
        let entry = archive.by_index(i).map_err(zip_err)?;
        let name = entry.name().to_owned();
        if entry.is_dir() || name.starts_with("__MACOSX/") {
            continue;
        }
        let what = format!("zip entry `{name}`");
        let left = budget.left();
        let mut data = Vec::new();
        let reserve = usize::try_from(entry.size().min(left).min(widen(bytes.len()).saturating_mul(1032))).unwrap_or(0);
        data.try_reserve(reserve).map_err(|_| budget.exceeded(f, "zip", &what, entry.size()))?;
        entry.take(left.saturating_add(1)).read_to_end(&mut data).map_err(|e| FormatError::Decompress {
            format: f,
            codec: "zip",
            detail: format!("`{name}`: {e}"),
        })?;
        budget.charge(f, "zip", &what, widen(data.len()))?;
        out.push((name, data));
    }
    Ok(out)
}
