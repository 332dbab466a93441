//! Line plots as PNG and SVG (plotters, with the DejaVu Sans font embedded so that text
//! renders without system fonts). Both files are written atomically: PNG to a temporary name
//! renamed when complete, SVG rendered in memory and written with [`super::write_atomic`].

use super::OutputError;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// One line of a plot.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// (x, y) points in plot units.
    pub points: Vec<(f64, f64)>,
    /// Line colour (RGB).
    pub color: (u8, u8, u8),
    /// Line width [px].
    pub width: u32,
}

/// A plot: title, axis labels (with units), and its lines.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Title (first line of the caption).
    pub title: String,
    /// Optional second caption line, e.g. the sign convention.
    pub note: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// The lines, drawn in order.
    pub series: Vec<Series>,
}

/// Colours used across the project's figures.
pub mod colors {
    /// Reference (true) values.
    pub const TRUE: (u8, u8, u8) = (0, 0, 0);
    /// First estimate.
    pub const FIRST: (u8, u8, u8) = (230, 97, 1);
    /// Second estimate.
    pub const SECOND: (u8, u8, u8) = (33, 102, 172);
}

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        // The embedded font is a valid TrueType file; if registration failed anyway, plotters
        // would report the missing font when drawing text, which `draw` turns into an error.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

const SIZE: (u32, u32) = (1200, 700);

fn bounds(fig: &Figure) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &fig.series {
        for &(a, b) in &s.points {
            if a.is_finite() && b.is_finite() {
                x = (x.0.min(a), x.1.max(a));
                y = (y.0.min(b), y.1.max(b));
            }
        }
    }
    let widen = |(lo, hi): (f64, f64), pad: f64| {
        if !(lo.is_finite() && hi.is_finite()) {
            (0.0, 1.0)
        } else if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()).max(1e-300) {
            (
                lo - 0.5 * lo.abs().max(1e-12),
                hi + 0.5 * hi.abs().max(1e-12),
            )
        } else {
            let p = (hi - lo) * pad;
            (lo - p, hi + p)
        }
    };
    (widen(x, 0.0), widen(y, 0.05))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    fig: &Figure,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let ((x0, x1), (y0, y1)) = bounds(fig);
    let caption = if fig.note.is_empty() {
        fig.title.clone()
    } else {
        format!("{} ({})", fig.title, fig.note)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(fig.x_label.as_str())
        .y_desc(fig.y_label.as_str())
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e)?;
    for s in &fig.series {
        let color = RGBColor(s.color.0, s.color.1, s.color.2);
        let style = ShapeStyle::from(&color).stroke_width(s.width);
        chart
            .draw_series(LineSeries::new(
                s.points
                    .iter()
                    .copied()
                    .filter(|(a, b)| a.is_finite() && b.is_finite()),
                style,
            ))
            .map_err(e)?
            .label(s.name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(e)?;
    root.present().map_err(e)
}

/// Write `fig` as `png` and `svg` (either path may be `None`).
pub fn write_figure(
    fig: &Figure,
    png: Option<&Path>,
    svg: Option<&Path>,
) -> Result<(), OutputError> {
    register_font();
    if let Some(path) = png {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        // The temporary name keeps the extension: the encoder picks the format from it.
        let tmp = path.with_file_name(format!(".{name}.partial.png"));
        let result = draw(BitMapBackend::new(&tmp, SIZE).into_drawing_area(), fig);
        match result {
            Ok(()) => std::fs::rename(&tmp, path).map_err(|source| OutputError::Io {
                path: path.display().to_string(),
                source,
            })?,
            Err(detail) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(OutputError::Encode {
                    path: path.display().to_string(),
                    detail,
                });
            }
        }
    }
    if let Some(path) = svg {
        let mut text = String::new();
        draw(
            SVGBackend::with_string(&mut text, SIZE).into_drawing_area(),
            fig,
        )
        .map_err(|detail| OutputError::Encode {
            path: path.display().to_string(),
            detail,
        })?;
        super::write_atomic(path, |w| {
            use std::io::Write;
            w.write_all(text.as_bytes()).map_err(|e| e.to_string())
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_png_and_svg_with_text() {
        let dir = std::env::temp_dir().join(format!("nanotele-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fig = Figure {
            title: "test".into(),
            note: "positive = toward the sample".into(),
            x_label: "time [s]".into(),
            y_label: "force [N]".into(),
            series: vec![Series {
                name: "sine".into(),
                points: (0..100)
                    .map(|k| (k as f64, (k as f64 * 0.1).sin()))
                    .collect(),
                color: colors::FIRST,
                width: 2,
            }],
        };
        let (png, svg) = (dir.join("a.png"), dir.join("a.svg"));
        write_figure(&fig, Some(&png), Some(&svg)).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(
            text.contains("<svg") && text.contains("time [s]"),
            "labels in the SVG"
        );
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
            .collect();
        assert!(left.is_empty(), "no temporary files left");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
