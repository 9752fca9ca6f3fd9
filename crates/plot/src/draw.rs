//! The drawing helpers every figure shares: the embedded font, one drawing
//! routine for both backends (PNG and SVG), the axes' and legends' style,
//! markers plotters does not have, and number labels.

use crate::PlotError;
use plotters::chart::{MeshStyle, SeriesAnno};
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::{CoordTranslate, Shift};
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The embedded font (DejaVu Sans, Bitstream Vera license).
static FONT_BYTES: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// The family name the embedded font is registered under (plotters' default
/// family, so every text plotters draws uses it).
pub const FONT_FAMILY: &str = "sans-serif";

pub(crate) const C_BLUE: RGBColor = RGBColor(0, 70, 220);
pub(crate) const C_RED: RGBColor = RGBColor(215, 25, 28);
pub(crate) const C_GREEN: RGBColor = RGBColor(0, 150, 40);
pub(crate) const C_STAR: RGBColor = RGBColor(0, 60, 230);
/// MATLAB's default line colours, cycled over agents (the paper's style).
pub(crate) const AGENT_COLORS: [RGBColor; 7] = [
    RGBColor(0, 114, 189),
    RGBColor(217, 83, 25),
    RGBColor(237, 177, 32),
    RGBColor(126, 47, 142),
    RGBColor(119, 172, 48),
    RGBColor(77, 190, 238),
    RGBColor(162, 20, 47),
];

/// Register the embedded font with plotters under [`FONT_FAMILY`] (once per
/// process), so that text drawn by another crate's plotters backend (e.g.
/// `swarm-view`'s animation) needs no system font either.
pub fn register_embedded_font() -> Result<(), String> {
    ensure_font()
}

pub(crate) fn ensure_font() -> Result<(), String> {
    static OK: OnceLock<bool> = OnceLock::new();
    if *OK.get_or_init(|| register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES).is_ok()) {
        Ok(())
    } else {
        Err("the embedded font fonts/DejaVuSans.ttf could not be parsed".into())
    }
}

pub(crate) fn text(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, size).into_font())
}

/// `plotters` error → message.
pub(crate) fn de<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// A figure drawable on any backend.
pub(crate) trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

pub(crate) fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_os_string();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Draw `fig` into `<stem>.png` and `<stem>.svg`.
pub(crate) fn write_figure(fig: &impl Figure, stem: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let png = with_suffix(stem, "png");
    let svg = with_suffix(stem, "svg");
    ensure_font().map_err(|message| PlotError::Draw {
        path: png.clone(),
        message,
    })?;
    if let Some(parent) = stem.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(|source| PlotError::Io {
            path: parent.to_path_buf(),
            source,
        })?;
    }
    // Fail with an Io error naming the file (rather than a backend error at
    // the end of drawing) when it cannot be created.
    for p in [&png, &svg] {
        fs::File::create(p).map_err(|source| PlotError::Io {
            path: p.clone(),
            source,
        })?;
    }
    let size = fig.size();
    render(
        BitMapBackend::new(&png, size).into_drawing_area(),
        fig,
        &png,
    )?;
    render(SVGBackend::new(&svg, size).into_drawing_area(), fig, &svg)?;
    Ok(vec![png, svg])
}

/// At most `max` indices into `0..len`, evenly strided, always including the last.
pub(crate) fn sample_indices(len: usize, max: usize) -> Vec<usize> {
    if len == 0 {
        return Vec::new();
    }
    let stride = len.div_ceil(max.max(2) - 1).max(1);
    let mut v: Vec<usize> = (0..len).step_by(stride).collect();
    if v.last() != Some(&(len - 1)) {
        v.push(len - 1);
    }
    v
}

/// Finite points of a line.
pub(crate) fn finite_xy(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    x.iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(&a, &b)| (a, b))
        .collect()
}

pub(crate) fn legend_line(
    color: RGBAColor,
    width: u32,
) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(width))
}

/// The marker shapes plotters does not have.
#[derive(Clone, Copy)]
pub(crate) enum Shape {
    /// Filled five-pointed star with a dark outline.
    Star,
    /// '+'.
    Plus,
    /// Filled diamond with a black outline.
    Diamond,
}

/// A marker of `size` px (outer radius / half-width) at a chart coordinate.
/// (plotters' composed `EmptyElement`s would need a `'static` backend.)
pub(crate) struct Marker<C> {
    at: C,
    shape: Shape,
    size: f64,
    color: RGBColor,
}

impl<C> Marker<C> {
    pub(crate) fn new(at: C, shape: Shape, size: f64, color: RGBColor) -> Self {
        Marker {
            at,
            shape,
            size,
            color,
        }
    }
}

impl<'a, C: 'a> PointCollection<'a, C> for &'a Marker<C> {
    type Point = &'a C;
    type IntoIter = std::iter::Once<&'a C>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<C, DB: DrawingBackend> Drawable<DB> for Marker<C> {
    fn draw<I: Iterator<Item = (i32, i32)>>(
        &self,
        mut pos: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), plotters_backend::DrawingErrorKind<DB::ErrorType>> {
        let Some((x, y)) = pos.next() else {
            return Ok(());
        };
        let r = self.size;
        let at = |dx: f64, dy: f64| (x + dx.round() as i32, y + dy.round() as i32);
        match self.shape {
            Shape::Star => {
                let pts: Vec<(i32, i32)> = (0..10)
                    .map(|k| {
                        let rad = if k % 2 == 0 { r } else { r * 0.45 };
                        let a =
                            std::f64::consts::PI * f64::from(k) / 5.0 - std::f64::consts::FRAC_PI_2;
                        at(rad * a.cos(), rad * a.sin())
                    })
                    .collect();
                backend.fill_polygon(pts.iter().copied(), &self.color.filled())?;
                let mut outline = pts.clone();
                outline.push(pts[0]);
                backend.draw_path(outline, &RGBColor(0, 0, 110).stroke_width(1))
            }
            Shape::Plus => {
                let st = self.color.stroke_width(1);
                backend.draw_line(at(-r, 0.0), at(r, 0.0), &st)?;
                backend.draw_line(at(0.0, -r), at(0.0, r), &st)
            }
            Shape::Diamond => {
                let pts = vec![at(0.0, -r), at(r, 0.0), at(0.0, r), at(-r, 0.0)];
                backend.fill_polygon(pts.iter().copied(), &self.color.filled())?;
                let mut outline = pts.clone();
                outline.push(pts[0]);
                backend.draw_path(outline, &BLACK.stroke_width(1))
            }
        }
    }
}

/// Axis number: `1` rather than `1.0`, `0.45` rather than `0.45000000001`.
pub(crate) fn num(v: &f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    if r == 0.0 {
        "0".into()
    } else {
        format!("{r}")
    }
}

/// `2.5e-4` → `2.5·10⁻⁴`, `1e-3` → `10⁻³`.
pub(crate) fn sci_label(v: f64) -> String {
    if v <= 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let e = v.log10().floor() as i32;
    let m = v / 10f64.powi(e);
    let (m, e) = if (m - 10.0).abs() < 1e-6 {
        (1.0, e + 1)
    } else {
        (m, e)
    };
    let sup: String = e
        .to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect();
    if (m - 1.0).abs() < 1e-6 {
        format!("10{sup}")
    } else {
        format!("{}·10{sup}", (m * 10.0).round() / 10.0)
    }
}

/// The axes' common style: at most 4 light grid lines between bold ones (of
/// opacities `light` and `bold`), 19 px axis names, 15 px tick labels.
pub(crate) fn axes_style<'m, 'a, 'b, X, Y, XT, YT, DB>(
    mesh: &'m mut MeshStyle<'a, 'b, X, Y, DB>,
    light: f64,
    bold: f64,
) -> &'m mut MeshStyle<'a, 'b, X, Y, DB>
where
    X: Ranged<ValueType = XT> + ValueFormatter<XT>,
    Y: Ranged<ValueType = YT> + ValueFormatter<YT>,
    DB: DrawingBackend,
{
    mesh.max_light_lines(4)
        .light_line_style(BLACK.mix(light))
        .bold_line_style(BLACK.mix(bold))
        .axis_desc_style(text(19.0))
        .label_style(text(15.0))
}

/// The legend box of every figure: 15 px labels on translucent white with a
/// grey border, at `at`, `margin` px from the plot's edges.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    at: SeriesLabelPosition,
    margin: u32,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(at)
        .margin(margin)
        .label_font(text(15.0))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .draw()
        .map_err(de)
}

/// A 2-D chart with `f64` axes.
pub(crate) type Chart2d<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A polyline through `points` in `color`, `width` px wide; the result takes
/// a legend entry ([`keyed`]).
pub(crate) fn line<'c, 'a, DB: DrawingBackend>(
    chart: &'c mut Chart2d<'a, DB>,
    points: Vec<(f64, f64)>,
    color: RGBAColor,
    width: u32,
) -> Result<&'c mut SeriesAnno<'a, DB>, String> {
    chart
        .draw_series(LineSeries::new(points, color.stroke_width(width)))
        .map_err(de)
}

/// A legend entry for a series: `label` beside a 2 px line in `color`.
pub(crate) fn keyed<DB: DrawingBackend>(
    anno: &mut SeriesAnno<'_, DB>,
    label: String,
    color: RGBAColor,
) {
    anno.label(label).legend(legend_line(color, 2));
}

/// Draws `fig` on `root` (filled white first) and presents it; a failure
/// names `path`.
fn render<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &impl Figure,
    path: &Path,
) -> Result<(), PlotError> {
    root.fill(&WHITE)
        .map_err(de)
        .and_then(|_| fig.draw(&root))
        .and_then(|_| root.present().map_err(de))
        .map_err(|message| PlotError::Draw {
            path: path.to_path_buf(),
            message,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_indices_bounds() {
        assert!(sample_indices(0, 10).is_empty());
        assert_eq!(sample_indices(1, 10), vec![0]);
        assert_eq!(sample_indices(5, 10), vec![0, 1, 2, 3, 4]);
        let v = sample_indices(10_001, 500);
        assert!(v.len() <= 500, "{}", v.len());
        assert_eq!(v[0], 0);
        assert_eq!(*v.last().unwrap(), 10_000);
    }

    #[test]
    fn sci_labels() {
        assert_eq!(sci_label(1e-3), "10⁻³");
        assert_eq!(sci_label(2e-4), "2·10⁻⁴");
        assert_eq!(sci_label(10.0), "10¹");
    }

    /// The embedded font parses, and a title-only chart drawn with it puts
    /// dark pixels in the title region (and none elsewhere).
    #[test]
    fn embedded_font_draws_glyphs() {
        ensure_font().unwrap();
        let (w, h) = (400u32, 200u32);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            root.titled("Title μp", text(30.0)).unwrap();
            root.present().unwrap();
        }
        let dark = |x: u32, y: u32| {
            let i = ((y * w + x) * 3) as usize;
            buf[i] < 100 && buf[i + 1] < 100 && buf[i + 2] < 100
        };
        let top = (0..40)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| dark(x, y))
            .count();
        let rest = (60..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| dark(x, y))
            .count();
        assert!(top > 100, "only {top} dark pixels in the title region");
        assert_eq!(rest, 0);
    }
}
