//! The first leaps of a packet of rays at once: lanes across rays, where the sample kernels'
//! lanes run along one ray ([`crate::wide`]).
//!
//! A ray's macrocell walk is a chain: where a run ends decides where the next one starts, and
//! each run is a short chain of dependent arithmetic and one load (locate the macrocell, read its
//! reach, compute the exit). Walked ray by ray, most of a run's time is that chain's latency.
//! Most runs are a ray's first ones, through the air before the first non-empty macrocell
//! (measured in docs/decisions.md, "Coherent packets for the walk's first runs"). [`first_leaps`] walks
//! them for [`PACKET`] adjacent rays together, one ray a lane, so the chains of the packet's rays
//! overlap, and joins each ray's first span of non-empty runs; each ray then continues its own
//! walk from where its lane stopped ([`crate::pipeline`]'s `walk_ray`, from an [`Entry`]).
//!
//! Exact: each lane performs [`EmptySpace::run`]'s operations on its own ray, in the same order
//! (the lane arithmetic of [`crate::lanes`], whose `max` / `min` / truncation are glam's), so it
//! finds the same runs, the same first span and the same leapt count as the ray's own walk
//! (asserted against it on random rays of every octant in the tests; the frames are identical
//! to the scalar loop's, which walks without packets).

// Lane loops index several arrays by the lane in one body; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

use crate::empty_space::{EmptySpace, MacrocellRun, Walk};
use crate::lanes::{F32s, Mask, any, mask};
use crate::ray::RaySegment;
use crate::sampling::Lattice;

/// Rays a packet holds: one row of a render tile.
pub const PACKET: usize = 8;

/// Where a ray's walk goes on from: sample `k`, after `leapt` samples leapt, and, when `k` is
/// still a sample of the ray, the first span of non-empty runs that starts there.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Entry {
    pub k: u32,
    pub leapt: u32,
    pub span: Option<Span>,
}

/// A ray's first span as `walk_ray` joins it: consecutive non-empty runs from the entry's `k`
/// to `end`, joined while shorter than `len` samples (the walk's span length, for which it was
/// found), and `after`, the empty run found at `end` when the joining stopped there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    pub len: u32,
    pub end: u32,
    pub after: Option<MacrocellRun>,
}

/// A ray's walk over the macrocells: the frame's empty space, the lattice it covers, and where
/// the walk starts (the default [`Entry`]: the ray's first sample, or what [`first_leaps`] found).
#[derive(Clone, Copy, Debug)]
pub struct Leaps<'a> {
    pub es: &'a EmptySpace,
    pub lattice: &'a Lattice,
    pub from: Entry,
}

/// The walk constants of [`PACKET`] rays, one lane a ray (structure of arrays).
struct Lanes {
    start: [F32s<PACKET>; 3],
    delta: [F32s<PACKET>; 3],
    inv_delta: [F32s<PACKET>; 3],
    sign: [F32s<PACKET>; 3],
    up: [F32s<PACKET>; 3],
    edge: [F32s<PACKET>; 3],
    margin: [F32s<PACKET>; 3],
    reach_base: [u32; PACKET],
    samples: [u32; PACKET],
}

impl Lanes {
    /// The lanes of `rays` (a missing ray: a lane of no samples, never live).
    #[inline(always)]
    fn new(es: &EmptySpace, lattice: &Lattice, rays: &[Option<RaySegment>; PACKET]) -> Self {
        let zero = [F32s::splat(0.0); 3];
        let mut lanes = Self {
            start: zero,
            delta: zero,
            inv_delta: zero,
            sign: zero,
            up: zero,
            edge: zero,
            margin: zero,
            reach_base: [0; PACKET],
            samples: [0; PACKET],
        };
        for (l, ray) in rays.iter().enumerate() {
            let Some(ray) = ray else { continue };
            let w = es.walk(lattice, ray);
            let start = ray.start.to_array();
            let delta = ray.delta.to_array();
            for a in 0..3 {
                lanes.start[a].0[l] = start[a];
                lanes.delta[a].0[l] = delta[a];
                lanes.inv_delta[a].0[l] = w.inv_delta[a];
                lanes.sign[a].0[l] = w.sign[a];
                lanes.up[a].0[l] = w.up[a];
                lanes.edge[a].0[l] = w.edge[a];
                lanes.margin[a].0[l] = w.margin[a];
            }
            // `fits_packet`: the reach maps' length fits u32.
            lanes.reach_base[l] = w.reach_base as u32;
            lanes.samples[l] = ray.samples;
        }
        lanes
    }
}

/// Whether [`first_leaps`] may walk `es` (its reach maps' indices fit `u32` lanes).
#[must_use]
pub fn fits_packet(es: &EmptySpace) -> bool {
    u32::try_from(es.reach.len()).is_ok()
}

/// The first leaps of `rays` (adjacent rays of a tile row; `None` where a pixel has no ray):
/// per ray, the [`Entry`] its own walk reaches after the empty runs before its first non-empty
/// macrocell (or its end), with the first span of non-empty runs joined to at least `span`
/// samples, as `walk_ray` finds them one run at a time. A missing ray gets the default entry.
/// For an `es` that [`fits_packet`].
#[inline(always)]
#[must_use]
pub fn first_leaps(
    es: &EmptySpace,
    lattice: &Lattice,
    rays: &[Option<RaySegment>; PACKET],
    span: u32,
) -> [Entry; PACKET] {
    let lanes = Lanes::new(es, lattice, rays);
    // The walk's constants that do not depend on the ray (the grid's and the lattice's), from a
    // walk of any ray.
    let walk =
        Walk::new(es.grid, lattice.max, &RaySegment { start: glam::Vec3::ZERO, delta: glam::Vec3::ONE, samples: 0 });
    let (max, last) = (walk.max.to_array(), walk.last.to_array());
    let strides = [1, walk.strides[1] as u32, walk.strides[2] as u32];
    let Some(reach_last) = es.reach.len().checked_sub(1) else { return [Entry::default(); PACKET] };
    // Per lane: the entry's `k` and leapt count, and the probe, the sample whose run comes next
    // (`k` while leaping, the span's end while joining).
    let mut k = [0u32; PACKET];
    let mut leapt = [0u32; PACKET];
    let mut probe = [0u32; PACKET];
    let mut after_end = [0u32; PACKET];
    let mut has_after = [0u32; PACKET];
    let mut leaping: Mask<PACKET> = mask(|l| lanes.samples[l] > 0);
    let mut joining: Mask<PACKET> = [0; PACKET];
    loop {
        let mut live = [0; PACKET];
        for l in 0..PACKET {
            live[l] = leaping[l] | joining[l];
        }
        if !any(live) {
            break;
        }
        let mut kf = [0.0; PACKET];
        for l in 0..PACKET {
            kf[l] = probe[l] as f32;
        }
        let kf = F32s(kf);
        // Per axis: the sample's position (`start + delta k`), its macrocell coordinate
        // (`Walk::locate`) and its linear index.
        let mut p = [F32s::splat(0.0); 3];
        let mut b = [F32s::splat(0.0); 3];
        let mut index = [0u32; PACKET];
        for a in 0..3 {
            p[a] = lanes.start[a] + lanes.delta[a] * kf;
            let q = p[a].max(F32s::splat(0.0)).min(F32s::splat(max[a])) * F32s::splat(walk.inv_size);
            b[a] = q.trunc_small().min(F32s::splat(last[a]));
            let whole = b[a].whole();
            for l in 0..PACKET {
                index[l] += strides[a] * whole[l];
            }
        }
        // The reach of each lane's macrocell (`EmptySpace::run`), then its run's exit
        // (`Walk::exit`): the box `reach - 1` macrocells ahead.
        let mut reach = [0u8; PACKET];
        for l in 0..PACKET {
            reach[l] = es.reach[((lanes.reach_base[l] + index[l]) as usize).min(reach_last)];
        }
        let mut r = [0.0; PACKET];
        for l in 0..PACKET {
            r[l] = f32::from(reach[l].saturating_sub(1));
        }
        let r = F32s(r);
        let mut steps = F32s::splat(f32::INFINITY);
        for a in 0..3 {
            let e = b[a] + lanes.sign[a] * r;
            let outer = mask(|l| (e.0[l] * lanes.sign[a].0[l]) >= lanes.edge[a].0[l]);
            let s = ((e + lanes.up[a]) * F32s::splat(walk.size) - p[a] - lanes.margin[a]) * lanes.inv_delta[a];
            let s = F32s::select_mask(outer, F32s::splat(f32::INFINITY), s);
            steps = if a == 0 { s } else { steps.min(s) };
        }
        let steps = steps.max(F32s::splat(0.0));
        // Every lane's run end (`Walk::exit`'s last step), then the updates as selects over
        // all lanes (a lane's branches would split the packet).
        let mut end = [0u32; PACKET];
        for l in 0..PACKET {
            let (n, at) = (lanes.samples[l], probe[l]);
            let room = n.saturating_sub(at.saturating_add(1));
            let inside = steps.0[l] < room as f32;
            let ahead = if inside { steps.0[l] as u32 } else { 0 };
            end[l] = if inside { at.saturating_add(1).saturating_add(ahead).min(n) } else { n };
        }
        for l in 0..PACKET {
            let (n, e) = (lanes.samples[l], end[l]);
            let empty = reach[l] > 0;
            // `walk_ray`'s loop of empty runs; then the first non-empty run, and the span's
            // next runs, joined while the span is shorter than `span` and the ray goes on; the
            // joining stops at an empty run.
            let leap = leaping[l] != 0 && empty;
            let stop = joining[l] != 0 && empty;
            let join = (leaping[l] | joining[l]) != 0 && !empty;
            leapt[l] += if leap { e - probe[l] } else { 0 };
            k[l] = if leap { e } else { k[l] };
            probe[l] = if leap || join { e } else { probe[l] };
            after_end[l] = if stop { e } else { after_end[l] };
            has_after[l] |= u32::from(stop);
            let more = join && e < n && e - k[l] < span;
            joining[l] = if more { u32::MAX } else { 0 };
            leaping[l] = if leap && e < n { u32::MAX } else { 0 };
        }
    }
    let mut out = [Entry::default(); PACKET];
    for l in 0..PACKET {
        let after = (has_after[l] != 0).then_some(MacrocellRun { empty: true, end: after_end[l] });
        let span = (k[l] < lanes.samples[l]).then_some(Span { len: span, end: probe[l], after });
        out[l] = Entry { k: k[l], leapt: leapt[l], span };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::empty_space::MacroGrid;

    /// The walk of one ray up to the end of its first span, run by run, as `walk_ray` does it.
    fn walked(es: &EmptySpace, lattice: &Lattice, ray: &RaySegment, span: u32) -> Entry {
        let walk = es.walk(lattice, ray);
        let run_at = |k: u32| es.run(&walk, ray.start + ray.delta * k as f32, ray, k);
        let (mut k, mut leapt) = (0, 0);
        while k < ray.samples {
            let run = run_at(k);
            if !run.empty {
                let (mut end, mut after) = (run.end, None);
                while end < ray.samples && end - k < span {
                    let next = run_at(end);
                    if next.empty {
                        after = Some(next);
                        break;
                    }
                    end = next.end;
                }
                return Entry { k, leapt, span: Some(Span { len: span, end, after }) };
            }
            leapt += run.end - k;
            k = run.end;
        }
        Entry { k, leapt, span: None }
    }

    #[test]
    fn packets_find_each_rays_own_first_leaps() {
        // A 40x36x28 lattice in macrocells of 4, empty but for a few scattered macrocells.
        let lattice = Lattice::new([40, 36, 28]);
        let grid = MacroGrid::with_size([40, 36, 28], 4);
        let cells = grid.cells;
        let count = cells[0] * cells[1] * cells[2];
        let mut seed = 0x9E37_79B9u32;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        let empty: Vec<bool> = (0..count).map(|_| next() % 23 != 0).collect();
        let es = EmptySpace::from_empty(grid, &empty);
        assert!(fits_packet(&es));
        let unit = |r: u32| (r % 2001) as f32 / 1000.0 - 1.0;
        let mut checked = [0usize; 4];
        for _ in 0..400 {
            let rays: [Option<RaySegment>; PACKET] = std::array::from_fn(|_| {
                if next() % 7 == 0 {
                    return None;
                }
                let start =
                    glam::Vec3::new(unit(next()) * 50.0 + 20.0, unit(next()) * 45.0 + 18.0, unit(next()) * 35.0 + 14.0);
                // Directions of every octant, some along an axis or a plane.
                let mut d = glam::Vec3::new(unit(next()), unit(next()), unit(next()));
                for a in 0..3 {
                    if next() % 6 == 0 {
                        d[a] = if next() % 2 == 0 { 0.0 } else { -0.0 };
                    }
                }
                let d = if d.length() < 1e-3 { glam::Vec3::X } else { d.normalize() * 0.5 };
                Some(RaySegment { start, delta: d, samples: next() % 200 })
            });
            let span = [1, 16, 32][next() as usize % 3];
            let got = first_leaps(&es, &lattice, &rays, span);
            for (ray, got) in rays.iter().zip(got) {
                match ray {
                    None => assert_eq!(got, Entry::default()),
                    Some(ray) => {
                        let want = walked(&es, &lattice, ray, span);
                        assert_eq!(got, want, "{ray:?}");
                        match want.span {
                            None => checked[0] += 1,
                            Some(Span { after: None, .. }) => checked[1] += 1,
                            Some(Span { after: Some(_), .. }) => checked[2] += 1,
                        }
                        checked[3] += usize::from(want.leapt > 0 && want.span.is_some());
                    }
                }
            }
        }
        // Rays that leapt to their end, whose first span reaches its end or its length, whose
        // span stops at an empty run, and that leapt before their span all occur.
        assert!(checked.iter().all(|&c| c > 20), "{checked:?}");
    }
}
