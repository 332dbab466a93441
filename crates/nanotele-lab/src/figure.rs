//! Figures: line charts with labelled axes (units in the labels), shaded phase spans and a
//! caption, drawn with `plotters` to PNG and SVG. Text uses the embedded DejaVu Sans font, so
//! no system font is needed. Files are written atomically (temporary name, then rename).

use crate::output::OutputError;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// One line of a figure.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points (x, y) in the axes' units.
    pub points: Vec<(f64, f64)>,
}

/// A shaded interval of the x axis (a task or force phase).
#[derive(Debug, Clone)]
pub struct Span {
    /// Label shown at the top of the span.
    pub label: String,
    /// Start and end on the x axis.
    pub from: f64,
    /// End on the x axis.
    pub to: f64,
    /// Colour index into the span palette.
    pub colour: usize,
}

/// A line chart.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File stem (`name.png`, `name.svg`).
    pub name: String,
    /// Title.
    pub title: String,
    /// X axis label with unit.
    pub x_label: String,
    /// Y axis label with unit.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series>,
    /// Shaded spans.
    pub spans: Vec<Span>,
    /// Caption (shown in the report; states the sign convention).
    pub caption: String,
}

const LINE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];
const SPAN: [RGBColor; 4] = [
    RGBColor(255, 221, 170),
    RGBColor(200, 220, 255),
    RGBColor(210, 245, 200),
    RGBColor(240, 200, 230),
];

pub(crate) fn register_font() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        // the font bytes are valid TrueType; a failure would only lose the text
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// A tick label: plain decimals for ordinary magnitudes, exponent form otherwise, and an
/// exact "0" for values that are zero up to rounding.
pub(crate) fn tick(v: f64) -> String {
    let a = v.abs();
    if a < 1e-12 {
        "0".into()
    } else if (1e-2..1e4).contains(&a) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.2e}")
    }
}

/// Largest magnitude drawn: larger finite values are drawn at this bound. Axis ranges stay
/// finite (their width never overflows) and plotters' key-point search, which steps through
/// the range in decimal units, takes a bounded number of steps.
pub const PLOT_LIMIT: f64 = 1e100;

/// Narrowest axis relative to its magnitude: a range of a few ulps at 1e300 would make the
/// key-point search step by less than an ulp, that is, never advance.
const MIN_RELATIVE_WIDTH: f64 = 1e-9;

/// A point as drawn: `None` if not finite, else clamped to [`PLOT_LIMIT`].
fn plotted((x, y): (f64, f64)) -> Option<(f64, f64)> {
    (x.is_finite() && y.is_finite()).then(|| {
        (
            x.clamp(-PLOT_LIMIT, PLOT_LIMIT),
            y.clamp(-PLOT_LIMIT, PLOT_LIMIT),
        )
    })
}

/// The axis range for data in `[lo, hi]` (finite, within [`PLOT_LIMIT`]) with `pad` of its
/// width added at both ends; data without spread (less than 1e-9 of its magnitude) gets one
/// unit, or that minimum width if larger, beside it.
fn axis(lo: f64, hi: f64, pad: f64) -> (f64, f64) {
    let magnitude = lo.abs().max(hi.abs());
    let min_width = (MIN_RELATIVE_WIDTH * magnitude).max(1e-300);
    if hi - lo < min_width {
        let w = min_width.max(1.0);
        return if pad > 0.0 {
            (lo - w, lo + w)
        } else {
            (lo, lo + w)
        };
    }
    let p = pad * (hi - lo);
    (lo - p, hi + p)
}

/// Size of the figures [px].
pub const SIZE: (u32, u32) = (960, 540);

fn draw<DB: DrawingBackend>(
    fig: &Figure,
    root: DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let pts = fig
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter_map(|&p| plotted(p));
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let (x0, x1) = axis(x0, x1, 0.0);
    let (y0, y1) = axis(y0, y1, 0.05);
    let mut chart = ChartBuilder::on(&root)
        .caption(&fig.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(84)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(&fig.x_label)
        .y_desc(&fig.y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .y_label_formatter(&|v| tick(*v))
        .x_label_formatter(&|v| tick(*v))
        .draw()
        .map_err(|e| e.to_string())?;
    for (k, s) in fig.spans.iter().enumerate() {
        let c = SPAN[s.colour % SPAN.len()];
        // stagger the labels so that neighbouring narrow spans stay readable
        let y_text = y1 - (k % 3) as f64 * 0.05 * (y1 - y0);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(s.from.max(x0), y0), (s.to.min(x1), y1)],
                c.mix(0.45).filled(),
            )))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(std::iter::once(Text::new(
                s.label.clone(),
                (s.from.max(x0), y_text),
                ("sans-serif", 13),
            )))
            .map_err(|e| e.to_string())?;
    }
    for (i, s) in fig.series.iter().enumerate() {
        let c = LINE[i % LINE.len()];
        chart
            .draw_series(LineSeries::new(
                s.points.iter().filter_map(|&p| plotted(p)),
                c.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    }
    if fig.series.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Something drawn on any plotters backend, so one routine writes it as PNG and SVG.
pub trait Drawable {
    /// Draw on `root`.
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static;
}

impl Drawable for Figure {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        draw(self, root)
    }
}

/// Render `item` as `dir/NAME.png` and `dir/NAME.svg`, each written atomically; returns both
/// paths.
pub fn render_drawable(
    item: &impl Drawable,
    dir: &Path,
    name: &str,
) -> Result<(PathBuf, PathBuf), OutputError> {
    register_font();
    let png = dir.join(format!("{name}.png"));
    let svg = dir.join(format!("{name}.svg"));
    let enc = |path: &Path, detail: String| OutputError::Encode {
        path: path.display().to_string(),
        detail,
    };
    let tmp = dir.join(format!(".{name}.partial.png"));
    let drawn = item
        .draw_on(BitMapBackend::new(&tmp, SIZE).into_drawing_area())
        .map_err(|e| enc(&png, e))
        .and_then(|()| {
            std::fs::rename(&tmp, &png).map_err(|source| OutputError::Io {
                path: png.display().to_string(),
                source,
            })
        });
    if drawn.is_err() {
        // a failed draw or rename: the temporary goes too
        let _ = std::fs::remove_file(&tmp);
    }
    drawn?;
    let mut text = String::new();
    item.draw_on(SVGBackend::with_string(&mut text, SIZE).into_drawing_area())
        .map_err(|e| enc(&svg, e))?;
    crate::output::write_atomic(&svg, |w| {
        std::io::Write::write_all(w, text.as_bytes()).map_err(|e| e.to_string())
    })?;
    Ok((png, svg))
}

/// Render `fig` as `dir/NAME.png` and `dir/NAME.svg`; returns both paths.
pub fn render(fig: &Figure, dir: &Path) -> Result<(PathBuf, PathBuf), OutputError> {
    render_drawable(fig, dir, &fig.name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels() {
        assert_eq!(tick(-2.22e-16), "0");
        assert_eq!(tick(0.5), "0.5");
        assert_eq!(tick(12.25), "12.25");
        assert_eq!(tick(3e-5), "3.00e-5");
    }

    #[test]
    fn renders_png_and_svg_with_text() {
        let dir = std::env::temp_dir().join(format!("nanotele-fig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fig = Figure {
            name: "t".into(),
            title: "A sine".into(),
            x_label: "time [s]".into(),
            y_label: "force [N]".into(),
            series: vec![
                Series {
                    label: "sin".into(),
                    points: (0..100)
                        .map(|i| (i as f64 * 0.01, (i as f64 * 0.1).sin()))
                        .collect(),
                },
                Series {
                    label: "cos".into(),
                    points: (0..100)
                        .map(|i| (i as f64 * 0.01, (i as f64 * 0.1).cos()))
                        .collect(),
                },
            ],
            spans: vec![Span {
                label: "contact".into(),
                from: 0.2,
                to: 0.5,
                colour: 0,
            }],
            caption: String::new(),
        };
        let (png, svg) = render(&fig, &dir).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("<svg") && text.contains("force [N]") && text.contains("contact"));
        assert!(!dir.join(".t.partial.png").exists());
    }

    /// Figures of finite but extreme data finish (they used to spin forever in plotters'
    /// key-point search) and leave no temporary file.
    #[test]
    fn extreme_finite_data_renders_in_bounded_time() {
        let cases: Vec<Vec<(f64, f64)>> = vec![
            (0..50)
                .map(|i| (i as f64, if i % 2 == 0 { 1e308 } else { -1e308 }))
                .collect(),
            (0..50)
                .map(|i| (1e300 * (1.0 + i as f64 * 1e-16), 1.0))
                .collect(),
            (0..50)
                .map(|i| (i as f64, 1e-300 * (1.0 + i as f64)))
                .collect(),
            (0..50).map(|i| (i as f64 * 1e-310, f64::MAX)).collect(),
            vec![(f64::MAX, -f64::MAX), (-f64::MAX, f64::MAX)],
        ];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().to_path_buf();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for (k, points) in cases.into_iter().enumerate() {
                let fig = Figure {
                    name: format!("x{k}"),
                    title: "extreme".into(),
                    x_label: "x".into(),
                    y_label: "y".into(),
                    series: vec![Series {
                        label: "s".into(),
                        points,
                    }],
                    spans: vec![],
                    caption: String::new(),
                };
                let _ = tx.send(render(&fig, &path).map(|_| k));
            }
        });
        for k in 0..5 {
            let r = rx
                .recv_timeout(std::time::Duration::from_secs(60))
                .unwrap_or_else(|_| panic!("case {k} still drawing after 60 s"));
            assert_eq!(r.unwrap(), k);
        }
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
            .collect();
        assert!(left.is_empty(), "{left:?}");
    }
}
