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
//! - `G_ij = (w_i w_j) · ((2⁻²⁴ C₀ + 2⁻³² C₁) + 2⁻⁴⁰ C₂)` in f32, with `w_i = 2²⁸ s_i / M`
//!   (the powers of two are exact; they keep `w_i w_j` normal down to `s ≈ 3·10⁻²¹`, about
//!   where the f32 paths' squares go subnormal too).
//!
//! So the result is **not** bit-identical to the f32 paths, and it is usually nearer the exact
//! value: only the quantisation and the final f32 operations round, where an f32 dot product
//! rounds at every addition (on real DDPG-S embeddings the largest squared-distance errors were
//! 3 to 8 times smaller; `bench/README.md`). It is deterministic, and exact duplicates still
//! meet at distance exactly 0: their integer sums are equal, so `G_ij` is bit-identical to the
//! norms, which [`squared_norms`] computes from the same digits with the same formula.
//!
//! The int32 sums stay exact while `3 · 128² · d < 2³¹`, so the path takes `d ≤` [`MAX_DIM`].
//!
//! Layout. The digits are stored by row panel in the tiles' A layout: for each panel of 16
//! rows, digit and 64-wide step of `k`, one contiguous 1 KB tile (16 rows × 64 bytes). The
//! column panels of one block are packed into the B (VNNI) layout: row `r` of a B tile holds,
//! for each of its 16 columns, the bytes `4r..4r+4` of that column's point, i.e. the A tile
//! transposed as 16 × 16 32-bit words. Per output tile and step of `k`: three A loads, three
//! B loads and six tile multiplies, into three accumulators (all eight tile registers).
//! (Its measured share of the multiply rate is in `bench/README.md`.)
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

/// Whether this CPU has AMX-TILE, AMX-INT8 and AVX-512 (F, BW, VL, DQ) and the OS granted the
/// tile data state. If the OS refuses it (an old kernel, a seccomp filter, a tool like
/// valgrind), selections run on AVX-512 instead, and may differ from this machine's AMX
/// selections in the last bits.
pub(crate) fn available() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        let ext = std::arch::x86_64::__cpuid_count(7, 0);
        let (tile, int8) = (ext.edx >> 24 & 1 == 1, ext.edx >> 25 & 1 == 1);
        // The quantisation, packing and epilogue run on AVX-512 (every AMX CPU has it, but a
        // VM or kernel may mask it; the macro also checks that the OS saves zmm state).
        let avx512 = std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512dq");
        tile && int8 && avx512 && request_tile_data()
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
    /// Digits `D₀, D₁, D₂` by row panel, in the tile layout of A: panel `p = i / 16`, digit
    /// `a`, step `kb` is one contiguous 16-line tile at `((p·3 + a)·nkb + kb)·16`, line `i % 16`.
    planes: Vec<Line>,
    /// `w_i = 2²⁸ s_i / M`, zero for padding rows.
    w: Vec<f32>,
    /// The packed B panels of one column block.
    block: Vec<Line>,
    /// One row of `Q` (f32 → i32 before the digits are cut).
    q: Vec<i32>,
    /// `(n_pad, nkb)` of the quantised matrix.
    shape: (usize, usize),
    /// The squared norms padded with zeros to `n_pad` (for the distance epilogue).
    norms_pad: Vec<f32>,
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
        // Cleared: the digits are cut from all `nkb·64` entries, and those past `d` must be 0.
        self.q.clear();
        self.q.resize(nkb * KB, 0);
        for i in 0..n_pad {
            let row = if i < n { &x[i * d..(i + 1) * d] } else { &[][..] };
            let s = row.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            if s == 0.0 {
                for a in 0..3 {
                    for kb in 0..nkb {
                        let at = self.index(a, i, kb);
                        self.planes[at] = ZERO;
                    }
                }
                continue;
            }
            self.w[i] = W_SCALE * s / M;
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
                // A row maximum so small (below M / f32::MAX ≈ 2.4e-32) that `M / s` overflows
                // in f32: scale in f64.
                let inv = f64::from(M) / f64::from(s);
                for (q, &v) in q.iter_mut().zip(row) {
                    *q = (f64::from(v) * inv).round_ties_even().clamp(-f64::from(M), f64::from(M)) as i32;
                }
            }
            // Q = 2¹⁶·D₀ + 2⁸·D₁ + D₂ with signed digits: D₂ is the sign-extended low byte, and
            // so on up (16 lanes at a time; `vpmovdb` keeps each lane's low byte).
            let lo_byte = |v: __m512i| _mm512_srai_epi32::<24>(_mm512_slli_epi32::<24>(v));
            for (kb, chunk) in self.q.chunks_exact(KB).enumerate() {
                let mut dig = [ZERO; 3];
                for (c, q16) in chunk.chunks_exact(16).enumerate() {
                    // SAFETY: 16 i32 in, 16 bytes out of each 64-byte line.
                    unsafe {
                        let q = _mm512_loadu_si512(q16.as_ptr().cast());
                        let d2 = lo_byte(q);
                        let q1 = _mm512_srai_epi32::<8>(_mm512_sub_epi32(q, d2));
                        let d1 = lo_byte(q1);
                        let d0 = _mm512_srai_epi32::<8>(_mm512_sub_epi32(q1, d1));
                        for (line, v) in dig.iter_mut().zip([d0, d1, d2]) {
                            _mm_storeu_si128(line.0[16 * c..].as_mut_ptr().cast(), _mm512_cvtepi32_epi8(v));
                        }
                    }
                }
                for (a, line) in dig.into_iter().enumerate() {
                    let at = self.index(a, i, kb);
                    self.planes[at] = line;
                }
            }
            // The padding past `d` must stay zero for the next row (the f32 path writes only
            // the first `d` entries; the f64 path too).
            self.q[d..].fill(0);
        }
    }

    /// Where the digit line of digit `a`, row `i`, step `kb` is in `planes`.
    fn index(&self, a: usize, i: usize, kb: usize) -> usize {
        let (_, nkb) = self.shape;
        ((i / T * 3 + a) * nkb + kb) * T + i % T
    }

    /// The digit line of digit `a`, row `i`, step `kb`.
    fn line(&self, a: usize, i: usize, kb: usize) -> &Line {
        &self.planes[self.index(a, i, kb)]
    }

    /// `‖x_i‖²` from the digits, exactly as the tiles produce `G_ii`.
    ///
    /// # Safety
    /// As [`Self::quantise`].
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq")]
    unsafe fn norms(&self, n: usize, out: &mut [f32]) {
        use std::arch::x86_64::*;
        let (_, nkb) = self.shape;
        for (i, nu) in out[..n].iter_mut().enumerate() {
            // Sums of pairs of i8 products in i32 lanes: exact, so their order does not matter.
            let (mut c0, mut c1, mut c2) = (_mm512_setzero_si512(), _mm512_setzero_si512(), _mm512_setzero_si512());
            for kb in 0..nkb {
                for half in 0..2 {
                    // SAFETY: 32 bytes of a 64-byte line.
                    let [d0, d1, d2] = [0, 1, 2]
                        .map(|a| unsafe { _mm512_cvtepi8_epi16(_mm256_loadu_si256(self.line(a, i, kb).0[32 * half..].as_ptr().cast())) });
                    c0 = _mm512_add_epi32(c0, _mm512_madd_epi16(d0, d0));
                    c1 = _mm512_add_epi32(c1, _mm512_madd_epi16(d0, d1));
                    c2 = _mm512_add_epi32(
                        c2,
                        _mm512_add_epi32(_mm512_slli_epi32::<1>(_mm512_madd_epi16(d0, d2)), _mm512_madd_epi16(d1, d1)),
                    );
                }
            }
            // C₀ = Σ D₀², C₁ = 2 Σ D₀D₁, C₂ = 2 Σ D₀D₂ + Σ D₁²: the diagonal of the tile sums.
            let c = [_mm512_reduce_add_epi32(c0), 2 * _mm512_reduce_add_epi32(c1), _mm512_reduce_add_epi32(c2)];
            *nu = gram_value(self.w[i], self.w[i], c);
        }
    }

    /// Packs column panels `jb..jb_end` into `block` in the tiles' VNNI layout: the B tile of
    /// panel `p`, digit `a`, step `kb` (line `((p − jb)·3 + a)·nkb·16 + kb·16`) holds in line
    /// `r`, bytes `4c..4c+4`, bytes `4r..4r+4` of that step of point `16p + c`. That is the A
    /// tile at the same place in the planes, transposed as a 16 × 16 matrix of 32-bit words.
    ///
    /// # Safety
    /// As [`Self::quantise`].
    #[target_feature(enable = "avx512f")]
    unsafe fn pack(&mut self, jb: usize, jb_end: usize) {
        let (_, nkb) = self.shape;
        let len = 3 * nkb * T;
        self.block.resize(((jb_end - jb) * len).max(self.block.len()), ZERO);
        let src = &self.planes[jb * len..jb_end * len];
        for (s, d) in src.chunks_exact(T).zip(self.block.chunks_exact_mut(T)) {
            // SAFETY: the CPU has AVX-512F (this function's contract).
            unsafe { transpose_words(s.try_into().expect("16 lines"), d.try_into().expect("16 lines")) };
        }
    }
}

/// `dst` = `src` transposed as a 16 × 16 matrix of 32-bit words (four rounds of AVX-512
/// shuffles: 32-bit and 64-bit unpacks, then two 128-bit lane shuffles).
///
/// # Safety
/// The CPU must have AVX-512F.
#[target_feature(enable = "avx512f")]
unsafe fn transpose_words(src: &[Line; T], dst: &mut [Line; T]) {
    use std::arch::x86_64::*;
    // SAFETY: each load and store is one 64-byte line of the arrays.
    let mut r: [__m512i; T] = std::array::from_fn(|k| unsafe { _mm512_loadu_si512(src[k].0.as_ptr().cast()) });
    let mut t = [_mm512_setzero_si512(); T];
    for k in (0..T).step_by(2) {
        t[k] = _mm512_unpacklo_epi32(r[k], r[k + 1]);
        t[k + 1] = _mm512_unpackhi_epi32(r[k], r[k + 1]);
    }
    for k in (0..T).step_by(4) {
        r[k] = _mm512_unpacklo_epi64(t[k], t[k + 2]);
        r[k + 1] = _mm512_unpackhi_epi64(t[k], t[k + 2]);
        r[k + 2] = _mm512_unpacklo_epi64(t[k + 1], t[k + 3]);
        r[k + 3] = _mm512_unpackhi_epi64(t[k + 1], t[k + 3]);
    }
    for h in [0, 8] {
        for k in 0..4 {
            t[h + k] = _mm512_shuffle_i32x4::<0x88>(r[h + k], r[h + k + 4]);
            t[h + k + 4] = _mm512_shuffle_i32x4::<0xdd>(r[h + k], r[h + k + 4]);
        }
    }
    for k in 0..8 {
        r[k] = _mm512_shuffle_i32x4::<0x88>(t[k], t[k + 8]);
        r[k + 8] = _mm512_shuffle_i32x4::<0xdd>(t[k], t[k + 8]);
    }
    for (d, v) in dst.iter_mut().zip(r) {
        // SAFETY: as above.
        unsafe { _mm512_storeu_si512(d.0.as_mut_ptr().cast(), v) };
    }
}

/// `G_ij` from the three digit sums (the one formula both the tiles and the norms use).
#[inline(always)]
fn gram_value(wi: f32, wj: f32, c: [i32; 3]) -> f32 {
    (wi * wj) * ((c[0] as f32 * C_SCALE[0] + c[1] as f32 * C_SCALE[1]) + c[2] as f32 * C_SCALE[2])
}

/// `w_i = W_SCALE · s_i / M`.
const W_SCALE: f32 = (1u64 << 28) as f32;
/// The weights of `C₀, C₁, C₂` in [`gram_value`]: `2¹⁶, 2⁸, 1` times `2⁸·2⁸ / W_SCALE²`.
const C_SCALE: [f32; 3] = [1.0 / (1u64 << 24) as f32, 1.0 / (1u64 << 32) as f32, 1.0 / (1u64 << 40) as f32];

/// Squared norms `ν_i`, bit-identical to the diagonal [`gram_upper_into`] produces.
pub(crate) fn squared_norms(x: &[f32], n: usize, d: usize, scratch: &mut AmxScratch, out: &mut [f32]) {
    assert!(available() && d <= MAX_DIM, "amx::squared_norms: path not available");
    // SAFETY: `available` checked AVX-512F/BW/VL/DQ.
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
    /// # Safety
    /// [`available`] must hold. The tile registers are not allocatable by the compiler (Rust
    /// has no register class for them and LLVM uses them only for AMX intrinsics, which this
    /// crate does not call), so their contents persist from one `asm!` block to the next on
    /// this thread, which [`tile`] relies on.
    unsafe fn configure() -> Self {
        let mut cfg = TileConfig { palette: 1, start_row: 0, reserved: [0; 14], colsb: [0; 16], rows: [0; 16] };
        cfg.colsb[..8].fill(KB as u16);
        cfg.rows[..8].fill(T as u8);
        // SAFETY: the CPU has AMX (the caller's contract); the configuration is valid for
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

/// One 16 × 16 output tile: the three digit sums of row panel `a` against column panel `b`,
/// both in the packed tile layout (digit `s`, step `kb` at line `(s·nkb + kb)·16`).
///
/// # Safety
/// Tiles must be configured on this thread; `a` and `b` must point at `3·nkb` packed tiles
/// each, 64-byte aligned.
#[inline(always)]
unsafe fn tile(a: *const Line, b: *const Line, nkb: usize, c: &mut Sums) {
    // SAFETY (whole body): the pointer ranges are the caller's contract; only tile registers
    // and the memory named here are touched.
    unsafe {
        asm!("tilezero tmm0", "tilezero tmm1", "tilezero tmm2", options(nostack, nomem));
        for kb in 0..nkb {
            let at = |s: usize| (s * nkb + kb) * T;
            asm!(
                "tileloadd tmm3, [{a0} + {l}*1]",
                "tileloadd tmm4, [{a1} + {l}*1]",
                "tileloadd tmm5, [{a2} + {l}*1]",
                "tileloadd tmm6, [{b0} + {l}*1]",
                "tdpbssd tmm0, tmm3, tmm6", // C₀ += D₀·D₀
                "tdpbssd tmm1, tmm4, tmm6", // C₁ += D₁·D₀
                "tdpbssd tmm2, tmm5, tmm6", // C₂ += D₂·D₀
                "tileloadd tmm7, [{b1} + {l}*1]",
                "tdpbssd tmm1, tmm3, tmm7", // C₁ += D₀·D₁
                "tdpbssd tmm2, tmm4, tmm7", // C₂ += D₁·D₁
                "tileloadd tmm6, [{b2} + {l}*1]",
                "tdpbssd tmm2, tmm3, tmm6", // C₂ += D₀·D₂
                a0 = in(reg) a.add(at(0)),
                a1 = in(reg) a.add(at(1)),
                a2 = in(reg) a.add(at(2)),
                b0 = in(reg) b.add(at(0)),
                b1 = in(reg) b.add(at(1)),
                b2 = in(reg) b.add(at(2)),
                l = in(reg) KB,
                options(nostack, readonly),
            );
        }
        let out = c.0.as_mut_ptr();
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

/// One tile's three int32 digit sums `C₀, C₁, C₂` (16 × 16 each, row-major), aligned for the
/// tile stores (a misaligned store costs like a misaligned load).
#[repr(C, align(64))]
struct Sums([[i32; T * T]; 3]);

/// One tile's 16 × 16 results, row-major.
type TileValues = [[f32; T]; T];

/// Turns one tile's digit sums into `G_ij` by [`gram_value`], or with `norms = Some((ν_rows,
/// ν_cols))` into squared distances `max(0, (ν_i + ν_j) − 2 G_ij)`, the operations of
/// [`crate::gram::to_squared_distances`] in the same order (diagonal not zeroed). Padding
/// rows and columns come out as finite garbage.
///
/// # Safety
/// The CPU must have AVX-512F.
#[target_feature(enable = "avx512f")]
unsafe fn tile_values(c: &Sums, wi: &[f32], wj: &[f32], norms: Option<(&[f32], &[f32])>, out: &mut TileValues) {
    use std::arch::x86_64::*;
    let (wi, wj): (&[f32; T], &[f32; T]) = (wi.try_into().expect("16 weights"), wj.try_into().expect("16 weights"));
    // SAFETY: every load and store below is of 16 lanes inside a `[_; 16]` array.
    unsafe {
        let wjv = _mm512_loadu_ps(wj.as_ptr());
        let [s0, s1, s2] = C_SCALE.map(|v| _mm512_set1_ps(v));
        for (r, row) in out.iter_mut().enumerate() {
            let [c0, c1, c2] = [0, 1, 2].map(|s| _mm512_cvtepi32_ps(_mm512_loadu_si512(c.0[s][r * T..].as_ptr().cast())));
            let v = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(c0, s0), _mm512_mul_ps(c1, s1)), _mm512_mul_ps(c2, s2));
            let g = _mm512_mul_ps(_mm512_mul_ps(_mm512_set1_ps(wi[r]), wjv), v);
            let g = match norms {
                None => g,
                Some((ni, nj)) => {
                    let nj: &[f32; T] = nj.try_into().expect("16 norms");
                    let sum = _mm512_add_ps(_mm512_set1_ps(ni[r]), _mm512_loadu_ps(nj.as_ptr()));
                    _mm512_max_ps(_mm512_sub_ps(sum, _mm512_mul_ps(_mm512_set1_ps(2.0), g)), _mm512_setzero_ps())
                }
            };
            _mm512_storeu_ps(row.as_mut_ptr(), g);
        }
    }
}

/// Runs `f(ip, jp, values)` on every upper-triangle tile (`ip ≤ jp`) of the quantised matrix:
/// column blocks of [`JB`] panels are packed once, and every row panel sweeps them. With
/// `norms` (padded to the panels with zeros) the values are squared distances.
fn for_each_upper_tile(scratch: &mut AmxScratch, norms: Option<&[f32]>, mut f: impl FnMut(usize, usize, &TileValues)) {
    let (n_pad, nkb) = scratch.shape;
    let panels = n_pad / T;
    let len = 3 * nkb * T;
    let mut c = Sums([[0; T * T]; 3]);
    let mut values = [[0.0f32; T]; T];
    // SAFETY: the only caller, `gram_upper_into`, asserted `available()`.
    let _tiles = unsafe { Tiles::configure() };
    for jb in (0..panels).step_by(JB) {
        let jb_end = (jb + JB).min(panels);
        // SAFETY: AMX CPUs have AVX-512F.
        unsafe { scratch.pack(jb, jb_end) };
        for ip in 0..jb_end {
            let a = &scratch.planes[ip * len..(ip + 1) * len];
            for jp in jb.max(ip)..jb_end {
                let b = &scratch.block[(jp - jb) * len..(jp - jb + 1) * len];
                let (ri, rj) = (ip * T..(ip + 1) * T, jp * T..(jp + 1) * T);
                // SAFETY: tiles are configured above; `a` and `b` hold their panels' 3·nkb
                // packed, aligned tiles; the CPU has AVX-512 (AMX CPUs do).
                unsafe {
                    tile(a.as_ptr(), b.as_ptr(), nkb, &mut c);
                    tile_values(&c, &scratch.w[ri.clone()], &scratch.w[rj.clone()], norms.map(|nu| (&nu[ri], &nu[rj])), &mut values);
                }
                f(ip, jp, &values);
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
    // The norms padded with zeros to the panels, in a buffer kept in the scratch.
    let mut nu = std::mem::take(&mut scratch.norms_pad);
    if let Some(v) = norms {
        nu.clear();
        nu.extend_from_slice(v);
        nu.resize(scratch.shape.0, 0.0);
    }
    for_each_upper_tile(scratch, norms.map(|_| &nu[..]), |ip, jp, v| {
        let (i0, j0) = (ip * T, jp * T);
        let (rows, cols) = (T.min(n - i0), T.min(n - j0));
        for (r, row) in v.iter().enumerate().take(rows) {
            let at = (i0 + r) * n + j0;
            if cols == T {
                // Fixed length: an inlined 64-byte copy rather than a `memmove` call.
                let dst: &mut [f32; T] = (&mut out[at..at + T]).try_into().expect("16 columns");
                *dst = *row;
            } else {
                out[at..at + cols].copy_from_slice(&row[..cols]);
            }
        }
        if norms.is_some() && ip == jp {
            for i in i0..i0 + rows {
                out[i * n + i] = 0.0;
            }
        }
    });
    scratch.norms_pad = nu;
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The scheme of the module docs in scalar code: digits, exact integer sums of the kept
    /// products, then [`gram_value`].
    fn reference(x: &[f32], n: usize, d: usize) -> Vec<f32> {
        let digits: Vec<(f32, Vec<[i64; 3]>)> = x
            .chunks_exact(d)
            .take(n)
            .map(|row| {
                let s = row.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                if s == 0.0 {
                    return (0.0, vec![[0; 3]; d]);
                }
                let q = |v: f32| -> i64 {
                    let inv = M / s;
                    let r = if inv.is_finite() {
                        f64::from((v * inv).round_ties_even())
                    } else {
                        (f64::from(v) * (f64::from(M) / f64::from(s))).round_ties_even()
                    };
                    r.clamp(-f64::from(M), f64::from(M)) as i64
                };
                let dig = row
                    .iter()
                    .map(|&v| {
                        let q = q(v);
                        let d2 = (q as i8) as i64;
                        let d1 = (((q - d2) >> 8) as i8) as i64;
                        let d0 = (q - d2 - 256 * d1) >> 16;
                        assert!((-127..=127).contains(&d0) && q == 65536 * d0 + 256 * d1 + d2, "digits of {q}");
                        [d0, d1, d2]
                    })
                    .collect();
                (W_SCALE * s / M, dig)
            })
            .collect();
        let mut g = vec![0.0; n * n];
        for i in 0..n {
            for j in i..n {
                let mut c = [0i64; 3];
                for (a, b) in digits[i].1.iter().zip(&digits[j].1) {
                    c[0] += a[0] * b[0];
                    c[1] += a[1] * b[0] + a[0] * b[1];
                    c[2] += a[2] * b[0] + a[1] * b[1] + a[0] * b[2];
                }
                g[i * n + j] = gram_value(digits[i].0, digits[j].0, c.map(|v| i32::try_from(v).expect("int32 sums")));
            }
        }
        g
    }

    /// The tiles give exactly the scalar scheme, entry by entry (so every kept digit product
    /// is paired right, not only within tolerance): two column blocks (n > 16·JB), `d` not a
    /// multiple of 64, an all-zero row, rows at the clamp (entries ±s), a row so small that
    /// the f64 scaling runs, and rows of very different scale. A reused scratch with a
    /// smaller `d` afterwards gives the same as a fresh one.
    #[test]
    fn tiles_match_the_scalar_scheme_bit_for_bit() {
        if !available() {
            return;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let mut scratch = AmxScratch::default();
        for &(n, d) in &[(300usize, 70usize), (33, 129), (17, 40)] {
            let mut x: Vec<f32> = (0..n * d).map(|i| 10f32.powi((i / d % 5) as i32 - 2) * rng.random_range(-1.0f32..1.0)).collect();
            x[3 * d..4 * d].fill(0.0);
            x[5 * d..6 * d].iter_mut().enumerate().for_each(|(k, v)| *v = if k % 2 == 0 { 2.5 } else { -2.5 });
            x[7 * d..8 * d].iter_mut().for_each(|v| *v *= 1e-33);
            let want = reference(&x, n, d);
            let mut got = vec![f32::NAN; n * n];
            gram_upper_into(&x, n, d, &mut got, &mut scratch, None, false);
            let mut fresh = vec![f32::NAN; n * n];
            gram_upper_into(&x, n, d, &mut fresh, &mut AmxScratch::default(), None, false);
            for i in 0..n {
                for j in i..n {
                    assert_eq!(
                        got[i * n + j].to_bits(),
                        want[i * n + j].to_bits(),
                        "n={n} d={d} ({i},{j}): {} vs {}",
                        got[i * n + j],
                        want[i * n + j]
                    );
                    assert_eq!(fresh[i * n + j].to_bits(), want[i * n + j].to_bits(), "fresh scratch n={n} d={d} ({i},{j})");
                }
            }
        }
        // Above the int32 limit the path hands over to AVX-512.
        assert_eq!(crate::gram::KernelPath::Amx.resolve(MAX_DIM + 1), crate::gram::KernelPath::Avx512);
    }

    /// The AVX-512 word transpose against the definition (word `(r, c)` of the result is word
    /// `(c, r)` of the source, every word distinct), which the B tiles' VNNI layout relies on.
    #[test]
    fn transpose_words_is_a_transpose() {
        if !std::arch::is_x86_feature_detected!("avx512f") {
            return;
        }
        let word = |r: usize, c: usize| ((r * 16 + c) as u32 * 0x0101_0101) ^ 0x8040_2010;
        let mut src = [ZERO; T];
        for (r, line) in src.iter_mut().enumerate() {
            for c in 0..T {
                for (b, byte) in word(r, c).to_le_bytes().into_iter().enumerate() {
                    line.0[4 * c + b] = byte as i8;
                }
            }
        }
        let mut dst = [ZERO; T];
        // SAFETY: AVX-512F checked above.
        unsafe { transpose_words(&src, &mut dst) };
        for (r, line) in dst.iter().enumerate() {
            for c in 0..T {
                let got = u32::from_le_bytes(std::array::from_fn(|b| line.0[4 * c + b] as u8));
                assert_eq!(got, word(c, r), "word ({r}, {c})");
            }
        }
    }
}
