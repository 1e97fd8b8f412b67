//! Anti-aliased text in DejaVu Sans (embedded: `fonts/DejaVuSans.ttf`, Bitstream Vera licence
//! in `fonts/LICENSE-DejaVu.txt`), rasterised with `ab_glyph`, for figures meant for papers.
//! Sizes are the font's em size [px]; `y` is the baseline, as in SVG.

use crate::canvas::{Anchor, Canvas, Rgb, mix};
use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use std::sync::OnceLock;

static FONT_BYTES: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).expect("the embedded DejaVu Sans parses"))
}

/// A rasterised line of text: coverage in [0, 1] per pixel, `width × height`, with the
/// baseline at row `ascent`.
struct Mask {
    width: usize,
    height: usize,
    ascent: usize,
    cover: Vec<f32>,
}

/// Each glyph of `s` at `size` [px] with its pen position [px] (kerning included), and the
/// advance width of the whole line.
fn layout(s: &str, size: f64) -> (Vec<(ab_glyph::GlyphId, f32)>, f32) {
    let f = font().as_scaled(PxScale::from(size as f32));
    let (mut glyphs, mut x, mut prev) = (Vec::new(), 0.0f32, None);
    for c in s.chars() {
        let id = f.glyph_id(c);
        if let Some(p) = prev {
            x += f.kern(p, id);
        }
        glyphs.push((id, x));
        x += f.h_advance(id);
        prev = Some(id);
    }
    (glyphs, x)
}

fn rasterise(s: &str, size: f64) -> Mask {
    let f = font().as_scaled(PxScale::from(size as f32));
    let ascent = f.ascent().ceil().max(0.0) as usize;
    let height = ascent + (-f.descent()).ceil().max(0.0) as usize + 1;
    let (glyphs, advance) = layout(s, size);
    let width = (advance.ceil() as usize + 2).max(1);
    let mut cover = vec![0.0f32; width * height];
    for (id, x) in glyphs {
        let glyph = id.with_scale_and_position(f.scale(), point(x, ascent as f32));
        if let Some(o) = font().outline_glyph(glyph) {
            let b = o.px_bounds();
            o.draw(|gx, gy, v| {
                let (px, py) = (b.min.x as i64 + gx as i64, b.min.y as i64 + gy as i64);
                if px >= 0 && py >= 0 && (px as usize) < width && (py as usize) < height {
                    let k = py as usize * width + px as usize;
                    cover[k] = (cover[k] + v).min(1.0);
                }
            });
        }
    }
    Mask { width, height, ascent, cover }
}

/// Advance width of `s` at `size` [px] (kerning included).
pub fn label_width(s: &str, size: f64) -> f64 {
    f64::from(layout(s, size).1)
}

fn shift(width: f64, anchor: Anchor) -> f64 {
    match anchor {
        Anchor::Left => 0.0,
        Anchor::Center => width / 2.0,
        Anchor::Right => width,
    }
}

impl Canvas {
    /// Blends `color` into pixel `(x, y)` by `alpha`, if the pixel exists.
    fn blend(&mut self, x: i64, y: i64, color: Rgb, alpha: f64) {
        if x < 0 || y < 0 || alpha <= 0.0 {
            return;
        }
        if let Some(old) = self.pixel(x as u32, y as u32) {
            self.set_pixel(x as u32, y as u32, mix(old, color, alpha));
        }
    }

    /// Draws `s` anti-aliased in DejaVu Sans at `size` [px]: `y` is the baseline, `x` where the
    /// text starts, is centred or ends, per `anchor`. Clipped to the canvas.
    pub fn label(&mut self, x: f64, y: f64, s: &str, size: f64, color: Rgb, anchor: Anchor) {
        if !(x.is_finite() && y.is_finite() && size > 0.0) {
            return;
        }
        let m = rasterise(s, size);
        let (x0, y0) = ((x - shift(label_width(s, size), anchor)).round() as i64, y.round() as i64 - m.ascent as i64);
        for row in 0..m.height {
            for col in 0..m.width {
                let a = m.cover[row * m.width + col];
                self.blend(x0 + col as i64, y0 + row as i64, color, f64::from(a));
            }
        }
    }

    /// Draws `s` rotated 90° counter-clockwise (reading bottom to top): `x` is the baseline,
    /// `y` where the text starts (its bottom end), is centred or ends, per `anchor`.
    pub fn label_vertical(&mut self, x: f64, y: f64, s: &str, size: f64, color: Rgb, anchor: Anchor) {
        if !(x.is_finite() && y.is_finite() && size > 0.0) {
            return;
        }
        let m = rasterise(s, size);
        let start = (y + shift(label_width(s, size), anchor)).round() as i64;
        let base = x.round() as i64;
        for row in 0..m.height {
            for col in 0..m.width {
                let a = m.cover[row * m.width + col];
                // Text-space (col, row) → canvas (base − ascent + row, start − col).
                self.blend(base - m.ascent as i64 + row as i64, start - col as i64, color, f64::from(a));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_anti_aliased_and_anchored() {
        let mut c = Canvas::new(200, 60, [255, 255, 255]);
        c.label(100.0, 40.0, "IQM 0.42", 20.0, [0, 0, 0], Anchor::Center);
        let shades: std::collections::BTreeSet<u8> =
            (0..200).flat_map(|x| (0..60).map(move |y| (x, y))).map(|(x, y)| c.pixel(x, y).unwrap()[0]).collect();
        // Black ink, white paper and grey edge pixels between them.
        assert!(shades.contains(&0) || shades.iter().next().is_some_and(|&v| v < 40));
        assert!(shades.len() > 20, "anti-aliased edges give many grey levels, got {}", shades.len());
        // Centred: the ink's extent is symmetric about x = 100 to within 2 px.
        let inked: Vec<u32> = (0..200).filter(|&x| (0..60).any(|y| c.pixel(x, y).unwrap()[0] < 128)).collect();
        let (lo, hi) = (inked[0], *inked.last().unwrap());
        assert!(((lo + hi) as f64 / 2.0 - 100.0).abs() <= 2.0, "{lo}..{hi}");
        let w = label_width("IQM 0.42", 20.0);
        // The ink lies inside the advance box, short of it by the outer glyphs' side bearings.
        let ink = (hi - lo + 1) as f64;
        assert!(ink <= w + 1.0 && ink >= w - 8.0, "ink {ink} vs advance {w}");
        // Vertical text is as tall as horizontal text is wide.
        let mut v = Canvas::new(60, 200, [255, 255, 255]);
        v.label_vertical(40.0, 100.0, "IQM 0.42", 20.0, [0, 0, 0], Anchor::Center);
        let rows: Vec<u32> = (0..200).filter(|&y| (0..60).any(|x| v.pixel(x, y).unwrap()[0] < 128)).collect();
        assert_eq!(rows.last().unwrap() - rows[0], hi - lo);
    }
}
