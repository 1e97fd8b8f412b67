//! Image encoders: PNG stills and animated GIFs, to bytes in memory.

use crate::canvas::{Canvas, Rgb};
use crate::render::Theme;
use std::collections::HashMap;
use std::fmt;

/// Why an image could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VizError {
    /// A GIF frame's size differs from the first frame's: `(width, height)` [px].
    FrameSize {
        /// Size of the first frame [px].
        expected: (u32, u32),
        /// Size of the offending frame [px].
        got: (u32, u32),
    },
    /// [`GifBuilder::finish`] was called without any frame.
    NoFrames,
    /// The encoder failed (message from the encoder crate).
    Encode(String),
}

impl fmt::Display for VizError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::FrameSize { expected, got } => write!(f, "frame is {}x{} px, expected {}x{} px", got.0, got.1, expected.0, expected.1),
            Self::NoFrames => write!(f, "no frames"),
            Self::Encode(m) => write!(f, "encoder: {m}"),
        }
    }
}

impl std::error::Error for VizError {}

fn try_png(c: &Canvas) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, c.width(), c.height());
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header()?;
        w.write_image_data(c.data())?;
        w.finish()?;
    }
    Ok(out)
}

/// The canvas as a PNG file (RGB, 8 bits per channel). A canvas always has a valid size,
/// so this cannot fail in practice; should the encoder fail anyway, the result is empty.
pub fn encode_png(canvas: &Canvas) -> Vec<u8> {
    try_png(canvas).unwrap_or_default()
}

/// A 256-colour palette: `first` colours (deduplicated, at most 256), then a 6×6×6 colour
/// cube, then a grey ramp, until 256 entries.
pub fn palette_with(first: &[Rgb]) -> Vec<Rgb> {
    let mut p: Vec<Rgb> = Vec::with_capacity(256);
    let add = |c: Rgb, p: &mut Vec<Rgb>| {
        if p.len() < 256 && !p.contains(&c) {
            p.push(c);
        }
    };
    for &c in first {
        add(c, &mut p);
    }
    for r in 0..6u8 {
        for g in 0..6u8 {
            for b in 0..6u8 {
                add([r * 51, g * 51, b * 51], &mut p);
            }
        }
    }
    for k in 0..=255u8 {
        add([k, k, k], &mut p);
    }
    p
}

/// The default GIF palette: [`Theme::DEFAULT`]'s colours exactly, then a colour cube.
pub fn default_palette() -> Vec<Rgb> {
    palette_with(&Theme::DEFAULT.colors())
}

/// Builds an animated GIF (looping forever) from same-size frames, with a fixed palette:
/// palette colours are kept exactly, any other colour becomes its nearest palette entry.
pub struct GifBuilder {
    palette: Vec<Rgb>,
    cache: HashMap<Rgb, u8>,
    encoder: Option<gif::Encoder<Vec<u8>>>,
    size: Option<(u32, u32)>,
    frames: usize,
    indices: Vec<u8>,
}

impl fmt::Debug for GifBuilder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("GifBuilder").field("size", &self.size).field("frames", &self.frames).finish_non_exhaustive()
    }
}

impl Default for GifBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl GifBuilder {
    /// A builder with [`default_palette`].
    pub fn new() -> Self {
        Self::with_palette(&default_palette())
    }

    /// A builder with the given palette (1 to 256 colours used; an empty palette becomes
    /// [`default_palette`], extra colours are dropped).
    pub fn with_palette(palette: &[Rgb]) -> Self {
        let mut palette: Vec<Rgb> = palette.iter().copied().take(256).collect();
        if palette.is_empty() {
            palette = default_palette();
        }
        Self { palette, cache: HashMap::new(), encoder: None, size: None, frames: 0, indices: Vec::new() }
    }

    /// Number of frames pushed so far.
    pub fn frame_count(&self) -> usize {
        self.frames
    }

    /// Size `(width, height)` [px] of the animation, fixed by the first frame.
    pub fn size(&self) -> Option<(u32, u32)> {
        self.size
    }

    fn index_of(&mut self, c: Rgb) -> u8 {
        if let Some(&i) = self.cache.get(&c) {
            return i;
        }
        let d = |p: &Rgb| (0..3).map(|k| (i32::from(p[k]) - i32::from(c[k])).pow(2)).sum::<i32>();
        let i = self.palette.iter().enumerate().min_by_key(|(_, p)| d(p)).map_or(0, |(i, _)| i as u8);
        self.cache.insert(c, i);
        i
    }

    /// Appends `frame`, shown for `delay_ms` [ms] (GIF stores centiseconds: rounded, at
    /// most 655.35 s). Errors if its size differs from the first frame's.
    pub fn push(&mut self, frame: &Canvas, delay_ms: u32) -> Result<(), VizError> {
        let got = (frame.width(), frame.height());
        let gif_err = |e: gif::EncodingError| VizError::Encode(e.to_string());
        if let Some(expected) = self.size {
            if expected != got {
                return Err(VizError::FrameSize { expected, got });
            }
        } else {
            let (w, h) = (u16::try_from(got.0), u16::try_from(got.1));
            let (Ok(w), Ok(h)) = (w, h) else { return Err(VizError::Encode("frame larger than 65535 px".into())) };
            let flat: Vec<u8> = self.palette.iter().flatten().copied().collect();
            let mut enc = gif::Encoder::new(Vec::new(), w, h, &flat).map_err(gif_err)?;
            enc.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
            self.encoder = Some(enc);
            self.size = Some(got);
        }
        let mut idx = std::mem::take(&mut self.indices);
        idx.clear();
        let mut last: Option<(Rgb, u8)> = None;
        for p in frame.data().chunks_exact(3) {
            let c = [p[0], p[1], p[2]];
            let i = match last {
                Some((lc, li)) if lc == c => li,
                _ => {
                    let i = self.index_of(c);
                    last = Some((c, i));
                    i
                }
            };
            idx.push(i);
        }
        let delay = (f64::from(delay_ms) / 10.0).round().min(f64::from(u16::MAX)) as u16;
        let gframe = gif::Frame {
            delay,
            width: got.0 as u16,
            height: got.1 as u16,
            buffer: std::borrow::Cow::Borrowed(&idx),
            ..gif::Frame::default()
        };
        let res = match self.encoder.as_mut() {
            Some(enc) => enc.write_frame(&gframe).map_err(gif_err),
            None => Err(VizError::Encode("encoder missing".into())),
        };
        self.indices = idx;
        res?;
        self.frames += 1;
        Ok(())
    }

    /// The finished GIF file. Errors if no frame was pushed.
    pub fn finish(mut self) -> Result<Vec<u8>, VizError> {
        let enc = self.encoder.take().ok_or(VizError::NoFrames)?;
        enc.into_inner().map_err(|e| VizError::Encode(e.to_string()))
    }
}

/// Convenience: an animated GIF of `frames`, each shown `delay_ms` [ms], default palette.
pub fn encode_gif(frames: &[Canvas], delay_ms: u32) -> Result<Vec<u8>, VizError> {
    let mut b = GifBuilder::new();
    for f in frames {
        b.push(f, delay_ms)?;
    }
    b.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trips() {
        let mut c = Canvas::new(17, 9, [1, 2, 3]);
        c.set_pixel(16, 8, [200, 100, 50]);
        let bytes = encode_png(&c);
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (17, 9));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(&buf[..info.buffer_size()], c.data());
    }

    #[test]
    fn gif_has_all_frames_and_exact_palette_colours() {
        let theme = Theme::DEFAULT;
        let mut b = GifBuilder::new();
        for k in 0..5u32 {
            let mut c = Canvas::new(20, 10, theme.background);
            c.set_pixel(k, 3, theme.ego);
            c.set_pixel(k, 4, [1, 254, 3]); // off-palette: nearest entry
            b.push(&c, 100).unwrap();
        }
        assert_eq!(b.frame_count(), 5);
        assert!(matches!(b.push(&Canvas::new(3, 3, theme.road), 100), Err(VizError::FrameSize { .. })));
        let bytes = b.finish().unwrap();
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        let mut d = opts.read_info(std::io::Cursor::new(bytes)).unwrap();
        let mut n = 0;
        while let Some(f) = d.read_next_frame().unwrap() {
            assert_eq!((f.width, f.height, f.delay), (20, 10, 10));
            let px = |x: usize, y: usize| {
                let i = (y * 20 + x) * 4;
                [f.buffer[i], f.buffer[i + 1], f.buffer[i + 2]]
            };
            assert_eq!(px(n, 3), theme.ego);
            assert_eq!(px(n + 1, 3), theme.background);
            assert_eq!(px(n, 4), [0, 255, 0]);
            n += 1;
        }
        assert_eq!(n, 5);
        assert_eq!(GifBuilder::new().finish(), Err(VizError::NoFrames));
        assert_eq!(encode_gif(&[Canvas::new(2, 2, theme.road)], 40).map(|v| v.is_empty()), Ok(false));
    }
}
