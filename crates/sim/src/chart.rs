//! The one chart setup every figure uses: the embedded font, the colours of the two
//! controllers, a white canvas, and the axis, caption and legend styles.
//!
//! Text is rendered with DejaVu Sans, shipped in `assets/fonts/` and embedded in the
//! binary, so figures render identically on a machine without system fonts.

use std::error::Error;
use std::path::Path;
use std::sync::OnceLock;

use plotters::chart::{MeshStyle, SeriesLabelPosition, SeriesLabelStyle};
use plotters::coord::Shift;
use plotters::coord::ranged1d::Ranged;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::run::ControllerKind;

/// The family name the embedded font is registered under.
pub(crate) const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static FONT_REGISTERED: OnceLock<bool> = OnceLock::new();

/// What drawing a figure returns.
pub(crate) type PlotResult<T = ()> = Result<T, Box<dyn Error>>;

/// Colour of a reference curve.
pub(crate) const REFERENCE: RGBColor = RGBColor(0, 0, 0);

/// Registers the embedded DejaVu Sans once per process (no system fonts are needed).
pub(crate) fn ensure_font() -> PlotResult {
    let ok =
        *FONT_REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err("the embedded DejaVu Sans font could not be loaded".into())
    }
}

/// The colour of a controller in every figure.
pub(crate) fn color(kind: ControllerKind) -> RGBColor {
    match kind {
        ControllerKind::Smc => RGBColor(214, 39, 40),
        ControllerKind::Asmc => RGBColor(31, 119, 180),
    }
}

/// A white PNG canvas of `size` pixels at `path`, with the font registered.
pub(crate) fn canvas(
    path: &Path,
    size: (u32, u32),
) -> PlotResult<DrawingArea<BitMapBackend<'_>, Shift>> {
    ensure_font()?;
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    Ok(root)
}

/// A chart builder on `area` with a caption of `caption_px` pixels and the shared margins
/// and label areas.
pub(crate) fn builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    caption_px: u32,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.caption(caption, (FONT, caption_px))
        .margin(14)
        .x_label_area_size(45)
        .y_label_area_size(75);
    b
}

/// The shared mesh style: axis descriptions, label fonts and light grid lines.
pub(crate) fn style_mesh<X, Y, DB>(
    mesh: &mut MeshStyle<'_, '_, X, Y, DB>,
    x_desc: &str,
    y_desc: &str,
) where
    X: Ranged,
    Y: Ranged,
    DB: DrawingBackend,
{
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 16))
        .light_line_style(RGBColor(235, 235, 235));
}

/// The shared legend style, at `position`.
pub(crate) fn style_legend<'a, 'b, DB, CT>(
    labels: &mut SeriesLabelStyle<'a, 'b, DB, CT>,
    position: SeriesLabelPosition,
) where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    labels
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FONT, 15));
}

/// A legend entry drawing a short line of `color`, `width` pixels wide.
pub(crate) fn line_legend(
    color: RGBColor,
    width: u32,
) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(width))
}
