//! An RGB8 raster with simple, aliased but clean drawing primitives.
//!
//! Coordinates are in pixels, `x` to the right and `y` down; pixel `(i, j)` covers
//! `[i, i+1) × [j, j+1)`, and a shape covers a pixel when it contains the pixel's centre
//! `(i + 0.5, j + 0.5)`. Shapes may extend past the border (they are clipped); points that
//! are not finite make the shape be skipped, never a panic. [`Canvas::text`] draws the
//! built-in bitmap font of [`crate::font`].

use crate::font;

/// An RGB colour, 8 bits per channel.
pub type Rgb = [u8; 3];

/// A point in pixel coordinates `[x, y]` [px] (x right, y down).
pub type Px = [f64; 2];

/// Largest width or height a [`Canvas`] can have [px]; bigger requests are clamped.
pub const MAX_SIDE: u32 = 8192;

/// Linear mix of `a` and `b`: `a·(1-alpha) + b·alpha`, `alpha` clamped to [0, 1].
pub fn mix(a: Rgb, b: Rgb, alpha: f64) -> Rgb {
    let t = if alpha.is_finite() { alpha.clamp(0.0, 1.0) } else { 0.0 };
    let f = |x: u8, y: u8| (f64::from(x) * (1.0 - t) + f64::from(y) * t).round().clamp(0.0, 255.0) as u8;
    [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2])]
}

/// Where a text's anchor point lies along its reading direction (like SVG's `text-anchor`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Anchor {
    /// The text starts at the anchor (its first inked column is the anchor's pixel).
    #[default]
    Left,
    /// The text's ink is centred on the anchor.
    Center,
    /// The text ends at the anchor (its last inked column is the pixel just before it).
    Right,
}

/// An RGB8 image buffer, row-major, top row first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Canvas {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

impl Canvas {
    /// A `width × height` [px] canvas filled with `background`. Each side is clamped to
    /// `1..=MAX_SIDE`, so a canvas is never empty.
    pub fn new(width: u32, height: u32, background: Rgb) -> Self {
        let (width, height) = (width.clamp(1, MAX_SIDE), height.clamp(1, MAX_SIDE));
        let data = background.repeat(width as usize * height as usize);
        Self { width, height, data }
    }

    /// Width [px].
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height [px].
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The raw pixels, `width·height·3` bytes, RGB, row-major, top row first.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// Colour of pixel `(x, y)` [px]; `None` outside the canvas.
    pub fn pixel(&self, x: u32, y: u32) -> Option<Rgb> {
        (x < self.width && y < self.height).then(|| {
            let i = self.index(x, y);
            [self.data[i], self.data[i + 1], self.data[i + 2]]
        })
    }

    /// Sets pixel `(x, y)` [px] to `c`; does nothing outside the canvas.
    pub fn set_pixel(&mut self, x: u32, y: u32, c: Rgb) {
        if x < self.width && y < self.height {
            let i = self.index(x, y);
            self.data[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Number of pixels whose colour is exactly `c`.
    pub fn count_color(&self, c: Rgb) -> usize {
        self.data.chunks_exact(3).filter(|p| *p == c).count()
    }

    /// Fills the whole canvas with `c`.
    pub fn clear(&mut self, c: Rgb) {
        for p in self.data.chunks_exact_mut(3) {
            p.copy_from_slice(&c);
        }
    }

    fn index(&self, x: u32, y: u32) -> usize {
        (y as usize * self.width as usize + x as usize) * 3
    }

    fn fill_span(&mut self, y: u32, x0: u32, x1: u32, c: Rgb) {
        let (a, b) = (self.index(x0, y), self.index(x1, y));
        for p in self.data[a..b].chunks_exact_mut(3) {
            p.copy_from_slice(&c);
        }
    }

    /// Fills the polygon `pts` [px] (closed implicitly; any winding; self-intersections
    /// follow the non-zero rule) with `c`. Fewer than 3 points draw nothing.
    pub fn fill_polygon(&mut self, pts: &[Px], c: Rgb) {
        let mut spans = Vec::new();
        polygon_spans(self.width, self.height, pts, &mut spans);
        for (y, x0, x1) in spans {
            self.fill_span(y, x0, x1, c);
        }
    }

    /// Blends `c` with opacity `alpha` ∈ [0, 1] over the union of `polygons` [px]: every
    /// covered pixel is blended exactly once, even where polygons overlap.
    pub fn blend_polygons(&mut self, polygons: &[Vec<Px>], c: Rgb, alpha: f64) {
        let mut mask = vec![false; self.width as usize * self.height as usize];
        let mut spans = Vec::new();
        for poly in polygons {
            spans.clear();
            polygon_spans(self.width, self.height, poly, &mut spans);
            for &(y, x0, x1) in &spans {
                let row = y as usize * self.width as usize;
                mask[row + x0 as usize..row + x1 as usize].fill(true);
            }
        }
        for (i, p) in self.data.chunks_exact_mut(3).enumerate() {
            if mask[i] {
                p.copy_from_slice(&mix([p[0], p[1], p[2]], c, alpha));
            }
        }
    }

    /// Fills the disc of centre `center` [px] and radius `radius` [px] with `c`.
    pub fn fill_circle(&mut self, center: Px, radius: f64, c: Rgb) {
        self.ring(center, 0.0, radius, c);
    }

    /// Fills the annulus `inner <= distance <= outer` [px] around `center` [px] with `c`
    /// (an outlined circle; `inner = 0` gives a disc).
    pub fn ring(&mut self, center: Px, inner: f64, outer: f64, c: Rgb) {
        let [cx, cy] = center;
        if !(cx.is_finite() && cy.is_finite() && inner.is_finite() && outer.is_finite()) || outer <= 0.0 {
            return;
        }
        let (r2o, r2i) = (outer * outer, inner.max(0.0).powi(2));
        let (y0, y1) = (pixel_lo(cy - outer, self.height), pixel_hi(cy + outer, self.height));
        let (x0, x1) = (pixel_lo(cx - outer, self.width), pixel_hi(cx + outer, self.width));
        for y in y0..y1 {
            let dy = f64::from(y) + 0.5 - cy;
            for x in x0..x1 {
                let dx = f64::from(x) + 0.5 - cx;
                let d2 = dx * dx + dy * dy;
                if d2 <= r2o && d2 >= r2i {
                    self.set_pixel(x, y, c);
                }
            }
        }
    }

    /// Draws the polyline `pts` [px] with thickness `width` [px] in `c`: butt ends,
    /// round joins. A single point draws nothing.
    pub fn polyline(&mut self, pts: &[Px], width: f64, c: Rgb) {
        if !width.is_finite() || width <= 0.0 {
            return;
        }
        let h = width / 2.0;
        for (k, seg) in pts.windows(2).enumerate() {
            let ([ax, ay], [bx, by]) = (seg[0], seg[1]);
            let (dx, dy) = (bx - ax, by - ay);
            let len = dx.hypot(dy);
            if !(len.is_finite() && len > 0.0) {
                continue;
            }
            let (nx, ny) = (-dy / len * h, dx / len * h);
            self.fill_polygon(&[[ax + nx, ay + ny], [bx + nx, by + ny], [bx - nx, by - ny], [ax - nx, ay - ny]], c);
            if k > 0 && width >= 2.0 {
                self.fill_circle(seg[0], h, c);
            }
        }
    }

    /// Draws the polyline `pts` [px] as dashes of length `dash` [px] separated by gaps of
    /// length `gap` [px], measured along the line from its first point; thickness `width` [px].
    /// A non-positive or non-finite `dash` or `gap` draws it solid.
    pub fn dashed_polyline(&mut self, pts: &[Px], width: f64, dash: f64, gap: f64, c: Rgb) {
        if !(dash.is_finite() && gap.is_finite() && dash > 0.0 && gap > 0.0) {
            self.polyline(pts, width, c);
            return;
        }
        for piece in dash_pieces(pts, dash, gap) {
            self.polyline(&piece, width, c);
        }
    }

    /// Advance width of `s` drawn by [`Canvas::text`] at `scale` [px]: `6 · scale` per glyph
    /// (5 columns of ink and a 1-column gap, see [`crate::font`]), so drawing another string
    /// at `x + text_width` continues the line. The ink is one gap (`scale` px) narrower.
    /// Non-ASCII characters count as their [`font::substitute`]; `scale` 0 gives 0.
    pub fn text_width(s: &str, scale: u32) -> f64 {
        font::glyph_count(s) as f64 * f64::from(font::ADVANCE * scale.min(MAX_SIDE))
    }

    /// Draws `s` horizontally in the built-in 5×7 font ([`crate::font`]), each font unit a
    /// `scale × scale` block of `color` [px]. `y` is the **baseline** [px] (as in SVG): capitals
    /// cover the `7 · scale` pixel rows above it, descenders the `2 · scale` rows below. `x` [px]
    /// is where the ink starts, is centred or ends, per `anchor`. Positions are rounded to whole
    /// pixels; the text is clipped to the canvas; non-finite positions or `scale` 0 draw nothing.
    pub fn text(&mut self, x: f64, y: f64, s: &str, scale: u32, color: Rgb, anchor: Anchor) {
        let Some((start, base)) = text_origin(x, y, s, scale, anchor) else { return };
        let k = i64::from(scale.min(MAX_SIDE));
        let top = base - i64::from(font::ASCENT) * k;
        self.draw_glyphs(s, k, color, |u, v| (start + u, top + v));
    }

    /// Draws `s` rotated 90° counter-clockwise (reading bottom to top, like SVG's
    /// `rotate(-90)`), e.g. for a y-axis label. `x` is the **baseline** [px]: the glyphs' tops
    /// point left, capitals cover the `7 · scale` pixel columns left of `x` and descenders the
    /// `2 · scale` columns right of it. `y` [px] is where the text starts (its bottom end), is
    /// centred or ends (its top end), per `anchor`. Otherwise as [`Canvas::text`].
    pub fn text_vertical(&mut self, x: f64, y: f64, s: &str, scale: u32, color: Rgb, anchor: Anchor) {
        // Lay the text out horizontally with its anchor at `-y` and baseline at `x`, then rotate:
        // text-space pixel (u, v) is canvas pixel (x - ascent + v, y - u - 1) for the left anchor.
        let Some((start, base)) = text_origin(-y, x, s, scale, anchor) else { return };
        let k = i64::from(scale.min(MAX_SIDE));
        let left = base - i64::from(font::ASCENT) * k;
        self.draw_glyphs(s, k, color, |u, v| (left + v, -(start + u) - 1));
    }

    /// Fills every inked font unit of `s` at scale `k`: text-space pixel `(u, v)` (`u` along the
    /// text from the first inked column, `v` down from the glyph tops) is canvas pixel `map(u, v)`;
    /// each unit's `k × k` block is mapped by its corner pixels and filled, clipped to the canvas.
    fn draw_glyphs(&mut self, s: &str, k: i64, color: Rgb, map: impl Fn(i64, i64) -> (i64, i64)) {
        if k == 0 {
            return;
        }
        let advance = i64::from(font::ADVANCE) * k;
        for (n, g) in font::glyphs(s).enumerate() {
            let u0 = n as i64 * advance;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..font::GLYPH_WIDTH {
                    if (bits >> (font::GLYPH_WIDTH - 1 - col)) & 1 == 0 {
                        continue;
                    }
                    let (u, v) = (u0 + i64::from(col) * k, row as i64 * k);
                    let (a, b) = (map(u, v), map(u + k - 1, v + k - 1));
                    self.fill_rect_px(a.0.min(b.0), a.1.min(b.1), a.0.max(b.0), a.1.max(b.1), color);
                }
            }
        }
    }

    /// Fills the pixels `x0..=x1 × y0..=y1`, clipped to the canvas.
    fn fill_rect_px(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        let (w, h) = (i64::from(self.width), i64::from(self.height));
        let (x0, x1, y0, y1) = (x0.max(0), (x1 + 1).min(w), y0.max(0), (y1 + 1).min(h));
        if x0 >= x1 {
            return;
        }
        for y in y0..y1 {
            self.fill_span(y as u32, x0 as u32, x1 as u32, c);
        }
    }
}

/// Pixel column where the ink of `s` starts and the baseline row, for a horizontal text
/// anchored at `x` with baseline `y`; `None` when nothing would be drawn.
fn text_origin(x: f64, y: f64, s: &str, scale: u32, anchor: Anchor) -> Option<(i64, i64)> {
    if !(x.is_finite() && y.is_finite()) || scale == 0 || s.is_empty() {
        return None;
    }
    let ink = Canvas::text_width(s, scale) - f64::from(scale.min(MAX_SIDE));
    let left = match anchor {
        Anchor::Left => x,
        Anchor::Center => x - ink / 2.0,
        Anchor::Right => x - ink,
    };
    // Far off-canvas positions stay off-canvas without overflowing the integer arithmetic.
    let clamp = |v: f64| v.round().clamp(-1e15, 1e15) as i64;
    Some((clamp(left), clamp(y)))
}

/// Splits a polyline into its "on" pieces for a `dash`/`gap` pattern starting "on".
fn dash_pieces(pts: &[Px], dash: f64, gap: f64) -> Vec<Vec<Px>> {
    let period = dash + gap;
    let total: f64 = pts.windows(2).map(|s| (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1])).sum();
    if !total.is_finite() {
        return Vec::new();
    }
    if total / period > 100_000.0 {
        // Too fine a pattern to be visible: draw it solid.
        return vec![pts.to_vec()];
    }
    let mut out = Vec::new();
    let mut cur: Vec<Px> = Vec::new();
    let mut t = 0.0; // arclength at the start of the current segment
    for seg in pts.windows(2) {
        let ([ax, ay], [bx, by]) = (seg[0], seg[1]);
        let len = (bx - ax).hypot(by - ay);
        let at = |u: f64| {
            let f = if len > 0.0 { ((u - t) / len).clamp(0.0, 1.0) } else { 0.0 };
            [ax + (bx - ax) * f, ay + (by - ay) * f]
        };
        let end = t + len;
        // Dash k covers [k·period, k·period + dash).
        let mut k = (t / period).floor();
        loop {
            let (d0, d1) = (k * period, k * period + dash);
            if d0 >= end {
                break;
            }
            if d1 > t {
                if cur.is_empty() {
                    cur.push(at(d0.max(t)));
                }
                cur.push(at(d1.min(end)));
                if d1 <= end {
                    out.push(std::mem::take(&mut cur));
                }
            }
            k += 1.0;
        }
        t = end;
    }
    if cur.len() >= 2 {
        out.push(cur);
    }
    out
}

/// First pixel index whose centre is at or after `v`, clamped to `0..=n`.
fn pixel_lo(v: f64, n: u32) -> u32 {
    (v - 0.5).ceil().clamp(0.0, f64::from(n)) as u32
}

/// One past the last pixel index whose centre is at or before `v`, clamped to `0..=n`.
fn pixel_hi(v: f64, n: u32) -> u32 {
    ((v - 0.5).floor() + 1.0).clamp(0.0, f64::from(n)) as u32
}

/// Scanline fill of a polygon (non-zero rule): pushes `(y, x0, x1)` half-open pixel spans.
fn polygon_spans(width: u32, height: u32, pts: &[Px], out: &mut Vec<(u32, u32, u32)>) {
    if pts.len() < 3 || pts.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return;
    }
    let (mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in pts {
        ymin = ymin.min(p[1]);
        ymax = ymax.max(p[1]);
    }
    let (y0, y1) = (pixel_lo(ymin, height), pixel_hi(ymax, height));
    let mut xs: Vec<(f64, i32)> = Vec::new();
    for y in y0..y1 {
        let yc = f64::from(y) + 0.5;
        xs.clear();
        for (i, a) in pts.iter().enumerate() {
            let b = pts[(i + 1) % pts.len()];
            let (up, down) = (a[1] <= yc && yc < b[1], b[1] <= yc && yc < a[1]);
            if up || down {
                let x = a[0] + (yc - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                xs.push((x, if up { 1 } else { -1 }));
            }
        }
        xs.sort_by(|p, q| p.0.total_cmp(&q.0));
        let mut wind = 0;
        let mut start = 0.0;
        for &(x, d) in &xs {
            let was = wind;
            wind += d;
            if was == 0 && wind != 0 {
                start = x;
            } else if was != 0 && wind == 0 {
                let (a, b) = (pixel_lo(start, width), pixel_lo(x, width));
                if a < b {
                    out.push((y, a, b));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BG: Rgb = [0, 0, 0];
    const RED: Rgb = [255, 0, 0];

    #[test]
    fn square_fills_exactly_its_pixels() {
        let mut c = Canvas::new(10, 10, BG);
        c.fill_polygon(&[[2.0, 2.0], [5.0, 2.0], [5.0, 6.0], [2.0, 6.0]], RED);
        assert_eq!(c.count_color(RED), 12);
        assert_eq!(c.pixel(2, 2), Some(RED));
        assert_eq!(c.pixel(4, 5), Some(RED));
        assert_eq!(c.pixel(5, 5), Some(BG));
        assert_eq!(c.pixel(1, 2), Some(BG));
        // Reversed winding gives the same result.
        let mut d = Canvas::new(10, 10, BG);
        d.fill_polygon(&[[2.0, 6.0], [5.0, 6.0], [5.0, 2.0], [2.0, 2.0]], RED);
        assert_eq!(c, d);
    }

    #[test]
    fn bad_input_draws_nothing_and_does_not_panic() {
        let mut c = Canvas::new(0, 0, BG);
        assert_eq!((c.width(), c.height()), (1, 1));
        c.fill_polygon(&[[f64::NAN, 0.0], [1.0, 1.0], [0.0, 1.0]], RED);
        c.fill_polygon(&[[0.0, 0.0], [1.0, 1.0]], RED);
        c.polyline(&[[0.0, 0.0]], 3.0, RED);
        c.polyline(&[[0.0, 0.0], [f64::INFINITY, 0.0]], 3.0, RED);
        c.fill_circle([0.5, 0.5], f64::NAN, RED);
        assert_eq!(c.count_color(RED), 0);
        // A pattern too fine to see is drawn solid (and quickly).
        c.dashed_polyline(&[[-1e300, 0.5], [1e300, 0.5]], 1.0, 1e-300, 1e-300, RED);
        assert_eq!(c.count_color(RED), 1);
        // Far off-canvas shapes are clipped.
        let mut c = Canvas::new(4, 4, BG);
        c.fill_polygon(&[[-1e9, -1e9], [1e9, -1e9], [1e9, 1e9]], RED);
        assert!(c.count_color(RED) > 0);
        assert_eq!(Canvas::new(u32::MAX, 2, BG).width(), MAX_SIDE);
    }

    #[test]
    fn thick_line_and_dashes() {
        let mut c = Canvas::new(40, 10, BG);
        c.polyline(&[[0.0, 5.0], [40.0, 5.0]], 2.0, RED);
        assert_eq!(c.count_color(RED), 80);
        assert_eq!(c.pixel(10, 4), Some(RED));
        assert_eq!(c.pixel(10, 6), Some(BG));
        let mut d = Canvas::new(40, 10, BG);
        d.dashed_polyline(&[[0.0, 5.0], [20.0, 5.0], [40.0, 5.0]], 2.0, 5.0, 5.0, RED);
        // Dashes on [0,5), [10,15), [20,25), [30,35): half of the line.
        assert_eq!(d.count_color(RED), 40);
        assert_eq!(d.pixel(2, 4), Some(RED));
        assert_eq!(d.pixel(7, 4), Some(BG));
        assert_eq!(d.pixel(22, 4), Some(RED));
    }

    #[test]
    fn circle_ring_and_blend() {
        let mut c = Canvas::new(21, 21, BG);
        c.fill_circle([10.5, 10.5], 5.0, RED);
        assert_eq!(c.pixel(10, 10), Some(RED));
        assert_eq!(c.pixel(10, 5), Some(RED));
        assert_eq!(c.pixel(10, 4), Some(BG));
        let n = c.count_color(RED) as f64;
        assert!((n - std::f64::consts::PI * 25.0).abs() < 10.0);
        c.ring([10.5, 10.5], 2.0, 3.0, [0, 255, 0]);
        assert_eq!(c.pixel(10, 10), Some(RED));
        assert_eq!(c.pixel(12, 10), Some([0, 255, 0]));
        let sq = vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
        c.blend_polygons(&[sq.clone(), sq], [255, 255, 255], 0.5);
        // Overlapping polygons blend once.
        assert_eq!(c.pixel(1, 1), Some([128, 128, 128]));
    }

    /// Bounding box `[x0, y0, x1, y1]` (inclusive) of the pixels of colour `c`.
    fn bbox(c: &Canvas, col: Rgb) -> Option<[u32; 4]> {
        let mut b: Option<[u32; 4]> = None;
        for y in 0..c.height() {
            for x in 0..c.width() {
                if c.pixel(x, y) == Some(col) {
                    let e = b.get_or_insert([x, y, x, y]);
                    *e = [e[0].min(x), e[1].min(y), e[2].max(x), e[3].max(y)];
                }
            }
        }
        b
    }

    #[test]
    fn text_a_inks_its_cell_only() {
        for scale in [1, 2, 3] {
            let mut c = Canvas::new(60, 60, BG);
            c.text(10.0, 30.0, "A", scale, RED, Anchor::Left);
            // "A" has ink in all 5 columns and all 7 rows above the baseline (y = 30), none below.
            assert_eq!(bbox(&c, RED), Some([10, 30 - 7 * scale, 10 + 5 * scale - 1, 29]), "scale {scale}");
            // 18 of its 35 font units are inked, each a scale × scale block; nothing else changes.
            assert_eq!(c.count_color(RED), 18 * (scale * scale) as usize);
            assert_eq!(c.count_color(RED) + c.count_color(BG), 60 * 60);
        }
        // A descender goes below the baseline.
        let mut c = Canvas::new(40, 40, BG);
        c.text(5.0, 20.0, "g", 1, RED, Anchor::Left);
        assert_eq!(bbox(&c, RED).map(|b| b[3]), Some(21));
    }

    #[test]
    fn text_width_is_proportional_to_glyphs_and_scale() {
        assert_eq!(Canvas::text_width("", 2), 0.0);
        assert_eq!(Canvas::text_width("a", 1), 6.0);
        assert_eq!(Canvas::text_width("abcd", 1), 4.0 * Canvas::text_width("a", 1));
        assert_eq!(Canvas::text_width("abcd", 3), 3.0 * Canvas::text_width("abcd", 1));
        // A two-glyph substitute counts two.
        assert_eq!(Canvas::text_width("±", 1), Canvas::text_width("+-", 1));
        // The ink of n glyphs is one gap narrower than the advance.
        let mut c = Canvas::new(100, 20, BG);
        c.text(3.0, 12.0, "HHH", 2, RED, Anchor::Left);
        let b = bbox(&c, RED).unwrap();
        assert_eq!(f64::from(b[2] - b[0] + 1), Canvas::text_width("HHH", 2) - 2.0);
    }

    #[test]
    fn unknown_char_draws_a_question_mark() {
        let draw = |s: &str| {
            let mut c = Canvas::new(30, 20, BG);
            c.text(2.0, 12.0, s, 1, RED, Anchor::Left);
            c
        };
        let q = draw("?");
        assert!(q.count_color(RED) > 0);
        assert_eq!(draw("字"), q);
        assert_eq!(draw("\u{2603}"), q);
        assert_ne!(draw("A"), q);
        assert_eq!(draw("±"), draw("+-"));
        assert_eq!(draw("≤"), draw("<="));
    }

    #[test]
    fn anchors_place_the_ink() {
        let span = |anchor, x| {
            let mut c = Canvas::new(200, 20, BG);
            c.text(x, 12.0, "W1-", 2, RED, anchor);
            let b = bbox(&c, RED).unwrap();
            (b[0], b[2])
        };
        // Right: the last inked column is the pixel just left of x, so the ink ends at x.
        assert_eq!(span(Anchor::Right, 150.0).1, 149);
        assert_eq!(span(Anchor::Left, 150.0).0, 150);
        let ink = Canvas::text_width("W1-", 2) as u32 - 2;
        assert_eq!(span(Anchor::Right, 150.0).0, 150 - ink);
        // Center: equal ink on both sides of x.
        let (a, b) = span(Anchor::Center, 100.0);
        assert_eq!(100 - a, b + 1 - 100);
    }

    #[test]
    fn vertical_text_is_the_rotated_horizontal_text() {
        let s = "Ag";
        let mut h = Canvas::new(40, 40, BG);
        h.text(5.0, 20.0, s, 2, RED, Anchor::Left);
        let mut v = Canvas::new(40, 40, BG);
        v.text_vertical(20.0, 35.0, s, 2, RED, Anchor::Left);
        assert_eq!(v.count_color(RED), h.count_color(RED));
        // Rotating 90° counter-clockwise: horizontal (5 + u, 20 - a) is vertical (20 - a, 34 - u).
        for y in 0..40 {
            for x in 0..40 {
                if h.pixel(x, y) == Some(RED) {
                    let (u, a) = (x - 5, 20 - y as i64);
                    assert_eq!(v.pixel((20 - a) as u32, 34 - u), Some(RED), "({x}, {y})");
                }
            }
        }
        // Glyph tops point left of the baseline; the text starts at y and runs up.
        let b = bbox(&v, RED).unwrap();
        assert_eq!((b[0], b[3]), (20 - 14, 34));
        let mut r = Canvas::new(40, 40, BG);
        r.text_vertical(20.0, 5.0, s, 2, RED, Anchor::Right);
        assert_eq!(bbox(&r, RED).unwrap()[1], 5);
    }

    #[test]
    fn text_is_clipped_and_bad_input_is_ignored() {
        let mut c = Canvas::new(10, 10, BG);
        c.text(-3.0, 5.0, "MMMMMMMM", 3, RED, Anchor::Left);
        assert!(c.count_color(RED) > 0);
        let mut d = Canvas::new(10, 10, BG);
        d.text(f64::NAN, 5.0, "A", 1, RED, Anchor::Left);
        d.text(1.0, f64::INFINITY, "A", 1, RED, Anchor::Center);
        d.text(1e300, 5.0, "A", 1, RED, Anchor::Right);
        d.text(1.0, 8.0, "A", 0, RED, Anchor::Left);
        d.text_vertical(-1e300, 5.0, "A", u32::MAX, RED, Anchor::Left);
        assert_eq!(d.count_color(RED), 0);
    }
}
