//! Charts every shell draws (plotters' SVG back end, no fonts or C libraries): the line colours
//! and a line chart with a legend, used by the batch plots and the training reward curves.

use plotters::prelude::*;

/// Line colours of planners, in batch order (repeating).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// A line chart, one line per named series, coloured from [`PALETTE`] in order, with a legend.
/// Shared by the batch plots and the training reward curves.
pub fn line_chart_svg(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> String {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut t_max: f64 = 1.0;
    for (_, s) in series {
        for (t, v) in s {
            lo = lo.min(*v);
            hi = hi.max(*v);
            t_max = t_max.max(*t);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.1 * hi.abs().max(1e-3)
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 500)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(90)
            .build_cartesian_2d(1f64..t_max.max(2.0), (lo - pad)..(hi + pad));
        if let Ok(mut chart) = chart {
            let _ = chart.configure_mesh().x_desc(x_desc).y_desc(y_desc).draw();
            for (i, (name, s)) in series.iter().enumerate() {
                let c = PALETTE[i % PALETTE.len()];
                let _ = chart
                    .draw_series(LineSeries::new(s.iter().copied(), c.stroke_width(2)))
                    .map(|l| {
                        l.label(name.clone())
                            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c))
                    });
            }
            let _ = chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE)
                .draw();
        }
        let _ = root.present();
    }
    svg
}
