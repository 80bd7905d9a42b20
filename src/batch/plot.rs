//! SVG plots of a batch (plotters' SVG back end, no fonts or C libraries): each metric over time
//! per planner, and a map of the field with the swarm at the end of episode 0.

use super::RunResult;
use crate::io::plot::line_chart_svg;
use crate::model::connectivity::{links, reach};
use crate::model::field::Vec2;
use crate::model::World;
use plotters::prelude::*;

/// The metrics plotted over time, one SVG each per scenario.
pub const TIME_METRICS: [&str; 7] = [
    "reward",
    "coverage_interest",
    "coverage_area",
    "connected_fraction",
    "lloyd_cost",
    "energy_j",
    "collisions",
];

/// Mean over episodes of `metric` at each period, for one planner's runs.
pub fn mean_series(runs: &[&RunResult], planner: &str, metric: &str) -> Vec<(f64, f64)> {
    let mine: Vec<&&RunResult> = runs.iter().filter(|r| r.planner == planner).collect();
    let len = mine.iter().map(|r| r.steps.len()).min().unwrap_or(0);
    (0..len)
        .map(|t| {
            let sum: f64 = mine
                .iter()
                .map(|r| r.steps[t].values.get(metric).unwrap_or(0.0))
                .sum();
            (mine[0].steps[t].period as f64, sum / mine.len() as f64)
        })
        .collect()
}

/// `metric` over the periods, one line per planner (mean over episodes).
pub fn metric_over_time_svg(
    scenario: &str,
    metric: &str,
    planners: &[String],
    runs: &[&RunResult],
) -> String {
    let series: Vec<(String, Vec<(f64, f64)>)> = planners
        .iter()
        .map(|p| (p.clone(), mean_series(runs, p, metric)))
        .collect();
    line_chart_svg(
        &format!("{scenario}: {metric} (mean over episodes)"),
        "period",
        metric,
        &series,
    )
}

fn circle_points(c: Vec2, r: f64, area_w: f64, area_h: f64) -> Vec<(f64, f64)> {
    (0..=48)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 48.0;
            (
                (c.x + r * a.cos()).clamp(0.0, area_w),
                (c.y + r * a.sin()).clamp(0.0, area_h),
            )
        })
        .collect()
}

/// Colour of a field value in [0, 1]: white through orange to dark red.
fn heat(v: f64) -> RGBColor {
    let v = v.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64, t: f64| (a + (b - a) * t).round() as u8;
    if v < 0.5 {
        let t = v / 0.5;
        RGBColor(255, lerp(255.0, 170.0, t), lerp(255.0, 60.0, t))
    } else {
        let t = (v - 0.5) / 0.5;
        RGBColor(
            lerp(255.0, 150.0, t),
            lerp(170.0, 20.0, t),
            lerp(60.0, 20.0, t),
        )
    }
}

/// A map of the field (heat map of the metrics grid, coarsened to at most 60 x 60 blocks) with
/// the no-fly zones, the UAVs' trajectories over episode 0, and at its end the radio links
/// (d <= r_c), the sensing discs (r_s), and the UAVs: connected in blue, disconnected in red,
/// the sink as a black square.
pub fn map_svg(world: &World, planner: &str, run: &RunResult) -> String {
    let s = &world.scenario;
    let (w, h) = (s.area.width, s.area.height);
    let traj = run.trajectory.as_deref().unwrap_or(&[]);
    let last: Vec<Vec2> = traj
        .last()
        .map(|ps| ps.iter().map(|p| Vec2::new(p[0], p[1])).collect())
        .unwrap_or_default();
    let px_w = 800u32;
    let px_h = ((px_w as f64 - 110.0) * h / w + 110.0).clamp(300.0, 1400.0) as u32;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (px_w, px_h)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "{}: {planner}, episode {} after {} periods",
                    s.name,
                    run.episode,
                    traj.len().saturating_sub(1)
                ),
                ("sans-serif", 18),
            )
            .margin(15)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0f64..w, 0f64..h);
        if let Ok(mut chart) = chart {
            let _ = chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("x (m)")
                .y_desc("y (m)")
                .draw();

            // Heat map: blocks of grid cells, each the mean of its cells.
            let grid = &world.grid;
            let (nx, ny) = grid.dims();
            let (cw, ch) = grid.cell_size();
            let bx = nx.div_ceil(60).max(1);
            let by = ny.div_ceil(60).max(1);
            let dens = grid.density();
            let max = dens.iter().cloned().fold(0.0, f64::max).max(1e-300);
            let mut rects = Vec::new();
            for y0 in (0..ny).step_by(by) {
                for x0 in (0..nx).step_by(bx) {
                    let (x1, y1) = ((x0 + bx).min(nx), (y0 + by).min(ny));
                    let mut sum = 0.0;
                    for iy in y0..y1 {
                        for ix in x0..x1 {
                            sum += dens[iy * nx + ix];
                        }
                    }
                    let v = sum / ((x1 - x0) * (y1 - y0)) as f64 / max;
                    rects.push(Rectangle::new(
                        [
                            (x0 as f64 * cw, y0 as f64 * ch),
                            (x1 as f64 * cw, y1 as f64 * ch),
                        ],
                        heat(v).filled(),
                    ));
                }
            }
            let _ = chart.draw_series(rects);

            // No-fly zones.
            for z in &s.no_fly_zones {
                let pts = circle_points(Vec2::new(z.x, z.y), z.radius, w, h);
                let _ = chart.draw_series(std::iter::once(Polygon::new(
                    pts.clone(),
                    RGBColor(60, 60, 60).mix(0.45).filled(),
                )));
                let _ = chart.draw_series(std::iter::once(PathElement::new(
                    pts,
                    BLACK.stroke_width(2),
                )));
            }

            // Trajectories.
            let n = traj.first().map(|p| p.len()).unwrap_or(0);
            for i in 0..n {
                let path: Vec<(f64, f64)> = traj.iter().map(|ps| (ps[i][0], ps[i][1])).collect();
                let _ = chart.draw_series(std::iter::once(PathElement::new(
                    path,
                    RGBColor(90, 90, 90).mix(0.6).stroke_width(1),
                )));
            }

            if !last.is_empty() {
                let reached = reach(&last, s.r_c, s.sink);
                // Sensing discs.
                for p in &last {
                    let pts = circle_points(*p, s.r_s, w, h);
                    let _ = chart.draw_series(std::iter::once(Polygon::new(
                        pts.clone(),
                        RGBColor(30, 120, 220).mix(0.12).filled(),
                    )));
                    let _ = chart.draw_series(std::iter::once(PathElement::new(
                        pts,
                        RGBColor(30, 120, 220).mix(0.5).stroke_width(1),
                    )));
                }
                // Radio links.
                for (a, b) in links(&last, s.r_c) {
                    let _ = chart.draw_series(std::iter::once(PathElement::new(
                        vec![(last[a].x, last[a].y), (last[b].x, last[b].y)],
                        RGBColor(20, 140, 60).stroke_width(2),
                    )));
                }
                // UAVs.
                for (i, p) in last.iter().enumerate() {
                    if i == s.sink {
                        let _ = chart.draw_series(std::iter::once(Rectangle::new(
                            [
                                (p.x - 0.01 * w, p.y - 0.01 * h),
                                (p.x + 0.01 * w, p.y + 0.01 * h),
                            ],
                            BLACK.filled(),
                        )));
                    } else {
                        let c = if reached[i].connected {
                            RGBColor(20, 60, 200)
                        } else {
                            RGBColor(230, 0, 0)
                        };
                        let _ = chart.draw_series(std::iter::once(Circle::new(
                            (p.x, p.y),
                            5,
                            c.filled(),
                        )));
                    }
                }
                // Legend entries (empty series carrying a label), each drawn as it is on the map:
                // dots for UAVs, a square for the sink, lines for links and trajectories, a ring
                // for the sensing disc, a grey patch for no-fly zones.
                let blank = || std::iter::empty::<Circle<(f64, f64), u32>>();
                for (label, c) in [
                    ("connected UAV", RGBColor(20, 60, 200)),
                    ("disconnected UAV", RGBColor(230, 0, 0)),
                ] {
                    if let Ok(l) = chart.draw_series(blank()) {
                        l.label(label)
                            .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
                    }
                }
                if let Ok(l) = chart.draw_series(blank()) {
                    l.label("sink").legend(|(x, y)| {
                        Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], BLACK.filled())
                    });
                }
                for (label, style) in [
                    ("radio link (r_c)", RGBColor(20, 140, 60).stroke_width(2)),
                    ("trajectory", RGBColor(90, 90, 90).mix(0.6).stroke_width(1)),
                ] {
                    if let Ok(l) = chart.draw_series(blank()) {
                        l.label(label)
                            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
                    }
                }
                if let Ok(l) = chart.draw_series(blank()) {
                    l.label("sensing disc (r_s)").legend(|(x, y)| {
                        Circle::new(
                            (x + 10, y),
                            6,
                            RGBColor(30, 120, 220).mix(0.5).stroke_width(1),
                        )
                    });
                }
                if !s.no_fly_zones.is_empty() {
                    if let Ok(l) = chart.draw_series(blank()) {
                        l.label("no-fly zone").legend(|(x, y)| {
                            Rectangle::new(
                                [(x + 2, y - 6), (x + 18, y + 6)],
                                RGBColor(60, 60, 60).mix(0.45).filled(),
                            )
                        });
                    }
                }
                let _ = chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .border_style(BLACK)
                    .background_style(WHITE.mix(0.85))
                    .draw();
            }
        }
        let _ = root.present();
    }
    svg
}
