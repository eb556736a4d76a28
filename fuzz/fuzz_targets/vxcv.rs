//! The compact VXCV form of `GET /api/volumes/{id}/data`: the server's decoder and the viewer's.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = voxcast_server::volumes::decode_volume(data);
    let _ = voxcast_web::session::volume_from_vxcv(data);
});
