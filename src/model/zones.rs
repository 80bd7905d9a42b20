//! Keeping UAVs out of no-fly zones, whatever a planner commanded. Every plan passes through
//! [`keep_out`] before it is flown or answered, so no planner (learned or classical) can put a
//! UAV into a zone, and a UAV found inside one is steered out by the shortest way.
//!
//! A period's flight is the straight move `p + u t`, t in [0, 1], clamped to the area
//! ([`super::swarm::step`]); clamped, it is a polyline of at most three segments, and each is
//! checked against each zone exactly (closest point of the segment to the zone's centre), not only
//! at the end point.
//!
//! The repair, for a UAV outside every zone:
//! 1. a move whose path keeps the clearance from every zone passes unchanged (so does a hover);
//! 2. otherwise the move is projected onto the half-plane beyond the tangent of each zone it
//!    would cross, inflated by the scenario's `no_fly_clearance` (the convex planner's linearisation): a UAV heading
//!    straight in stops at the edge, one flying past slides along it. A path whose ends are both
//!    beyond a zone's tangent cannot enter it (a disc lies on one side of its tangent), so a
//!    few rounds over the zones settle it; the speed is then capped at v_max, which only shortens
//!    the path along the same segment;
//! 3. what still fails the exact check (zones that overlap, the area's edge) is slowed by halves
//!    along its heading, and finally hovers, which cannot enter a zone.
//!
//! A UAV inside a zone flies radially out of the zone it is deepest in, at the speed that reaches
//! the clearance in one period when v_max allows (a fixed sink cannot move and is only reported).

use crate::model::field::Vec2;
use crate::model::scenario::{Area, NoFlyZone};
use crate::model::swarm::Command;
use crate::model::World;

/// Rounds of projection onto the zones' tangents before the exact check.
const PROJECTION_ROUNDS: usize = 8;

/// Halvings of the speed before a UAV whose path still enters a zone hovers.
const HALVINGS: usize = 8;

/// A UAV that is inside a no-fly zone before the period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InsideZone {
    /// The UAV's index.
    pub uav: usize,
    /// The index of the zone it is deepest in (`no_fly_zones[k]`).
    pub zone: usize,
    /// How far inside the zone's edge it is (m).
    pub depth_m: f64,
    /// Whether it is still inside after the commanded move (a fixed sink, or a zone deeper than
    /// a period's flight).
    pub inside_after: bool,
}

/// What [`keep_out`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ZoneReport {
    /// UAVs inside a zone before the period, steered out (or, a fixed sink, only reported).
    pub inside: Vec<InsideZone>,
    /// UAVs outside every zone whose command was changed so their path stays outside.
    pub deflected: Vec<usize>,
}

impl ZoneReport {
    /// Whether any command was changed.
    pub fn changed(&self) -> bool {
        !self.deflected.is_empty() || self.inside.iter().any(|z| !z.inside_after)
    }
}

/// The points where a period's clamped path changes direction: start, the times a coordinate
/// reaches the area's edge, and end.
fn path_vertices(area: &Area, p: Vec2, u: Vec2) -> Vec<Vec2> {
    let mut ts = vec![0.0, 1.0];
    for (x, dx, hi) in [(p.x, u.x, area.width), (p.y, u.y, area.height)] {
        if dx != 0.0 {
            for edge in [0.0, hi] {
                let t = (edge - x) / dx;
                if t > 0.0 && t < 1.0 {
                    ts.push(t);
                }
            }
        }
    }
    ts.sort_by(f64::total_cmp);
    ts.iter()
        .map(|&t| {
            if t == 1.0 {
                area.clamp(p + u) // exactly the end point `swarm::step` computes
            } else {
                area.clamp(p + u * t)
            }
        })
        .collect()
}

/// The point of segment [a, b] closest to c.
fn closest_on_segment(a: Vec2, b: Vec2, c: Vec2) -> Vec2 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    if len2 <= 0.0 || !len2.is_finite() {
        return a;
    }
    let t = ((c - a).dot(&ab) / len2).clamp(0.0, 1.0);
    a + ab * t
}

/// Whether the period's path from p along u (clamped to the area) enters the zone's interior.
pub fn path_enters(area: &Area, p: Vec2, u: Vec2, zone: &NoFlyZone) -> bool {
    let c = Vec2::new(zone.x, zone.y);
    let v = path_vertices(area, p, u);
    v.iter().any(|q| zone.contains(*q))
        || v.windows(2)
            .any(|w| zone.contains(closest_on_segment(w[0], w[1], c)))
}

fn enters_any(area: &Area, p: Vec2, u: Vec2, zones: &[NoFlyZone]) -> bool {
    zones.iter().any(|z| path_enters(area, p, u, z))
}

/// The zone p is deepest in, with the depth (m), if any.
fn deepest(p: Vec2, zones: &[NoFlyZone]) -> Option<(usize, f64)> {
    zones
        .iter()
        .enumerate()
        .filter(|(_, z)| z.contains(p))
        .map(|(k, z)| (k, z.radius - (p - Vec2::new(z.x, z.y)).norm()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// The move out of `zone` for a UAV at p inside it: radially, to the clearance when a period's
/// flight at v_max reaches it. When the zone's centre is (numerically) at p, toward the area's
/// centre.
fn escape(world: &World, p: Vec2, zone: &NoFlyZone) -> Command {
    let s = &world.scenario;
    let c = Vec2::new(zone.x, zone.y);
    let d = p - c;
    let dist = d.norm();
    let out = if dist > 1e-9 {
        d / dist
    } else {
        let mid = Vec2::new(0.5 * s.area.width, 0.5 * s.area.height) - p;
        if mid.norm() > 1e-9 {
            mid / mid.norm()
        } else {
            Vec2::new(1.0, 0.0)
        }
    };
    Command::toward(
        out * (zone.radius + s.no_fly_clearance - dist),
        s.tau,
        s.v_max,
    )
}

/// A move for a UAV outside every zone whose path stays outside them all, as close to u as
/// the repair finds (module docs).
fn deflect(area: &Area, p: Vec2, u: Vec2, zones: &[NoFlyZone], reach: f64, clearance: f64) -> Vec2 {
    let mut v = u;
    for _ in 0..PROJECTION_ROUNDS {
        let mut moved = false;
        for z in zones {
            let c = Vec2::new(z.x, z.y);
            let d = p - c;
            let dist = d.norm();
            let need = z.radius + clearance;
            if dist > need + v.norm() || dist <= 1e-9 {
                continue; // out of reach this period (or degenerate: left to the halvings)
            }
            let n = d / dist;
            let lower = need - dist;
            let along = n.dot(&v);
            if along < lower {
                v += n * (lower - along);
                moved = true;
            }
        }
        if v.norm() > reach {
            v *= reach / v.norm();
        }
        if !moved {
            break;
        }
    }
    for _ in 0..HALVINGS {
        if !enters_any(area, p, v, zones) {
            return v;
        }
        v *= 0.5;
    }
    Vec2::zeros()
}

/// Commands whose flights stay out of every no-fly zone, and what was changed (module docs).
/// Commands must already be in range ([`crate::planner::sanitize`]); headings and speeds of
/// UAVs whose paths stay outside are returned bit for bit.
pub fn keep_out(
    world: &World,
    positions: &[Vec2],
    commands: &[Command],
    sink: usize,
) -> (Vec<Command>, ZoneReport) {
    let s = &world.scenario;
    let mut out = commands.to_vec();
    let mut report = ZoneReport::default();
    if s.no_fly_zones.is_empty() {
        return (out, report);
    }
    let zones = &s.no_fly_zones;
    let inflated: Vec<NoFlyZone> = zones
        .iter()
        .map(|z| NoFlyZone {
            radius: z.radius + s.no_fly_clearance,
            ..*z
        })
        .collect();
    let reach = s.v_max * s.tau;
    for (i, (&p, c)) in positions.iter().zip(commands).enumerate() {
        let fixed = i == sink && !s.sink_moves;
        let p = s.area.clamp(p);
        if let Some((zone, depth_m)) = deepest(p, zones) {
            if !fixed {
                out[i] = escape(world, p, &zones[zone]);
            }
            let u = out[i].direction() * (s.tau * out[i].speed);
            let end = if fixed { p } else { s.area.clamp(p + u) };
            report.inside.push(InsideZone {
                uav: i,
                zone,
                depth_m,
                inside_after: zones.iter().any(|z| z.contains(end)),
            });
            continue;
        }
        if fixed || c.speed == 0.0 {
            continue;
        }
        let u = c.direction() * (s.tau * c.speed);
        // Turned away when it would come within the clearance; only the zone itself is a hard
        // limit (below), so a path needs no repair that the clearance cannot absorb.
        if !enters_any(&s.area, p, u, &inflated) {
            continue;
        }
        let v = deflect(&s.area, p, u, zones, reach, s.no_fly_clearance);
        out[i] = if v.norm() > 0.0 {
            Command::toward(v, s.tau, s.v_max)
        } else {
            Command { speed: 0.0, ..*c }
        };
        report.deflected.push(i);
    }
    (out, report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::scenario::Scenario;
    use std::f64::consts::PI;

    fn world_with(zones: &[NoFlyZone]) -> World {
        let mut s = Scenario::from_json(crate::model::scenario::BUNDLED[0].1, "t").unwrap();
        s.no_fly_zones = zones.to_vec();
        World::new(s)
    }

    fn zone(x: f64, y: f64, radius: f64) -> NoFlyZone {
        NoFlyZone { x, y, radius }
    }

    /// Samples the clamped path densely: a second, brute-force check of `path_enters`.
    fn sampled_enters(area: &Area, p: Vec2, u: Vec2, z: &NoFlyZone) -> bool {
        (0..=10_000).any(|k| z.contains(area.clamp(p + u * (k as f64 / 10_000.0))))
    }

    #[test]
    fn a_path_that_crosses_a_zone_between_its_ends_is_caught() {
        let area = Area {
            width: 1000.0,
            height: 1000.0,
        };
        let z = zone(500.0, 500.0, 5.0);
        // Both ends 10 m from the centre, the middle of the path through it.
        let (p, u) = (Vec2::new(490.0, 500.0), Vec2::new(20.0, 0.0));
        assert!(!z.contains(p) && !z.contains(p + u));
        assert!(path_enters(&area, p, u, &z));
        // Passing 6 m from the centre misses a 5 m zone.
        assert!(!path_enters(&area, Vec2::new(490.0, 506.0), u, &z));
    }

    #[test]
    fn the_exact_check_agrees_with_dense_sampling_along_clamped_paths() {
        let area = Area {
            width: 100.0,
            height: 80.0,
        };
        let zones = [
            zone(95.0, 40.0, 6.0),
            zone(30.0, 2.0, 4.0),
            zone(50.0, 40.0, 10.0),
        ];
        let mut disagree = 0;
        let mut entered = 0;
        for a in 0..36 {
            for (px, py) in [(90.0, 30.0), (40.0, 8.0), (70.0, 60.0), (20.0, 20.0)] {
                let h = a as f64 * PI / 18.0;
                let u = Vec2::new(h.cos(), h.sin()) * 30.0;
                let p = Vec2::new(px, py);
                for z in &zones {
                    let exact = path_enters(&area, p, u, z);
                    entered += exact as usize;
                    // Sampling can only miss an entry, never invent one.
                    if exact != sampled_enters(&area, p, u, z) {
                        disagree += 1;
                    }
                }
            }
        }
        assert!(entered > 10, "the cases should cross zones ({entered})");
        assert_eq!(disagree, 0);
    }

    #[test]
    fn a_uav_heading_straight_in_stops_at_the_clearance_and_one_passing_slides_by() {
        let w = world_with(&[zone(500.0, 500.0, 30.0)]);
        let v_max = w.scenario.v_max;
        let tau = w.scenario.tau;
        // 40 m from the centre, 10 m from the edge, flying at it at v_max (20 m a period).
        let p = Vec2::new(460.0, 500.0);
        let c = Command {
            speed: v_max,
            heading: 0.0,
        };
        let (out, report) = keep_out(&w, &[Vec2::new(100.0, 100.0), p], &[Command::HOVER, c], 0);
        assert_eq!(report.deflected, vec![1]);
        let end = p + out[1].direction() * (out[1].speed * tau);
        // It stops at the clearance (1 m) outside the edge: 9 m of flight.
        assert!((end.x - 469.0).abs() < 1e-9, "{end:?}");
        assert!((out[1].speed * tau - 9.0).abs() < 1e-9);
        // Passing obliquely: the move keeps its component along the edge.
        let c = Command {
            speed: v_max,
            heading: -PI / 4.0 + 2.0 * PI,
        };
        let q = Vec2::new(480.0, 540.0); // 44.7 m from the centre, heading toward it at 45 degrees
        let (out, _) = keep_out(&w, &[Vec2::new(100.0, 100.0), q], &[Command::HOVER, c], 0);
        let end = q + out[1].direction() * (out[1].speed * tau);
        assert!(!path_enters(
            &w.scenario.area,
            q,
            end - q,
            &w.scenario.no_fly_zones[0]
        ));
        assert!(end.x > q.x + 5.0, "it slid past, not stopped: {end:?}");
    }

    #[test]
    fn a_uav_inside_is_steered_out_radially_and_a_fixed_sink_is_only_reported() {
        let w = world_with(&[zone(500.0, 500.0, 30.0)]);
        let tau = w.scenario.tau;
        let p = Vec2::new(505.0, 500.0); // 25 m inside the edge, east of the centre
        let (out, report) = keep_out(&w, &[p, p], &[Command::HOVER; 2], 0);
        assert_eq!(report.inside.len(), 2);
        assert!(report.inside[0].inside_after, "the fixed sink cannot leave");
        let r = report.inside[1];
        assert_eq!((r.uav, r.zone), (1, 0));
        assert!((r.depth_m - 25.0).abs() < 1e-9);
        // East, at the speed that reaches the clearance: 26 m, or v_max tau when less.
        assert!(out[1].heading.abs() < 1e-12 || (out[1].heading - 2.0 * PI).abs() < 1e-12);
        let flight = out[1].speed * tau;
        assert!((flight - 26.0_f64.min(w.scenario.v_max * tau)).abs() < 1e-9);
        assert_eq!(r.inside_after, flight < 25.0);
    }

    #[test]
    fn random_commands_never_end_a_period_inside_or_cross_a_zone() {
        use rand::{Rng, SeedableRng};
        let zones = [
            zone(300.0, 300.0, 40.0),
            zone(360.0, 300.0, 35.0), // overlapping the first
            zone(990.0, 500.0, 30.0), // across the area's edge
            zone(600.0, 700.0, 15.0),
        ];
        let w = world_with(&zones);
        let s = &w.scenario;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut deflected = 0;
        for _ in 0..400 {
            let mut positions = Vec::new();
            let mut commands = Vec::new();
            while positions.len() < 30 {
                // Near a zone, where the repair has work to do.
                let z = zones[rng.random_range(0..zones.len())];
                let (a, r) = (
                    rng.random_range(0.0..2.0 * PI),
                    z.radius + rng.random_range(0.0..40.0),
                );
                let p = s
                    .area
                    .clamp(Vec2::new(z.x + r * a.cos(), z.y + r * a.sin()));
                if zones.iter().any(|z| z.contains(p)) {
                    continue;
                }
                positions.push(p);
                commands.push(Command {
                    speed: rng.random_range(0.0..=s.v_max),
                    heading: rng.random_range(0.0..2.0 * PI),
                });
            }
            let (out, report) = keep_out(&w, &positions, &commands, 0);
            assert!(report.inside.is_empty());
            deflected += report.deflected.len();
            for (i, (p, c)) in positions.iter().zip(&out).enumerate() {
                assert!(c.speed <= s.v_max && c.speed >= 0.0);
                let u = c.direction() * (c.speed * s.tau);
                if i == 0 {
                    continue; // the fixed sink hovers whatever it is told
                }
                for z in &zones {
                    assert!(
                        !sampled_enters(&s.area, *p, u, z),
                        "UAV {i} at {p:?} enters"
                    );
                }
                if !report.deflected.contains(&i) {
                    assert_eq!(*c, commands[i], "an unaffected command changed");
                }
            }
        }
        assert!(
            deflected > 500,
            "the test should exercise the repair ({deflected})"
        );
    }
}
