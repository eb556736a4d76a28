//! The compact VXCV form of `GET /api/volumes/{id}/data`: the one decoder the server's tests and
//! the viewer use (`voxcast_formats::vxcv`), and a round trip of what it accepts.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let limits = voxcast_formats::Limits::with_max_bytes(64 << 20);
    if let Ok(volume) = voxcast_formats::vxcv::decode_with(data, &limits) {
        let again = voxcast_formats::vxcv::decode_with(&voxcast_formats::vxcv::encode(&volume), &limits);
        assert!(again.is_ok_and(|v| v == volume), "an accepted volume round-trips");
    }
});
