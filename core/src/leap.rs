//! The first leaps of a packet of rays at once: lanes across rays, where the sample kernels'
//! lanes run along one ray ([`crate::wide`]).
//!
//! A ray's macrocell walk is a chain: where a run ends decides where the next one starts, and
//! each run is about 70 instructions of dependent arithmetic and one load (locate the macrocell,
//! read its reach, compute the exit). Walked ray by ray, most of a run's time is that chain's
//! latency. Most runs are a ray's first ones, through the air before the first non-empty
//! macrocell (on the CT head's goal frame 407 k of 760 k run look-ups). [`first_leaps`] walks
//! them for [`PACKET`] adjacent rays together, one ray a lane, so the chains of the packet's rays
//! overlap; each ray then continues its own walk from where its lane stopped
//! ([`crate::pipeline`]'s `walk_ray`, from a [`Entry`]).
//!
//! Exact: each lane performs [`EmptySpace::run`]'s operations on its own ray, in the same order
//! (the lane arithmetic of [`crate::lanes`], whose `max` / `min` / truncation are glam's), so it
//! finds the same runs, the same first non-empty macrocell and the same leapt count as the ray's
//! own walk (asserted against it on random rays of every octant in the tests; the frames are
//! identical to the scalar loop's, which walks without packets).

// Lane loops index several arrays by the lane in one body; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

use crate::empty_space::{EmptySpace, MacrocellRun, Walk};
use crate::lanes::{F32s, Mask, any, mask};
use crate::ray::RaySegment;
use crate::sampling::Lattice;

/// Rays a packet holds: one row of a render tile.
pub const PACKET: usize = 8;

/// Where a ray's walk goes on from: sample `k`, after `leapt` samples leapt, and, when `k` is
/// still a sample of the ray, the (non-empty) run that starts there.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Entry {
    pub k: u32,
    pub leapt: u32,
    pub run: Option<MacrocellRun>,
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
/// macrocell (or its end), as `walk_ray` would find them one run at a time. A missing ray gets
/// the default entry. For an `es` that [`fits_packet`].
#[inline(always)]
#[must_use]
pub fn first_leaps(es: &EmptySpace, lattice: &Lattice, rays: &[Option<RaySegment>; PACKET]) -> [Entry; PACKET] {
    let lanes = Lanes::new(es, lattice, rays);
    let walk = Walk::new(es.grid, lattice.max, &RaySegment { start: glam::Vec3::ZERO, delta: glam::Vec3::ONE, samples: 0 });
    let (max, last) = (walk.max.to_array(), walk.last.to_array());
    let strides = [1, walk.strides[1] as u32, walk.strides[2] as u32];
    let Some(reach_last) = es.reach.len().checked_sub(1) else { return [Entry::default(); PACKET] };
    let mut k = [0u32; PACKET];
    let mut leapt = [0u32; PACKET];
    let mut first_end = [0u32; PACKET];
    let mut live: Mask<PACKET> = mask(|l| lanes.samples[l] > 0);
    while any(live) {
        let mut kf = [0.0; PACKET];
        for l in 0..PACKET {
            kf[l] = k[l] as f32;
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
        for l in 0..PACKET {
            let n = lanes.samples[l];
            let room = n.saturating_sub(k[l].saturating_add(1));
            let end = if steps.0[l] < room as f32 {
                k[l].saturating_add(1).saturating_add(steps.0[l] as u32).min(n)
            } else {
                n
            };
            let empty = reach[l] > 0;
            if live[l] != 0 {
                if empty {
                    leapt[l] += end - k[l];
                    k[l] = end;
                    live[l] = if k[l] < n { u32::MAX } else { 0 };
                } else {
                    first_end[l] = end;
                    live[l] = 0;
                }
            }
        }
    }
    let mut out = [Entry::default(); PACKET];
    for l in 0..PACKET {
        let run = (k[l] < lanes.samples[l]).then_some(MacrocellRun { empty: false, end: first_end[l] });
        out[l] = Entry { k: k[l], leapt: leapt[l], run };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::empty_space::MacroGrid;

    /// The walk of one ray up to its first non-empty run, run by run, as `walk_ray` does it.
    fn walked(es: &EmptySpace, lattice: &Lattice, ray: &RaySegment) -> Entry {
        let walk = es.walk(lattice, ray);
        let (mut k, mut leapt) = (0, 0);
        while k < ray.samples {
            let run = es.run(&walk, ray.start + ray.delta * k as f32, ray, k);
            if !run.empty {
                return Entry { k, leapt, run: Some(run) };
            }
            leapt += run.end - k;
            k = run.end;
        }
        Entry { k, leapt, run: None }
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
        let mut checked = [0usize; 3];
        for _ in 0..400 {
            let rays: [Option<RaySegment>; PACKET] = std::array::from_fn(|_| {
                if next() % 7 == 0 {
                    return None;
                }
                let start = glam::Vec3::new(
                    unit(next()) * 50.0 + 20.0,
                    unit(next()) * 45.0 + 18.0,
                    unit(next()) * 35.0 + 14.0,
                );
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
            let got = first_leaps(&es, &lattice, &rays);
            for (ray, got) in rays.iter().zip(got) {
                match ray {
                    None => assert_eq!(got, Entry::default()),
                    Some(ray) => {
                        let want = walked(&es, &lattice, ray);
                        assert_eq!(got, want, "{ray:?}");
                        checked[usize::from(want.leapt > 0) + usize::from(want.run.is_none())] += 1;
                    }
                }
            }
        }
        // Rays that leapt and stopped in a non-empty macrocell, that leapt out of the domain, and
        // that started in a non-empty one all occur.
        assert!(checked.iter().all(|&c| c > 20), "{checked:?}");
    }
}
