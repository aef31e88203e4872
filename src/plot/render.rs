//! Rendering a [`Figure`] to PNG or SVG bytes, the bundled font, and the text and shape helpers the
//! figures share.
//!
//! Every figure draws on a plotters [`DrawingArea`] of either backend, so one drawing routine gives
//! both formats. PNG: plotters' bitmap backend into an RGB buffer, encoded with `png`; SVG: plotters'
//! SVG backend into a string. Both are written with [`crate::results::atomic::write_atomic`].
//!
//! Text: DejaVu Sans compiled into the binary (`assets/fonts/DejaVuSans.ttf`, licence beside it),
//! registered with plotters' `ab_glyph` font path as `sans-serif` on first use (SVG text layout)
//! and drawn into PNGs by [`super::raster::Raster`]; rendering needs neither fontconfig nor system
//! fonts nor a display.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, FontTransform};

use super::{Format, PlotError};

/// The family name the bundled font is registered under.
pub const FONT: &str = "sans-serif";

/// DejaVu Sans 2.37 (Bitstream Vera licence, `assets/fonts/LICENSE-DejaVu.txt`).
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The bundled font file.
pub fn font_bytes() -> &'static [u8] {
    FONT_BYTES
}

/// Registers the bundled font once per process.
pub fn ensure_font() -> Result<(), PlotError> {
    static OK: OnceLock<bool> = OnceLock::new();
    let ok = *OK.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError(
            "the bundled font assets/fonts/DejaVuSans.ttf could not be parsed".into(),
        ))
    }
}

/// Height of the subtitle strip at the top of a figure, px.
pub const SUBTITLE_PX: u32 = 22;

/// Draws `text` centred in a strip of [`SUBTITLE_PX`] at the top of `root` (a figure `width_px`
/// wide) and returns the area below it.
pub fn subtitle_strip<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
    width_px: u32,
) -> Result<DrawingArea<DB, Shift>, PlotError> {
    let (top, rest) = root.split_vertically(SUBTITLE_PX);
    top.draw(&Text::new(
        text.to_string(),
        (width_px as i32 / 2, SUBTITLE_PX as i32 / 2 + 1),
        style(13.0, TEXT, HPos::Center, VPos::Center),
    ))?;
    Ok(rest)
}

/// A picture of a known size that can draw itself on any plotters backend.
pub trait Figure {
    /// Width and height, px.
    fn size(&self) -> (u32, u32);
    /// Draws on `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError>;
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        PlotError(format!("drawing: {e}"))
    }
}

/// The series legend every chart uses: upper right, on a translucent white box with the frame colour.
pub fn legend<'a, DB, CT>(
    chart: &mut plotters::chart::ChartContext<'a, DB, CT>,
    font_px: u32,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    CT: plotters::coord::CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(plotters::chart::SeriesLabelPosition::UpperRight)
        .label_font((FONT, font_px))
        .background_style(WHITE.mix(0.88))
        .border_style(FRAME)
        .draw()?;
    Ok(())
}

/// The figure as PNG bytes (8-bit RGB).
pub fn png_bytes(fig: &impl Figure) -> Result<Vec<u8>, PlotError> {
    ensure_font()?;
    let (w, h) = fig.size();
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root =
            super::raster::Raster(BitMapBackend::with_buffer(&mut buf, (w, h))).into_drawing_area();
        root.fill(&WHITE)?;
        fig.draw(&root)?;
        root.present()?;
    }
    let mut out = Vec::with_capacity(64 * 1024);
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Balanced);
        let mut wr = enc
            .write_header()
            .map_err(|e| PlotError(format!("PNG encoding: {e}")))?;
        wr.write_image_data(&buf)
            .map_err(|e| PlotError(format!("PNG encoding: {e}")))?;
        wr.finish()
            .map_err(|e| PlotError(format!("PNG encoding: {e}")))?;
    }
    Ok(out)
}

/// The figure as an SVG document.
pub fn svg_string(fig: &impl Figure) -> Result<String, PlotError> {
    ensure_font()?;
    let (w, h) = fig.size();
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        fig.draw(&root)?;
        root.present()?;
    }
    Ok(s)
}

/// Writes `stem.png` and/or `stem.svg` atomically; returns the paths written.
pub fn save(fig: &impl Figure, stem: &Path, format: Format) -> Result<Vec<PathBuf>, PlotError> {
    let mut out = Vec::new();
    let write = |p: &Path, bytes: &[u8]| {
        crate::results::atomic::write_atomic(p, bytes)
            .map_err(|e| PlotError(format!("cannot write {}: {e}", p.display())))
    };
    if format.png() {
        let p = stem.with_extension("png");
        write(&p, &png_bytes(fig)?)?;
        out.push(p);
    }
    if format.svg() {
        let p = stem.with_extension("svg");
        write(&p, svg_string(fig)?.as_bytes())?;
        out.push(p);
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Shared drawing helpers (pixel coordinates on the root area)
// ---------------------------------------------------------------------------------------------

pub const TEXT: RGBColor = RGBColor(30, 30, 30);
pub const FRAME: RGBColor = RGBColor(90, 90, 90);
/// Failed or non-finite cells and points.
pub const FAILED: RGBColor = RGBColor(150, 150, 150);
pub const FAILED_HATCH: RGBColor = RGBColor(235, 235, 235);

/// A text style of `size` px in the bundled font, anchored at (`h`, `v`).
pub fn style(size: f64, color: RGBColor, h: HPos, v: VPos) -> TextStyle<'static> {
    TextStyle {
        font: (FONT, size).into_font(),
        color: color.to_backend_color(),
        pos: Pos::new(h, v),
    }
}

/// Draws `s` at `(x, y)` px; `vertical` turns it to read bottom to top.
#[allow(clippy::too_many_arguments)]
pub fn text<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &str,
    (x, y): (i32, i32),
    size: f64,
    h: HPos,
    v: VPos,
    vertical: bool,
) -> Result<(), PlotError> {
    let mut st = style(size, TEXT, h, v);
    if vertical {
        st = st.transform(FontTransform::Rotate270);
    }
    root.draw(&Text::new(s.to_string(), (x, y), st))?;
    Ok(())
}

/// A filled rectangle covering x0 ≤ x < x1, y0 ≤ y < y1 (plotters fills exclusive of the far corner).
pub fn fill_rect<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x0, y0): (i32, i32),
    (x1, y1): (i32, i32),
    color: RGBColor,
) -> Result<(), PlotError> {
    root.draw(&Rectangle::new([(x0, y0), (x1, y1)], color.filled()))?;
    Ok(())
}

/// A rectangle outline.
pub fn frame_rect<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x0, y0): (i32, i32),
    (x1, y1): (i32, i32),
    color: RGBColor,
) -> Result<(), PlotError> {
    root.draw(&Rectangle::new([(x0, y0), (x1, y1)], color.stroke_width(1)))?;
    Ok(())
}

/// A failed cell: grey with light diagonal hatching (`/` lines every 6 px), clipped to the cell.
pub fn hatched_rect<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x0, y0): (i32, i32),
    (x1, y1): (i32, i32),
) -> Result<(), PlotError> {
    fill_rect(root, (x0, y0), (x1, y1), FAILED)?;
    // Lines x + y = c, c from x0 + y0 to x1 + y1.
    let mut c = x0 + y0 + 3;
    while c < x1 + y1 {
        let xa = x0.max(c - y1);
        let xb = x1.min(c - y0);
        if xa < xb {
            root.draw(&PathElement::new(
                vec![(xa, c - xa), (xb, c - xb)],
                FAILED_HATCH.stroke_width(1),
            ))?;
        }
        c += 6;
    }
    Ok(())
}

/// The subtitle line under a [`title`] drawn at y = 18 (the heatmap and isolation headers), centred
/// at y = 40.
pub fn subtitle_under_title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &str,
) -> Result<(), PlotError> {
    let (w, _) = root.dim_in_pixel();
    text(
        root,
        s,
        (w as i32 / 2, 40),
        13.0,
        HPos::Center,
        VPos::Center,
        false,
    )
}

/// A caption above a panel's plotting area, e.g. "sweep `quick`: 48 instances".
pub fn title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &str,
    y: i32,
) -> Result<(), PlotError> {
    let (w, _) = root.dim_in_pixel();
    text(
        root,
        s,
        (w as i32 / 2, y),
        19.0,
        HPos::Center,
        VPos::Center,
        false,
    )
}
