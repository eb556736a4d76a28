//! Volume file parsers, from bytes (no file system access), shared by the server and the browser.
#![forbid(unsafe_code)]
