//! SVG → PNG with resvg: pure Rust (usvg parses, tiny-skia rasterizes, text is shaped from
//! the system's font files), so a PNG needs no C library, only the fonts the browser
//! packages bring along. The SVG stays the one drawing; the PNG is its picture.
//!
//! resvg is built without raster-image support (figures embed no images), which keeps the
//! image decoders out of the build.

use std::sync::{Arc, OnceLock};

use super::RenderError;

/// Small figures are rasterized at twice their size so that thin lines stay crisp; past
/// this width they are already large enough.
const DOUBLE_BELOW_PX: f32 = 1600.0;
/// Refuses to allocate a pixmap larger than this many pixels (a 16384² map would).
const MAX_PIXELS: u64 = 64 * 1024 * 1024;

/// Loading the system fonts walks the font directories; do it once per process.
fn fonts() -> Arc<resvg::usvg::fontdb::Database> {
    static FONTS: OnceLock<Arc<resvg::usvg::fontdb::Database>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            let mut db = resvg::usvg::fontdb::Database::new();
            db.load_system_fonts();
            if db.is_empty() {
                tracing::warn!("no system fonts found: PNG figures will have no text");
            }
            Arc::new(db)
        })
        .clone()
}

/// Rasterizes an SVG document (as the figure functions write it) into PNG bytes.
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>, RenderError> {
    let options = resvg::usvg::Options {
        fontdb: fonts(),
        ..Default::default()
    };
    let tree =
        resvg::usvg::Tree::from_str(svg, &options).map_err(|source| RenderError::Svg { source })?;
    let size = tree.size();
    let scale = if size.width() < DOUBLE_BELOW_PX {
        2.0
    } else {
        1.0
    };
    let (w, h) = (
        (size.width() * scale).ceil() as u32,
        (size.height() * scale).ceil() as u32,
    );
    if u64::from(w) * u64::from(h) > MAX_PIXELS {
        return Err(RenderError::TooManyPixels {
            width: w,
            height: h,
        });
    }
    let mut pixmap = resvg::tiny_skia::Pixmap::new(w, h).ok_or(RenderError::NoPixmap {
        width: w,
        height: h,
    })?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    pixmap.encode_png().map_err(|e| RenderError::PngEncode {
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::scene::tests::small_trace;
    use crate::render::{render_map_svg, Scene};

    #[test]
    fn a_map_figure_rasterizes_to_a_png() {
        let scene = Scene::from_trace(&small_trace()).unwrap();
        let png = svg_to_png(&render_map_svg(&scene)).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    #[test]
    fn broken_svg_is_an_error() {
        assert!(matches!(svg_to_png("<svg"), Err(RenderError::Svg { .. })));
    }
}
