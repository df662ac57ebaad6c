//! Scenarios: where the pillows start and where their goals are, and the clutter around them.
//!
//! `Placement::PaperProtocol` follows the paper's Sec. 4.3: starts uniform over R_A by area,
//! goals in R_P, every footprint on the bed, no two pillows overlapping at the start or at the
//! goals. Sampling is seeded, so the same scenario always gives the same layout. An invalid
//! scenario is an error naming the field. No I/O.

use crate::world::World;
use niryo_one::regions::{BedGeometry, RegionParams, Regions, compute_regions};
use pillow_protocol::geometry::BedPose;
use pillow_protocol::sim::{PillowKind, Placement, Scenario};
use pillow_protocol::site::{Bed, Site};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::f64::consts::FRAC_PI_2;

/// Gap kept between pillow footprints, and between a footprint and the bed's edge.
const OVERLAP_MARGIN_M: f64 = 0.01;
const EDGE_MARGIN_M: f64 = 0.005;
const MAX_TRIES: usize = 20_000;
/// Whole layouts drawn before a paper-protocol scenario is refused.
const LAYOUT_ATTEMPTS: usize = 20;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("scenario field `{field}`: {reason}")]
pub struct ScenarioError {
    pub field: String,
    pub reason: String,
}

fn err(field: &str, reason: impl Into<String>) -> ScenarioError {
    ScenarioError {
        field: field.to_owned(),
        reason: reason.into(),
    }
}

/// A concrete layout: one start and one kind per pillow, at least as many goals.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub starts: Vec<BedPose>,
    pub goals: Vec<BedPose>,
    pub kinds: Vec<PillowKind>,
}

/// The regions for a pillow height on this site (the same computation the edge announces).
pub fn regions_for(site: &Site, pillow_height_m: f64) -> Result<Regions, ScenarioError> {
    let params = RegionParams {
        pillow_height_m,
        ..RegionParams::paper_default()
    };
    compute_regions(&BedGeometry::from(&site.bed), &params)
        .map_err(|e| err("kinds.size.height_m", e.to_string()))
}

/// [`regions_for`] through `cache`, keyed by the height's bits: each height is computed once
/// (a fraction of a second per height at 1 cm). The `regions_by_height` argument of [`plan`].
pub fn regions_cached<'a>(
    site: &'a Site,
    cache: &'a mut HashMap<u64, Regions>,
) -> impl FnMut(f64) -> Result<Regions, ScenarioError> + 'a {
    move |h| {
        if let Some(r) = cache.get(&h.to_bits()) {
            return Ok(r.clone());
        }
        let r = regions_for(site, h)?;
        cache.insert(h.to_bits(), r.clone());
        Ok(r)
    }
}

/// Corners of a pillow footprint.
fn footprint(pose: &BedPose, kind: &PillowKind) -> [[f64; 2]; 4] {
    let (s, c) = pose.theta_rad.sin_cos();
    let (hl, hw) = (kind.size.length_m / 2.0, kind.size.width_m / 2.0);
    [(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)]
        .map(|(a, b)| [pose.x_m + c * a - s * b, pose.y_m + s * a + c * b])
}

fn on_bed(pose: &BedPose, kind: &PillowKind, bed: &Bed) -> bool {
    footprint(pose, kind)
        .iter()
        .all(|[x, y]| bed.contains(*x, *y, EDGE_MARGIN_M))
}

/// Separating-axis test of two pillow footprints grown by half the margin each.
fn overlap(a: &BedPose, ka: &PillowKind, b: &BedPose, kb: &PillowKind) -> bool {
    let grow = |k: &PillowKind| PillowKind {
        size: pillow_protocol::geometry::PillowSize {
            length_m: k.size.length_m + OVERLAP_MARGIN_M,
            width_m: k.size.width_m + OVERLAP_MARGIN_M,
            height_m: k.size.height_m,
        },
        ..k.clone()
    };
    let (pa, pb) = (footprint(a, &grow(ka)), footprint(b, &grow(kb)));
    let axes = [
        a.theta_rad,
        a.theta_rad + FRAC_PI_2,
        b.theta_rad,
        b.theta_rad + FRAC_PI_2,
    ];
    for t in axes {
        let (s, c) = t.sin_cos();
        let proj = |p: &[[f64; 2]; 4]| {
            let v: Vec<f64> = p.iter().map(|[x, y]| x * c + y * s).collect();
            (
                v.iter().copied().fold(f64::MAX, f64::min),
                v.iter().copied().fold(f64::MIN, f64::max),
            )
        };
        let ((a0, a1), (b0, b1)) = (proj(&pa), proj(&pb));
        if a1 < b0 || b1 < a0 {
            return false;
        }
    }
    true
}

fn validate_kind(k: &PillowKind, i: usize) -> Result<(), ScenarioError> {
    let s = &k.size;
    let ok = |v: f64, lo: f64, hi: f64| v.is_finite() && (lo..=hi).contains(&v);
    if !ok(s.length_m, 0.05, 0.5) || !ok(s.width_m, 0.03, 0.4) || s.width_m > s.length_m {
        return Err(err(
            &format!("kinds[{i}].size"),
            "length 0.05..0.5 m, width 0.03..0.4 m, width ≤ length",
        ));
    }
    if !ok(s.height_m, 0.02, 0.15) {
        return Err(err(&format!("kinds[{i}].size.height_m"), "must be 0.02..0.15 m"));
    }
    Ok(())
}

/// Draws a pose uniform (by area) over the cells of `region` and uniform in angle, whose
/// footprint lies on the bed and clears `taken`.
/// Goals are drawn this far inside R_P (along x and y), so that a host checking them against the
/// edge controller's coarser R_P (2 cm cells) accepts them.
pub const GOAL_MARGIN_M: f64 = 0.02;

fn sample(
    rng: &mut ChaCha8Rng,
    region: &niryo_one::regions::RegionGrid,
    bed: &Bed,
    kind: &PillowKind,
    taken: &[(BedPose, PillowKind)],
    margin_m: f64,
) -> Option<BedPose> {
    let corners = BedGeometry::from(bed).corners_in_robot();
    let (xs, ys): (Vec<f64>, Vec<f64>) = corners.iter().map(|c| (c[0], c[1])).unzip();
    let (x0, x1) = (
        xs.iter().copied().fold(f64::MAX, f64::min),
        xs.iter().copied().fold(f64::MIN, f64::max),
    );
    let (y0, y1) = (
        ys.iter().copied().fold(f64::MAX, f64::min),
        ys.iter().copied().fold(f64::MIN, f64::max),
    );
    for _ in 0..MAX_TRIES {
        let pose = BedPose::new(
            rng.gen_range(x0..x1),
            rng.gen_range(y0..y1),
            rng.gen_range(-FRAC_PI_2..FRAC_PI_2),
        );
        let inside = [
            (0.0, 0.0),
            (margin_m, 0.0),
            (-margin_m, 0.0),
            (0.0, margin_m),
            (0.0, -margin_m),
        ]
        .iter()
        .all(|(dx, dy)| region.contains(pose.x_m + dx, pose.y_m + dy));
        if inside && on_bed(&pose, kind, bed) && taken.iter().all(|(p, k)| !overlap(&pose, kind, p, k)) {
            return Some(pose);
        }
    }
    None
}

/// Turns a scenario into a concrete layout, or names the field that makes it impossible.
pub fn plan(
    scenario: &Scenario,
    site: &Site,
    regions_by_height: &mut dyn FnMut(f64) -> Result<Regions, ScenarioError>,
) -> Result<Layout, ScenarioError> {
    let n = scenario.pillows as usize;
    if !(1..=4).contains(&n) {
        return Err(err("pillows", format!("{n} pillows; 1 to 4 are supported")));
    }
    if scenario.clutter > 3 {
        return Err(err(
            "clutter",
            format!("level {}; 0 (none) to 3 (heavy)", scenario.clutter),
        ));
    }
    for (i, k) in scenario.kinds.iter().enumerate() {
        validate_kind(k, i)?;
    }
    let defaults = [PillowKind::paper_orange(), PillowKind::paper_green()];
    let pool: &[PillowKind] = if scenario.kinds.is_empty() {
        &defaults
    } else {
        &scenario.kinds
    };
    let kinds: Vec<PillowKind> = (0..n).map(|i| pool[i % pool.len()].clone()).collect();
    let bed = &site.bed;
    match &scenario.placement {
        Placement::Explicit { starts, goals } => {
            if starts.len() != n {
                return Err(err(
                    "placement.starts",
                    format!("{} starts for {n} pillows", starts.len()),
                ));
            }
            if goals.len() < n {
                return Err(err(
                    "placement.goals",
                    format!("{} goals for {n} pillows: need at least one each", goals.len()),
                ));
            }
            for (field, poses) in [("placement.starts", starts), ("placement.goals", goals)] {
                for (i, p) in poses.iter().enumerate() {
                    let kind = &kinds[i.min(n - 1)];
                    if !p.is_finite() || !on_bed(p, kind, bed) {
                        return Err(err(
                            &format!("{field}[{i}]"),
                            "the pillow's footprint is not on the bed",
                        ));
                    }
                    for (j, q) in poses.iter().enumerate().take(i) {
                        if overlap(p, kind, q, &kinds[j.min(n - 1)]) {
                            return Err(err(&format!("{field}[{i}]"), format!("overlaps {field}[{j}]")));
                        }
                    }
                }
            }
            Ok(Layout {
                starts: starts
                    .iter()
                    .map(|p| BedPose::new(p.x_m, p.y_m, p.theta_rad))
                    .collect(),
                goals: goals
                    .iter()
                    .map(|p| BedPose::new(p.x_m, p.y_m, p.theta_rad))
                    .collect(),
                kinds,
            })
        }
        Placement::PaperProtocol => {
            // Drawn one pillow at a time, the first pillows' goals can leave no room for the
            // last ones (4 pillows in R_P): then the whole layout is drawn again, continuing
            // the same random stream, so a layout that fits at once is unchanged.
            let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
            // the regions per pillow height, computed once
            let mut by_height: Vec<(f64, Regions)> = Vec::new();
            let mut per_kind: Vec<usize> = Vec::with_capacity(kinds.len());
            for kind in &kinds {
                let h = kind.size.height_m;
                let k = match by_height.iter().position(|(x, _)| *x == h) {
                    Some(k) => k,
                    None => {
                        by_height.push((h, regions_by_height(h)?));
                        by_height.len() - 1
                    }
                };
                per_kind.push(k);
            }
            let regions: Vec<&Regions> = per_kind.iter().map(|&k| &by_height[k].1).collect();
            let mut last = None;
            for _ in 0..LAYOUT_ATTEMPTS {
                match paper_layout(&mut rng, &kinds, bed, &regions) {
                    Ok(layout) => return Ok(layout),
                    Err(e) => last = Some(e),
                }
            }
            Err(last.unwrap_or_else(|| err("pillows", "no layout")))
        }
    }
}

/// One try at the paper protocol's layout: each pillow's start uniform over R_A, its goal over
/// R_P (`GOAL_MARGIN_M` inside), none overlapping.
fn paper_layout(
    rng: &mut ChaCha8Rng,
    kinds: &[PillowKind],
    bed: &Bed,
    regions: &[&Regions],
) -> Result<Layout, ScenarioError> {
    let mut starts: Vec<(BedPose, PillowKind)> = Vec::new();
    let mut goals: Vec<(BedPose, PillowKind)> = Vec::new();
    for (i, (kind, regions)) in kinds.iter().zip(regions).enumerate() {
        let s = sample(rng, &regions.accessible, bed, kind, &starts, 0.0).ok_or_else(|| {
            err(
                "pillows",
                format!("no room for start {i} in R_A after {MAX_TRIES} draws"),
            )
        })?;
        starts.push((s, kind.clone()));
        let g = sample(rng, &regions.placeable, bed, kind, &goals, GOAL_MARGIN_M).ok_or_else(|| {
            err(
                "pillows",
                format!("no room for goal {i} in R_P after {MAX_TRIES} draws"),
            )
        })?;
        goals.push((g, kind.clone()));
    }
    Ok(Layout {
        starts: starts.into_iter().map(|(p, _)| p).collect(),
        goals: goals.into_iter().map(|(p, _)| p).collect(),
        kinds: kinds.to_vec(),
    })
}

/// Builds the world for a layout: pillows at their starts, then the clutter of `level` drawn
/// from `seed`, settled until at rest.
pub fn build_world(
    site: &Site,
    params: crate::params::PhysicsParams,
    layout: &Layout,
    level: u8,
    seed: u64,
) -> World {
    let mut world = World::new(site, params);
    world.set_appearance_seed(seed);
    for (i, (pose, kind)) in layout.starts.iter().zip(&layout.kinds).enumerate() {
        world.add_pillow(i as u32, kind, *pose);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xC1u64.rotate_left(56));
    let (folds, toys) = match level {
        0 => (0, 0),
        1 => (1, 2),
        2 => (2, 4),
        _ => (3, 6),
    };
    let bed = &site.bed;
    let blanket = [[30u8, 40, 110], [225, 225, 230]];
    for f in 0..folds {
        // a fold lies across the edge of a pillow, partly covering it
        let Some((p, k)) = layout
            .starts
            .get(f % layout.starts.len().max(1))
            .zip(layout.kinds.get(f % layout.kinds.len().max(1)))
        else {
            break;
        };
        let side = if rng.r#gen::<bool>() { 1.0 } else { -1.0 };
        let (s, c) = p.theta_rad.sin_cos();
        let reach = k.size.width_m / 2.0 - 0.02;
        let (x, y) = (p.x_m - s * reach * side, p.y_m + c * reach * side);
        let yaw = p.theta_rad + side * FRAC_PI_2 + rng.gen_range(-0.4..0.4);
        world.add_fold(
            x,
            y,
            yaw,
            rng.gen_range(0.12..0.2),
            rng.gen_range(0.05..0.08),
            blanket[f % 2],
        );
    }
    let pillow_colour = layout.kinds.first().map_or([235, 120, 30], |k| k.color_rgb);
    let taken: Vec<(BedPose, PillowKind)> = layout
        .starts
        .iter()
        .cloned()
        .zip(layout.kinds.iter().cloned())
        .collect();
    for t in 0..toys {
        let half: [f64; 3] = [
            rng.gen_range(0.01..0.03),
            rng.gen_range(0.008..0.02),
            rng.gen_range(0.008..0.02),
        ];
        let colour = if t == 0 {
            pillow_colour
        } else {
            [
                rng.gen_range(0..=255),
                rng.gen_range(0..=255),
                rng.gen_range(0..=255),
            ]
        };
        let toy = PillowKind {
            name: "toy".into(),
            size: pillow_protocol::geometry::PillowSize {
                length_m: 2.0 * half[0].max(half[1]),
                width_m: 2.0 * half[0].min(half[1]),
                height_m: 2.0 * half[2],
            },
            color_rgb: colour,
        };
        for _ in 0..200 {
            let w = bed.width_m / 2.0 - 0.03;
            let l = bed.length_m / 2.0 - 0.03;
            let (bx, by) = (rng.gen_range(-w..w), rng.gen_range(-l..l));
            let (s, c) = bed.yaw_rad.sin_cos();
            let pose = BedPose::new(
                bed.centre_x_m + c * bx - s * by,
                bed.centre_y_m + s * bx + c * by,
                rng.gen_range(-1.5..1.5),
            );
            if taken.iter().all(|(p, k)| !overlap(&pose, &toy, p, k)) {
                world.add_toy(pose.x_m, pose.y_m, pose.theta_rad, half, colour);
                break;
            }
        }
    }
    world.settle(3.0);
    world
}

#[cfg(test)]
mod tests {
    use super::*;
    use pillow_protocol::sim::Scenario;

    fn regions(site: &Site) -> impl FnMut(f64) -> Result<Regions, ScenarioError> + '_ {
        move |h| regions_for(site, h)
    }

    #[test]
    fn paper_protocol_is_seeded_and_respects_regions() {
        let site = Site::paper_default();
        let scenario = Scenario::paper_protocol(7, 2, 0);
        let a = plan(&scenario, &site, &mut regions(&site)).unwrap();
        let b = plan(&scenario, &site, &mut regions(&site)).unwrap();
        assert_eq!(a, b);
        let r = regions_for(&site, 0.065).unwrap();
        for (s, g) in a.starts.iter().zip(&a.goals) {
            assert!(r.accessible.contains(s.x_m, s.y_m));
            assert!(r.placeable.contains(g.x_m, g.y_m));
            for (dx, dy) in [
                (GOAL_MARGIN_M, 0.0),
                (-GOAL_MARGIN_M, 0.0),
                (0.0, GOAL_MARGIN_M),
                (0.0, -GOAL_MARGIN_M),
            ] {
                assert!(
                    r.placeable.contains(g.x_m + dx, g.y_m + dy),
                    "goal {g:?} within the margin"
                );
            }
        }
        assert!(!overlap(&a.starts[0], &a.kinds[0], &a.starts[1], &a.kinds[1]));
        assert!(!overlap(&a.goals[0], &a.kinds[0], &a.goals[1], &a.kinds[1]));
    }

    #[test]
    fn four_pillows_always_find_room() {
        // drawn one pillow at a time, seed 0's first three goals left no room for the fourth
        let site = Site::paper_default();
        let r = regions_for(&site, 0.065).unwrap();
        for seed in 0..4 {
            let scenario = Scenario::paper_protocol(seed, 4, 3);
            let l =
                plan(&scenario, &site, &mut regions(&site)).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            assert_eq!((l.starts.len(), l.goals.len()), (4, 4));
            for (i, g) in l.goals.iter().enumerate() {
                assert!(r.placeable.contains(g.x_m, g.y_m));
                for h in &l.goals[..i] {
                    assert!(!overlap(g, &l.kinds[0], h, &l.kinds[0]), "seed {seed}");
                }
            }
        }
    }

    #[test]
    fn invalid_scenarios_name_the_field() {
        let site = Site::paper_default();
        let mut s = Scenario {
            seed: 1,
            pillows: 5,
            kinds: vec![],
            clutter: 0,
            placement: Placement::PaperProtocol,
        };
        assert_eq!(plan(&s, &site, &mut regions(&site)).unwrap_err().field, "pillows");
        s.pillows = 1;
        s.clutter = 9;
        assert_eq!(plan(&s, &site, &mut regions(&site)).unwrap_err().field, "clutter");
        s.clutter = 0;
        s.placement = Placement::Explicit {
            starts: vec![BedPose::new(2.0, 0.0, 0.0)],
            goals: vec![BedPose::new(0.3, 0.0, 0.0)],
        };
        assert_eq!(
            plan(&s, &site, &mut regions(&site)).unwrap_err().field,
            "placement.starts[0]"
        );
    }

    #[test]
    fn overlap_test_is_right() {
        let k = PillowKind::paper_orange();
        let a = BedPose::new(0.3, 0.0, 0.0);
        assert!(overlap(&a, &k, &BedPose::new(0.3, 0.1, 0.0), &k));
        assert!(!overlap(&a, &k, &BedPose::new(0.3, 0.15, 0.0), &k));
        assert!(overlap(&a, &k, &BedPose::new(0.3, 0.15, FRAC_PI_2), &k));
    }
}
