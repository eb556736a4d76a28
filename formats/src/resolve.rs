//! Data files named by a header (`.nhdr`, `.mhd`, vtk.js `index.json`), and the path check that
//! keeps them inside the header's folder.
//!
//! The parsers never touch a file system: they ask a [`Resolve`] for the bytes of a relative
//! name. Every name goes through [`safe_relative_path`] first, and the resolver receives the
//! normalised form it returns; a server should still call [`safe_relative_path`] itself before
//! joining the name to its folder (and refuse symlinks leaving the folder, which only it can see).

use crate::{BoxError, Format, FormatError};

/// Supplies the bytes of a data file named by a header, relative to the header's folder.
///
/// Implemented for every `FnMut(&str) -> Result<Vec<u8>, E>` whose error converts into
/// [`BoxError`] (for example `|name| std::fs::read(dir.join(name))`). Use [`NoDataFiles`] for
/// sources known to be self-contained.
pub trait Resolve {
    /// Returns the bytes of `name`, a path already checked by [`safe_relative_path`].
    fn resolve(&mut self, name: &str) -> Result<Vec<u8>, BoxError>;
}

impl<F, E> Resolve for F
where
    F: FnMut(&str) -> Result<Vec<u8>, E>,
    E: Into<BoxError>,
{
    fn resolve(&mut self, name: &str) -> Result<Vec<u8>, BoxError> {
        self(name).map_err(Into::into)
    }
}

/// A resolver that has no files: any header that names a data file fails with
/// [`FormatError::Resolve`].
#[derive(Clone, Copy, Debug, Default)]
pub struct NoDataFiles;

impl Resolve for NoDataFiles {
    fn resolve(&mut self, _name: &str) -> Result<Vec<u8>, BoxError> {
        Err("no data files are available to this parser (only self-contained files can be read)".into())
    }
}

/// Checks that `name` is a relative path that stays inside its folder and returns it normalised:
/// `\` becomes `/`, and empty and `.` components are dropped (`./a//b` gives `a/b`).
///
/// Rejected: an empty name, an absolute path (`/x`, `\x`), a Windows drive or URL scheme (any
/// `:`), any `..` component, and control characters (NUL, newlines). This is a pure string
/// check; the caller still owns the file system (symlinks, permissions).
pub fn safe_relative_path(name: &str) -> Result<String, &'static str> {
    if name.trim().is_empty() {
        return Err("the name is empty");
    }
    if name.chars().any(char::is_control) {
        return Err("the name contains a control character");
    }
    if name.starts_with('/') || name.starts_with('\\') {
        return Err("absolute paths are not allowed");
    }
    if name.contains(':') {
        return Err("drive letters and URL schemes (`:`) are not allowed");
    }
    let mut parts = Vec::new();
    for part in name.split(['/', '\\']) {
        match part {
            "" | "." => {}
            ".." => return Err("`..` would leave the header's folder"),
            p => parts.push(p),
        }
    }
    if parts.is_empty() {
        return Err("the name has no file component");
    }
    Ok(parts.join("/"))
}

/// Checks `name` and asks `resolve` for it, mapping failures into [`FormatError`].
pub(crate) fn fetch(resolve: &mut dyn Resolve, format: Format, name: &str) -> Result<Vec<u8>, FormatError> {
    let safe =
        safe_relative_path(name).map_err(|reason| FormatError::UnsafePath { format, name: name.to_owned(), reason })?;
    resolve.resolve(&safe).map_err(|source| FormatError::Resolve { format, name: safe, source })
}
