//! Zarr and OME-Zarr: a store of files cut from the input (`KEY\0BYTES` records separated by
//! `\0\x01\0`), read by `parse_zarr` within a 16 MiB budget; and the input as a zipped store.
#![no_main]
use std::collections::HashMap;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let limits = voxcast_formats::Limits::with_max_bytes(1 << 24);
    let mut files = HashMap::new();
    let sep: &[u8] = b"\0\x01\0";
    let mut rest = data;
    loop {
        let (record, next) = match rest.windows(sep.len()).position(|w| w == sep) {
            Some(i) => (&rest[..i], Some(&rest[i + sep.len()..])),
            None => (rest, None),
        };
        if let Some(p) = record.iter().position(|&b| b == 0) {
            files.insert(String::from_utf8_lossy(&record[..p]).into_owned(), record[p + 1..].to_vec());
        }
        match next {
            Some(n) => rest = n,
            None => break,
        }
    }
    let mut store = |k: &str| -> Result<Option<Vec<u8>>, String> { Ok(files.get(k).cloned()) };
    let _ = voxcast_formats::parse_zarr(&mut store, voxcast_formats::ZarrOptions::default(), &limits);
    if let Ok(mut zipped) = voxcast_formats::ZipStore::new(data, &limits) {
        let _ = voxcast_formats::parse_zarr(&mut zipped, voxcast_formats::ZarrOptions::default(), &limits);
    }
});
