//! Forged identity: volumes that differ in one voxel or one geometry field must never share a
//! content hash, an ETag, or a 304.

use crate::http::{Row, get, post, request, row};
use std::net::SocketAddr;

/// A 8 x 8 x 8 u8 NRRD in LPS with the given spacing, direction and origin; `bump` adds one to
/// the last voxel.
fn volume(spacing: [f64; 3], rotate_deg: f64, origin: [f64; 3], bump: bool) -> Vec<u8> {
    let (s, c) = rotate_deg.to_radians().sin_cos();
    let axes = [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]];
    let dirs: Vec<String> = (0..3)
        .map(|a| format!("({},{},{})", axes[a][0] * spacing[a], axes[a][1] * spacing[a], axes[a][2] * spacing[a]))
        .collect();
    let mut b = format!(
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 8 8 8\nspace: left-posterior-superior\n\
         space directions: {}\nspace origin: ({},{},{})\nencoding: raw\n\n",
        dirs.join(" "),
        origin[0],
        origin[1],
        origin[2]
    )
    .into_bytes();
    b.extend((0..512u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8 | 1));
    if bump {
        let last = b.len() - 1;
        b[last] = b[last].wrapping_add(1);
    }
    b
}

pub async fn forged_identity(addr: SocketAddr) -> Vec<Row> {
    let variants = [
        ("base", volume([1.0, 1.0, 1.0], 0.0, [0.0, 0.0, 0.0], false)),
        ("one voxel", volume([1.0, 1.0, 1.0], 0.0, [0.0, 0.0, 0.0], true)),
        ("spacing z 1.0 to 1.5", volume([1.0, 1.0, 1.5], 0.0, [0.0, 0.0, 0.0], false)),
        ("origin z +0.5 mm", volume([1.0, 1.0, 1.0], 0.0, [0.0, 0.0, 0.5], false)),
        ("direction turned 1°", volume([1.0, 1.0, 1.0], 1.0, [0.0, 0.0, 0.0], false)),
    ];
    let tag = format!("{:x}", std::process::id());
    let mut ids = Vec::new();
    let mut hashes = Vec::new();
    let mut statuses = Vec::new();
    for (i, (_, body)) in variants.iter().enumerate() {
        let r = post(addr, &format!("/api/volumes?name=ident{tag}v{i}.nrrd"), body).await;
        statuses.push(r.status);
        ids.push(r.json()["id"].as_str().unwrap_or("").to_owned());
        hashes.push(r.json()["content_hash"].as_str().unwrap_or("").to_owned());
    }
    let distinct = |v: &[String]| {
        let mut s = v.to_vec();
        s.sort();
        s.dedup();
        s.len() == v.len() && v.iter().all(|x| !x.is_empty())
    };
    let mut data_tags = Vec::new();
    let mut render_tags = Vec::new();
    let mut slice_tags = Vec::new();
    for id in &ids {
        data_tags.push(get(addr, &format!("/api/volumes/{id}/data")).await.header("etag"));
        render_tags.push(get(addr, &format!("/api/render?volume={id}&width=16&height=16")).await.header("etag"));
        slice_tags.push(get(addr, &format!("/api/slice?volume={id}&axis=k&index=7")).await.header("etag"));
    }
    let names: Vec<&str> = variants.iter().map(|v| v.0).collect();
    let mut rows = vec![row(
        "forged identity",
        format!("five uploads apart in one field: {}", names.join(", ")),
        "five 201s, five different content_hash and download ETags",
        format!(
            "statuses {statuses:?}; {} distinct hashes, {} distinct download ETags",
            {
                let mut h = hashes.clone();
                h.sort();
                h.dedup();
                h.len()
            },
            {
                let mut h = data_tags.clone();
                h.sort();
                h.dedup();
                h.len()
            }
        ),
        statuses.iter().all(|s| *s == 201) && distinct(&hashes) && distinct(&data_tags),
    )];
    // The base's ETags offered for every volume: only the base may answer 304.
    let (mut data_codes, mut render_codes, mut slice_codes) = (Vec::new(), Vec::new(), Vec::new());
    for id in &ids {
        let h = |t: &str| format!("If-None-Match: {t}\r\n");
        let d = request(addr, "GET", &format!("/api/volumes/{id}/data"), &h(&data_tags[0]), &[]).await;
        data_codes.push(d.map_or(0, |r| r.status));
        let r = request(addr, "GET", &format!("/api/render?volume={id}&width=16&height=16"), &h(&render_tags[0]), &[])
            .await;
        render_codes.push(r.map_or(0, |r| r.status));
        let s = request(addr, "GET", &format!("/api/slice?volume={id}&axis=k&index=7"), &h(&slice_tags[0]), &[]).await;
        slice_codes.push(s.map_or(0, |r| r.status));
    }
    let only_first = |v: &[u16]| v.first() == Some(&304) && v[1..].iter().all(|s| *s == 200);
    rows.push(row(
        "forged identity",
        "the base volume's download, render and slice ETags in `If-None-Match` on all five",
        "304 for the base only, 200 for the other four; render and slice ETags all different",
        format!(
            "download {data_codes:?}, render {render_codes:?}, slice {slice_codes:?}; distinct render ETags: {}, slice: {}",
            distinct(&render_tags),
            distinct(&slice_tags)
        ),
        only_first(&data_codes)
            && only_first(&render_codes)
            && only_first(&slice_codes)
            && distinct(&render_tags)
            && distinct(&slice_tags),
    ));
    rows
}
