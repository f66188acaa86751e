//! The benchmark plots (SVG, plotters): latency distributions side by side, and lines of a
//! figure against a parameter (payload size, database size). Latency axes are logarithmic:
//! the interesting differences are factors.

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

/// One named line of (x, y) points.
pub type Series = (String, Vec<(f64, f64)>);

fn colour(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    COLOURS[i % COLOURS.len()]
}

fn y_range(series: &[Series]) -> (f64, f64) {
    let ys = series.iter().flat_map(|s| s.1.iter().map(|p| p.1));
    let (lo, hi) = ys.fold((f64::INFINITY, 0f64), |(lo, hi), y| (lo.min(y), hi.max(y)));
    ((lo * 0.7).max(1e-3), (hi * 1.4).max(lo * 2.0))
}

/// Latency at each quantile, one line per alternative; x is the quantile on the usual HDR
/// scale (-log10(1 - q): 50%, 90%, 99%, 99.9% evenly spaced).
pub fn distributions(path: &Path, title: &str, series: &[Series]) -> Result<()> {
    let to_x = |q: f64| -(1.0 - q.min(0.999_999)).log10();
    let mapped: Vec<Series> = series
        .iter()
        .map(|(name, pts)| {
            (
                name.clone(),
                pts.iter().map(|&(q, y)| (to_x(q), y)).collect(),
            )
        })
        .collect();
    let (y0, y1) = y_range(&mapped);
    let root = SVGBackend::new(path, (820, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let mut chart = builder(&root, title)
        .build_cartesian_2d(0f64..6.3f64, (y0..y1).log_scale())
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc("percentile")
        .y_desc("latency (us)")
        .x_labels(7)
        .x_label_formatter(&|x| {
            let q = format!("{:.4}", 100.0 * (1.0 - 10f64.powf(-x)));
            format!("{}%", q.trim_end_matches('0').trim_end_matches('.'))
        })
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    draw_lines(&mut chart, &mapped)?;
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// y against x, both logarithmic, one line per alternative.
pub fn lines(
    path: &Path,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    series: &[Series],
) -> Result<()> {
    let xs = series.iter().flat_map(|s| s.1.iter().map(|p| p.0));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    let (y0, y1) = y_range(series);
    let root = SVGBackend::new(path, (820, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let mut chart = builder(&root, title)
        .build_cartesian_2d((x0 * 0.8..x1 * 1.25).log_scale(), (y0..y1).log_scale())
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    draw_lines(&mut chart, series)?;
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// The chart frame every plot shares: title, margins, room for the axis labels.
fn builder<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    title: &str,
) -> ChartBuilder<'a, 'b, SVGBackend<'b>> {
    let mut b = ChartBuilder::on(root);
    b.caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70);
    b
}

fn draw_lines<'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<X, Y>>,
    series: &[Series],
) -> Result<()>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    for (i, (name, points)) in series.iter().enumerate() {
        let c = colour(i);
        chart
            .draw_series(LineSeries::new(points.iter().copied(), c.stroke_width(2)))
            .map_err(|e| anyhow!("{e}"))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(|e| anyhow!("{e}"))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    Ok(())
}
