//! An RGB8 raster with simple, aliased but clean drawing primitives.
//!
//! Coordinates are in pixels, `x` to the right and `y` down; pixel `(i, j)` covers
//! `[i, i+1) × [j, j+1)`, and a shape covers a pixel when it contains the pixel's centre
//! `(i + 0.5, j + 0.5)`. Shapes may extend past the border (they are clipped); points that
//! are not finite make the shape be skipped, never a panic.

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
}
