//! The AMX-INT8 path of the Gram product, for x86-64 CPUs with Intel AMX (Sapphire Rapids
//! and later) under Linux.
//!
//! **Why integers.** An AMX tile multiply does 16 × 16 × 64 int8 multiply-adds in 16 cycles,
//! about 40 times the f32 FMA rate of AVX-512 on the same core (measured: 2.9 T int8 MAC/s
//! against 73 G f32 MAC/s). Each row is therefore written in 24-bit fixed point and cut into
//! three signed 8-bit digits, and the Gram matrix is assembled from digit products, which the
//! tiles add up **exactly** in int32.
//!
//! - Row `i` with `s_i = max_k |x_ik|` becomes `Q_ik = round(x_ik · M / s_i)`, `M = 127 · 2¹⁶`,
//!   so `|x_ik − Q_ik · s_i / M| ≤ s_i / (2M) ≈ 6·10⁻⁸ · s_i`: the rounding error of the row's
//!   largest element in f32.
//! - `Q = 2¹⁶·D₀ + 2⁸·D₁ + D₂` with every digit in `[−128, 127]`.
//! - `Q_i·Q_j = Σ_{a,b} 2^{8(4−a−b)} D_a·D_b`. The terms with `a + b ≤ 2` are kept: six tile
//!   products into three int32 accumulators `C_s = Σ_{a+b=s} D_a·D_bᵀ`. The dropped ones are
//!   below `2⁻²³ · s_i s_j` per element, the size of the quantisation error.
//! - `G_ij = (w_i w_j) · ((2¹⁶ C₀ + 2⁸ C₁) + C₂)` in f32, with `w_i = 2⁸ s_i / M`.
//!
//! So the result has f32-grade accuracy but is **not** bit-identical to the f32 paths. It is
//! deterministic, and exact duplicates still meet at distance exactly 0: their integer sums
//! are equal, so `G_ij` is bit-identical to the norms, which [`squared_norms`] computes from
//! the same digits with the same formula.
//!
//! The int32 sums stay exact while `3 · 128² · d < 2³¹`, so the path takes `d ≤` [`MAX_DIM`].
//!
//! Layout. The digit planes are kept row-major (a tile of A is 16 rows × 64 bytes read in
//! place). The column panels of one block are packed into the tiles' VNNI layout: row `r` of
//! a B tile holds, for each of its 16 columns, the four bytes `4r..4r+4` of that column's
//! point, i.e. a 32-bit transpose. Per output tile and 64-wide step of `k`: three A loads,
//! three B loads and six tile multiplies (about 77% of the multiply rate when the data is in
//! cache, measured).
//!
//! The OS must let the process use the tile data state. [`available`] asks once with
//! `arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)`, the only system call of this crate
//! (it changes no file or process, only what this process may keep in its registers).

use std::arch::asm;
use std::sync::OnceLock;

/// The largest dimension the path takes (the int32 accumulators must not wrap).
pub(crate) const MAX_DIM: usize = 40_000;

/// The fixed-point scale: `|Q| ≤ M` keeps the top digit within `[−127, 127]`.
const M: f32 = 127.0 * 65536.0;
/// Tile edge: 16 rows, 16 int32 columns.
const T: usize = 16;
/// Bytes of `k` per tile row.
const KB: usize = 64;
/// Column panels per packed block (3 digits × 16 panels × d bytes × 16 stay in L2).
const JB: usize = 16;

/// One 64-byte, cache-line-aligned row of a tile (tile loads need it: misaligned rows made
/// them three times slower, measured).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Line([i8; KB]);

const ZERO: Line = Line([0; KB]);

/// Whether this CPU has AMX-TILE and AMX-INT8 and the OS granted the tile data state.
pub(crate) fn available() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        let ext = std::arch::x86_64::__cpuid_count(7, 0);
        let (tile, int8) = (ext.edx >> 24 & 1 == 1, ext.edx >> 25 & 1 == 1);
        tile && int8 && request_tile_data()
    })
}

#[cfg(target_os = "linux")]
fn request_tile_data() -> bool {
    const ARCH_REQ_XCOMP_PERM: libc::c_long = 0x1023;
    const XFEATURE_XTILEDATA: libc::c_long = 18;
    // SAFETY: this request only widens the set of register states the kernel saves for this
    // process; it reads and writes no memory of ours.
    unsafe { libc::syscall(libc::SYS_arch_prctl, ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA) == 0 }
}

#[cfg(not(target_os = "linux"))]
fn request_tile_data() -> bool {
    false
}

/// The quantised rows and reused buffers of the path.
#[derive(Clone, Debug, Default)]
pub(crate) struct AmxScratch {
    /// Digit planes `D₀, D₁, D₂`: plane `a`, row `i`, step `kb` at `(a·n_pad + i)·nkb + kb`.
    planes: Vec<Line>,
    /// `w_i = 2⁸ s_i / M`, zero for padding rows.
    w: Vec<f32>,
    /// The packed B panels of one column block.
    block: Vec<Line>,
    /// One row of `Q` (f32 → i32 before the digits are cut).
    q: Vec<i32>,
    /// `(n_pad, nkb)` of the quantised matrix.
    shape: (usize, usize),
}

impl AmxScratch {
    /// Quantises `x` (n × d, row-major) into the digit planes.
    ///
    /// # Safety
    /// The CPU must have AVX-512F/BW (every AMX CPU has; the loops are compiled for it).
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq")]
    unsafe fn quantise(&mut self, x: &[f32], n: usize, d: usize) {
        use std::arch::x86_64::*;
        let n_pad = n.div_ceil(T) * T;
        let nkb = d.div_ceil(KB);
        self.shape = (n_pad, nkb);
        // Every line is written below, so the planes are not cleared first.
        self.planes.resize(3 * n_pad * nkb, ZERO);
        self.w.clear();
        self.w.resize(n_pad, 0.0);
        self.q.resize(nkb * KB, 0);
        for i in 0..n_pad {
            let row = if i < n { &x[i * d..(i + 1) * d] } else { &[][..] };
            let s = row.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            if s == 0.0 {
                for a in 0..3 {
                    self.planes[(a * n_pad + i) * nkb..(a * n_pad + i + 1) * nkb].fill(ZERO);
                }
                continue;
            }
            self.w[i] = 256.0 * s / M;
            let inv = M / s;
            let q = &mut self.q[..d];
            if inv.is_finite() {
                let (vinv, lo, hi) = (_mm512_set1_ps(inv), _mm512_set1_epi32(-(M as i32)), _mm512_set1_epi32(M as i32));
                for (q, v) in q.chunks_mut(16).zip(row.chunks(16)) {
                    let mask = (1u32 << v.len()).wrapping_sub(1) as u16;
                    // SAFETY: the masked load and store touch only the `v.len()` valid lanes.
                    unsafe {
                        // Round to nearest even (the default MXCSR mode), then clamp.
                        let r = _mm512_cvtps_epi32(_mm512_mul_ps(_mm512_maskz_loadu_ps(mask, v.as_ptr()), vinv));
                        _mm512_mask_storeu_epi32(q.as_mut_ptr(), mask, _mm512_min_epi32(_mm512_max_epi32(r, lo), hi));
                    }
                }
            } else {
                // A subnormal row maximum: scale in f64, where `M / s` is finite.
                let inv = f64::from(M) / f64::from(s);
                for (q, &v) in q.iter_mut().zip(row) {
                    *q = (f64::from(v) * inv).round_ties_even().clamp(-f64::from(M), f64::from(M)) as i32;
                }
            }
            for (kb, chunk) in self.q.chunks_exact(KB).enumerate() {
                let mut dig = [ZERO; 3];
                for (t, &q) in chunk.iter().enumerate() {
                    let d2 = q as i8;
                    let q1 = (q - i32::from(d2)) >> 8;
                    let d1 = q1 as i8;
                    dig[0].0[t] = ((q1 - i32::from(d1)) >> 8) as i8;
                    dig[1].0[t] = d1;
                    dig[2].0[t] = d2;
                }
                for (a, line) in dig.into_iter().enumerate() {
                    self.planes[(a * n_pad + i) * nkb + kb] = line;
                }
            }
            // The padding past `d` must stay zero for the next row.
            self.q[d..].fill(0);
        }
    }

    /// The digit line of plane `a`, row `i`, step `kb`.
    fn line(&self, a: usize, i: usize, kb: usize) -> &Line {
        let (n_pad, nkb) = self.shape;
        &self.planes[(a * n_pad + i) * nkb + kb]
    }

    /// `‖x_i‖²` from the digits, exactly as the tiles produce `G_ii`.
    ///
    /// # Safety
    /// As [`Self::quantise`].
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq")]
    unsafe fn norms(&self, n: usize, out: &mut [f32]) {
        let (_, nkb) = self.shape;
        for (i, nu) in out[..n].iter_mut().enumerate() {
            let mut c = [0i32; 3];
            for kb in 0..nkb {
                let [d0, d1, d2] = [0, 1, 2].map(|a| &self.line(a, i, kb).0);
                for t in 0..KB {
                    let (a0, a1, a2) = (i32::from(d0[t]), i32::from(d1[t]), i32::from(d2[t]));
                    c[0] += a0 * a0;
                    c[1] += 2 * a0 * a1;
                    c[2] += 2 * a0 * a2 + a1 * a1;
                }
            }
            *nu = gram_value(self.w[i], self.w[i], c);
        }
    }

    /// Packs column panels `jb..jb_end` into `block` in the VNNI layout: panel `p`, plane `a`,
    /// step `kb` is one 16-line tile at `((p·3 + a)·nkb + kb)·16`, with line `r`, bytes
    /// `4c..4c+4` = bytes `4r..4r+4` of line `kb` of point `16p + c`.
    ///
    /// # Safety
    /// As [`Self::quantise`].
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq")]
    unsafe fn pack(&mut self, jb: usize, jb_end: usize) {
        let (n_pad, nkb) = self.shape;
        let need = (jb_end - jb) * 3 * nkb * T;
        self.block.resize(need.max(self.block.len()), ZERO);
        for p in jb..jb_end {
            for a in 0..3 {
                for kb in 0..nkb {
                    let base = (((p - jb) * 3 + a) * nkb + kb) * T;
                    for c in 0..T {
                        let src = &self.planes[(a * n_pad + p * T + c) * nkb + kb].0;
                        for r in 0..T {
                            self.block[base + r].0[4 * c..4 * c + 4].copy_from_slice(&src[4 * r..4 * r + 4]);
                        }
                    }
                }
            }
        }
    }
}

/// `G_ij` from the three digit sums (the one formula both the tiles and the norms use).
#[inline(always)]
fn gram_value(wi: f32, wj: f32, c: [i32; 3]) -> f32 {
    (wi * wj) * ((c[0] as f32 * 65536.0 + c[1] as f32 * 256.0) + c[2] as f32)
}

/// Squared norms `ν_i`, bit-identical to the diagonal [`gram_upper_into`] produces.
pub(crate) fn squared_norms(x: &[f32], n: usize, d: usize, scratch: &mut AmxScratch, out: &mut [f32]) {
    assert!(available() && d <= MAX_DIM, "amx::squared_norms: path not available");
    // SAFETY: AMX CPUs have AVX-512F/BW/VL/DQ (checked through `available`).
    unsafe {
        scratch.quantise(x, n, d);
        scratch.norms(n, out);
    }
}

/// The tile configuration: palette 1, all eight tiles 16 rows × 64 bytes.
#[repr(C, align(64))]
struct TileConfig {
    palette: u8,
    start_row: u8,
    reserved: [u8; 14],
    colsb: [u16; 16],
    rows: [u8; 16],
}

/// Loads the tile configuration on this thread and releases the tiles when dropped.
struct Tiles;

impl Tiles {
    fn configure() -> Self {
        let mut cfg = TileConfig { palette: 1, start_row: 0, reserved: [0; 14], colsb: [0; 16], rows: [0; 16] };
        cfg.colsb[..8].fill(KB as u16);
        cfg.rows[..8].fill(T as u8);
        // SAFETY: `available()` was checked by the caller; the configuration is valid for
        // palette 1 (8 tiles of at most 16 rows × 64 bytes).
        unsafe { asm!("ldtilecfg [{0}]", in(reg) &cfg, options(nostack, readonly)) };
        Self
    }
}

impl Drop for Tiles {
    fn drop(&mut self) {
        // SAFETY: releases the tile state this thread configured.
        unsafe { asm!("tilerelease", options(nostack, nomem)) };
    }
}

/// One 16 × 16 output tile: the three digit sums of rows `a[..]` against the packed panel `b`.
///
/// # Safety
/// Tiles must be configured on this thread. `a[s]` must point at `nkb` lines per row of 16
/// rows spaced `stride` bytes apart, `b` at the panel's `3·nkb` packed tiles, all 64-byte
/// aligned.
#[inline(always)]
unsafe fn tile(a: [*const Line; 3], stride: usize, b: *const Line, nkb: usize, c: &mut [[i32; T * T]; 3]) {
    // SAFETY (whole body): the pointer ranges are the caller's contract; only tile registers
    // and the memory named here are touched.
    unsafe {
        asm!("tilezero tmm0", "tilezero tmm1", "tilezero tmm2", options(nostack, nomem));
        for kb in 0..nkb {
            let (b0, b1, b2) = (b.add(kb * T), b.add((nkb + kb) * T), b.add((2 * nkb + kb) * T));
            asm!(
                "tileloadd tmm3, [{a0} + {s}*1]",
                "tileloadd tmm4, [{a1} + {s}*1]",
                "tileloadd tmm5, [{a2} + {s}*1]",
                "tileloadd tmm6, [{b0} + {l}*1]",
                "tdpbssd tmm0, tmm3, tmm6", // C₀ += D₀·D₀
                "tdpbssd tmm1, tmm4, tmm6", // C₁ += D₁·D₀
                "tdpbssd tmm2, tmm5, tmm6", // C₂ += D₂·D₀
                "tileloadd tmm7, [{b1} + {l}*1]",
                "tdpbssd tmm1, tmm3, tmm7", // C₁ += D₀·D₁
                "tdpbssd tmm2, tmm4, tmm7", // C₂ += D₁·D₁
                "tileloadd tmm6, [{b2} + {l}*1]",
                "tdpbssd tmm2, tmm3, tmm6", // C₂ += D₀·D₂
                a0 = in(reg) a[0].add(kb),
                a1 = in(reg) a[1].add(kb),
                a2 = in(reg) a[2].add(kb),
                b0 = in(reg) b0,
                b1 = in(reg) b1,
                b2 = in(reg) b2,
                s = in(reg) stride,
                l = in(reg) KB,
                options(nostack, readonly),
            );
        }
        let out = c.as_mut_ptr();
        asm!(
            "tilestored [{c0} + {l}*1], tmm0",
            "tilestored [{c1} + {l}*1], tmm1",
            "tilestored [{c2} + {l}*1], tmm2",
            c0 = in(reg) out,
            c1 = in(reg) out.add(1),
            c2 = in(reg) out.add(2),
            l = in(reg) KB,
            options(nostack),
        );
    }
}

/// Writes one output tile: `G_ij` by [`gram_value`], or with `norms = Some((ν_rows, ν_cols))`
/// the squared distance `max(0, (ν_i + ν_j) − 2 G_ij)` exactly as
/// [`crate::gram::to_squared_distances`] computes it (diagonal not zeroed), into the
/// `rows × cols` corner of `out` (row stride `ldc`).
///
/// # Safety
/// The CPU must have AVX-512F (the loops are compiled for it).
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq")]
#[allow(clippy::too_many_arguments)] // One tile's operands, each named.
unsafe fn store(
    c: &[[i32; T * T]; 3],
    wi: &[f32],
    wj: &[f32],
    norms: Option<(&[f32], &[f32])>,
    out: &mut [f32],
    ldc: usize,
    rows: usize,
    cols: usize,
) {
    for r in 0..rows {
        let dst = &mut out[r * ldc..r * ldc + cols];
        let k = r * T;
        let g = std::array::from_fn::<f32, T, _>(|col| gram_value(wi[r], wj[col], [c[0][k + col], c[1][k + col], c[2][k + col]]));
        match norms {
            None => dst.copy_from_slice(&g[..cols]),
            Some((ni, nj)) => {
                for ((v, &g), &nj) in dst.iter_mut().zip(&g).zip(nj) {
                    let s = ni[r] + nj - 2.0 * g;
                    *v = if s > 0.0 { s } else { 0.0 };
                }
            }
        }
    }
}

/// The AMX body of [`crate::gram::gram_upper_into`]: the upper triangle of `G = X·Xᵀ` (tiles
/// that straddle the diagonal also get their lower values), optionally turned into squared
/// distances tile by tile with `norms` from [`squared_norms`] on the same `x`.
///
/// With `quantised = true` the scratch already holds `x`'s digits (from [`squared_norms`]).
pub(crate) fn gram_upper_into(
    x: &[f32],
    n: usize,
    d: usize,
    out: &mut [f32],
    scratch: &mut AmxScratch,
    norms: Option<&[f32]>,
    quantised: bool,
) {
    assert!(available() && d <= MAX_DIM, "amx::gram_upper_into: path not available");
    if !quantised {
        // SAFETY: as in `squared_norms`.
        unsafe { scratch.quantise(x, n, d) };
    }
    let (n_pad, nkb) = scratch.shape;
    let panels = n_pad / T;
    let stride = nkb * KB;
    let mut c = Box::new([[0i32; T * T]; 3]);
    let _tiles = Tiles::configure();
    for jb in (0..panels).step_by(JB) {
        let jb_end = (jb + JB).min(panels);
        // SAFETY: as in `squared_norms`.
        unsafe { scratch.pack(jb, jb_end) };
        for ip in 0..jb_end {
            let i0 = ip * T;
            let rows = T.min(n - i0);
            let a = [0, 1, 2].map(|s| scratch.line(s, i0, 0) as *const Line);
            for jp in jb.max(ip)..jb_end {
                let j0 = jp * T;
                let cols = T.min(n - j0);
                let b = &scratch.block[(jp - jb) * 3 * nkb * T..(jp - jb + 1) * 3 * nkb * T];
                // SAFETY: tiles are configured above; rows i0..i0+16 of each plane exist
                // (n_pad rows) with `nkb` aligned lines each, and `b` holds the panel's
                // 3·nkb packed tiles.
                // SAFETY (both calls): the tile contract above; the CPU has AVX-512 (AMX CPUs
                // do).
                unsafe {
                    tile(a, stride, b.as_ptr(), nkb, &mut c);
                    store(
                        &c,
                        &scratch.w[i0..i0 + T],
                        &scratch.w[j0..j0 + T],
                        norms.map(|nu| (&nu[i0..i0 + rows], &nu[j0..j0 + cols])),
                        &mut out[i0 * n + j0..],
                        n,
                        rows,
                        cols,
                    );
                }
                if norms.is_some() {
                    for i in (i0..i0 + rows).filter(|i| (j0..j0 + cols).contains(i)) {
                        out[i * n + i] = 0.0;
                    }
                }
            }
        }
    }
}
