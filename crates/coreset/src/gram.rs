//! The one matrix product of the crate: the Gram matrix `G = X·Xᵀ` of `n` row-major points.
//!
//! **Choice (documented per the issue):** the crate carries its own kernel instead of taking a
//! product callback, so it stays standalone (only `crest-nn` may name `gemm`). It is a
//! register-blocked product: the micro-kernel keeps an `MR × NR` tile of `G` in registers over
//! the whole inner dimension, broadcasting one value of each of `MR` contiguous rows of `X`
//! (read in place, no packing) and multiplying it by `NR / lanes` vectors of a packed panel
//! holding, for every `k`, the values of `NR` consecutive rows. Column panels are packed one
//! block at a time into a reused buffer that stays in L2 while every row panel sweeps it; the
//! `MR` source rows stay in L1 across the block. Only tiles that touch the upper triangle are
//! computed (the product is symmetric), which halves the work.
//!
//! Three f32 micro-kernels, picked at run time:
//! - AVX-512F, 8 × 48 (24 zmm accumulators);
//! - AVX2 + FMA, 6 × 16 (12 ymm accumulators);
//! - portable, 4 × 8, plain loops that the compiler auto-vectorises for the baseline target.
//!
//! Every entry is the sum over `k = 0..d` in ascending order. The two FMA paths therefore give
//! **bit-identical** results; the portable path rounds the product separately (no FMA), so it
//! may differ in the last bits.
//!
//! Where the CPU has Intel AMX (Sapphire Rapids and later, under Linux), [`KernelPath::detect`]
//! picks a fourth path instead (the private `amx` module): the rows in 24-bit fixed point, cut
//! into three int8 digits, multiplied on the AMX tiles with exact int32 sums. It is about 2.9
//! times the AVX-512 kernel's speed and usually nearer the exact distances, but not
//! bit-identical to the f32 paths. Where facility location is nearly flat (DDPG-S's
//! `exp(−d/768)` on real embeddings), selections then differ between a machine with AMX and
//! one without (`bench/README.md` measures how often and which is nearer the exact-distance
//! selection). [`crate::Workspace::with_path`] pins a path where that matters.

/// Which micro-kernel computes the product.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KernelPath {
    /// Intel AMX-INT8 tiles on 24-bit fixed-point rows (x86-64 Linux only; exact integer sums,
    /// not bit-identical to the f32 paths; see the `amx` module). Dimensions above 40,000 fall
    /// back to AVX-512.
    Amx,
    /// AVX-512F, 8 × 48 register tile (x86-64 only).
    Avx512,
    /// AVX2 + FMA, 6 × 16 register tile (x86-64 only).
    Avx2,
    /// Portable 4 × 8 tile, auto-vectorised for the compile target.
    Portable,
}

impl KernelPath {
    /// The fastest path this CPU supports.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::amx::available() {
                return Self::Amx;
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Self::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                return Self::Avx2;
            }
        }
        Self::Portable
    }

    /// The fastest f32 path this CPU supports (AVX-512 and AVX2 give bit-identical results).
    pub fn detect_f32() -> Self {
        match Self::detect() {
            Self::Amx => Self::Avx512,
            p => p,
        }
    }

    /// Whether this CPU can run the path.
    pub fn available(self) -> bool {
        match self {
            Self::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Self::Amx => crate::amx::available(),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The path that runs for dimension `d`: `self` if this CPU has it, else the portable
    /// one; AMX above its dimension limit (40,000) becomes AVX-512.
    pub fn resolve(self, d: usize) -> Self {
        match self {
            #[cfg(target_arch = "x86_64")]
            Self::Amx if self.available() && d > crate::amx::MAX_DIM => Self::Avx512.resolve(d),
            _ if self.available() => self,
            _ => Self::Portable,
        }
    }

    /// `(MR, NR)`: rows and columns of the register tile of an f32 path.
    fn tile(self) -> (usize, usize) {
        match self {
            Self::Amx => unreachable!("the AMX path has no f32 register tile"),
            Self::Avx512 => (AVX512_MR, 16 * AVX512_NV),
            Self::Avx2 => (6, 16),
            Self::Portable => (4, 8),
        }
    }
}

/// AVX-512 tile: rows.
const AVX512_MR: usize = 8;
/// AVX-512 tile: zmm vectors per row (16 columns each).
const AVX512_NV: usize = 3;
/// AVX-512 kernel: how many `k` steps ahead the packed panel is prefetched.
const PF: usize = 8;
/// Column panels per column block (the packed block is `JB · NR · d` floats).
const JB: usize = 8;

/// Packs `rows ≤ panels·w` consecutive rows of `src` (row-major, `d` wide) into the panels of
/// `out`: `out[p][k][r] = src[p·w + r][k]`, zero-padded past `rows`.
fn pack_block(src: &[f32], rows: usize, d: usize, w: usize, out: &mut [f32]) {
    for (p, panel) in out.chunks_exact_mut(w * d).enumerate() {
        let have = w.min(rows.saturating_sub(p * w));
        if have < w {
            panel.fill(0.0);
        }
        let rows_src = &src[p * w * d..(p * w + have) * d];
        // 16 values of `k` at a time: one source line per row, and the destination rows of
        // those 16 steps (16·w floats) stay in L1.
        const KB: usize = 16;
        for (kb, dst) in panel.chunks_mut(KB * w).enumerate() {
            let k0 = kb * KB;
            let kn = dst.len() / w;
            for (r, src_row) in rows_src.chunks_exact(d).enumerate() {
                for (t, &v) in src_row[k0..k0 + kn].iter().enumerate() {
                    dst[t * w + r] = v;
                }
            }
        }
    }
}

/// Reusable buffers of the Gram driver (the packed column block and the padded last row
/// panel), so repeated products allocate nothing.
#[derive(Clone, Debug, Default)]
pub(crate) struct GramScratch {
    a_tail: Vec<f32>,
    bbuf: Vec<f32>,
    #[cfg(target_arch = "x86_64")]
    amx: crate::amx::AmxScratch,
}

/// Writes the upper triangle (diagonal included) of `G = X·Xᵀ` into `out` (n × n, row-major).
/// Entries below the diagonal are left as they are, except inside tiles that straddle the
/// diagonal, where correct lower values are written too.
///
/// Loop order: column block (packed once) → row panel → column panel; the micro-kernel runs
/// over the whole inner dimension, so every tile is written exactly once.
///
/// Panics if `x.len() < n·d` or `out.len() < n·n` (internal; callers check shapes).
pub(crate) fn gram_upper(x: &[f32], n: usize, d: usize, out: &mut [f32], path: KernelPath) {
    gram_upper_into(x, n, d, out, path, &mut GramScratch::default(), None);
}

/// [`gram_upper`] with reused buffers and an optional fused epilogue: with `norms = Some(ν)`
/// (`ν_i = G_ii`, from [`squared_norms`] on the same path) every tile is turned into squared
/// distances `max(0, (ν_i + ν_j) − 2 G_ij)` while it is still in L1, diagonal set to 0, so no
/// separate pass over the matrix is needed. The values are bit-identical to converting the
/// finished Gram matrix afterwards.
pub(crate) fn gram_upper_into(
    x: &[f32],
    n: usize,
    d: usize,
    out: &mut [f32],
    path: KernelPath,
    scratch: &mut GramScratch,
    norms: Option<&[f32]>,
) {
    assert!(x.len() >= n * d && out.len() >= n * n, "gram_upper: slice too short");
    assert!(norms.is_none_or(|v| v.len() >= n), "gram_upper: norms too short");
    if n == 0 {
        return;
    }
    if d == 0 {
        for i in 0..n {
            out[i * n + i..(i + 1) * n].fill(0.0);
        }
        return;
    }
    let path = path.resolve(d);
    #[cfg(target_arch = "x86_64")]
    if path == KernelPath::Amx {
        return crate::amx::gram_upper_into(x, n, d, out, &mut scratch.amx, norms, false);
    }
    let (mr, nr) = path.tile();
    // The last, partial row panel, zero-padded to `mr` rows.
    let full_rows = n / mr * mr;
    let a_tail = &mut scratch.a_tail;
    a_tail.clear();
    a_tail.resize(mr * d, 0.0);
    a_tail[..(n - full_rows) * d].copy_from_slice(&x[full_rows * d..n * d]);
    let ncp = n.div_ceil(nr);
    let bbuf = &mut scratch.bbuf;
    let blen = JB.min(ncp) * nr * d;
    if bbuf.len() < blen {
        bbuf.resize(blen, 0.0);
    }
    let mut tile = [0.0f32; 8 * 48];
    for jb in (0..ncp).step_by(JB) {
        let jb_end = (jb + JB).min(ncp);
        let j_first = jb * nr;
        let block_cols = (jb_end * nr).min(n) - j_first;
        let bblock = &mut bbuf[..(jb_end - jb) * nr * d];
        pack_block(&x[j_first * d..], block_cols, d, nr, bblock);
        let last_col = j_first + block_cols - 1;
        for ip in 0..=last_col / mr {
            let i0 = ip * mr;
            let rows = mr.min(n - i0);
            let ap = if rows == mr { &x[i0 * d..(i0 + mr) * d] } else { &a_tail[..] };
            // Column panels of this block whose last column is ≥ i0 (touch the upper triangle).
            for jp in jb.max(i0 / nr)..jb_end {
                let j0 = jp * nr;
                let cols = nr.min(n - j0);
                let bp = &bblock[(jp - jb) * nr * d..(jp - jb + 1) * nr * d];
                #[cfg(target_arch = "x86_64")]
                if let Some(nu) = norms
                    && rows == mr
                    && cols == nr
                    && path == KernelPath::Avx512
                {
                    // Full tile with the epilogue fused into the kernel's stores.
                    let c = &mut out[i0 * n + j0..];
                    assert!(c.len() >= (mr - 1) * n + nr && ap.len() >= mr * d && bp.len() >= nr * d && nu.len() >= j0 + nr);
                    // SAFETY: this path is only taken when AVX-512F is available; the assert
                    // keeps every access inside `ap`, `bp`, `c` and `nu`.
                    unsafe {
                        x86::micro_avx512::<AVX512_MR, AVX512_NV>(
                            d,
                            ap.as_ptr(),
                            bp.as_ptr(),
                            c.as_mut_ptr(),
                            n,
                            Some((nu[i0..].as_ptr(), nu[j0..].as_ptr())),
                        )
                    };
                    for i in (i0..i0 + rows).filter(|i| (j0..j0 + cols).contains(i)) {
                        out[i * n + i] = 0.0;
                    }
                    continue;
                }
                if rows == mr && cols == nr {
                    micro(path, d, ap, bp, &mut out[i0 * n + j0..], n);
                } else {
                    // Edge tile: through a full-size buffer.
                    let t = &mut tile[..mr * nr];
                    micro(path, d, ap, bp, t, nr);
                    for r in 0..rows {
                        out[(i0 + r) * n + j0..(i0 + r) * n + j0 + cols].copy_from_slice(&t[r * nr..r * nr + cols]);
                    }
                }
                if let Some(nu) = norms {
                    to_squared_distances(out, n, nu, i0..i0 + rows, j0..j0 + cols);
                }
            }
        }
    }
}

/// The epilogue of [`gram_upper_into`]: `g ↦ max(0, (ν_i + ν_j) − 2g)` on one tile, diagonal 0.
/// The comparison form also maps a NaN to 0 (∞ − ∞ cannot happen with finite norms).
#[inline]
pub(crate) fn to_squared_distances(out: &mut [f32], n: usize, nu: &[f32], rows: std::ops::Range<usize>, cols: std::ops::Range<usize>) {
    let nj = &nu[cols.clone()];
    for i in rows {
        let ni = nu[i];
        let row = &mut out[i * n + cols.start..i * n + cols.end];
        for (v, &nj) in row.iter_mut().zip(nj) {
            let s = ni + nj - 2.0 * *v;
            *v = if s > 0.0 { s } else { 0.0 };
        }
        if cols.contains(&i) {
            out[i * n + i] = 0.0;
        }
    }
}

/// The upper triangle (diagonal included) of the squared distances `max(0, ν_i + ν_j − 2 G_ij)`,
/// diagonal 0, with the norms `ν` left in `norms`: [`squared_norms`] then the fused
/// [`gram_upper_into`], except that the AMX path quantises the rows once for both.
///
/// Returns `Err(row)` for the first row whose squared norm is not finite (nothing else is
/// written then).
pub(crate) fn squared_distances_upper(
    x: &[f32],
    n: usize,
    d: usize,
    path: KernelPath,
    scratch: &mut GramScratch,
    norms: &mut Vec<f32>,
    out: &mut [f32],
) -> Result<(), usize> {
    norms.resize(n, 0.0);
    let path = path.resolve(d);
    #[cfg(target_arch = "x86_64")]
    if path == KernelPath::Amx {
        crate::amx::squared_norms(x, n, d, &mut scratch.amx, norms);
        if let Some(row) = norms.iter().position(|v| !v.is_finite()) {
            return Err(row);
        }
        crate::amx::gram_upper_into(x, n, d, out, &mut scratch.amx, Some(norms), true);
        return Ok(());
    }
    squared_norms(x, n, d, path, norms);
    if let Some(row) = norms.iter().position(|v| !v.is_finite()) {
        return Err(row);
    }
    gram_upper_into(x, n, d, out, path, scratch, Some(norms));
    Ok(())
}

/// Squared norms `ν_i = Σ_k x_ik²`, accumulated exactly like the Gram diagonal on `path`
/// (ascending `k`, one FMA chain per row on the FMA paths, multiply-then-add on the portable
/// one; on the AMX path the same digit sums and formula as the tiles), so `ν_i` is
/// bit-identical to `G_ii`. Eight rows run interleaved to hide the latency.
///
/// Panics if `x.len() < n·d` or `out.len() < n` (internal; callers check shapes).
pub(crate) fn squared_norms(x: &[f32], n: usize, d: usize, path: KernelPath, out: &mut [f32]) {
    assert!(x.len() >= n * d && out.len() >= n, "squared_norms: slice too short");
    match path.resolve(d) {
        #[cfg(target_arch = "x86_64")]
        KernelPath::Amx => crate::amx::squared_norms(x, n, d, &mut Default::default(), out),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: both FMA paths are only used when the CPU has FMA (`available` above).
        KernelPath::Avx512 | KernelPath::Avx2 => unsafe { x86::norms_fma(x, n, d, out) },
        _ => norms_generic(x, n, d, out, |acc, v| acc + v * v),
    }
}

/// The row-interleaved norm loop with a given accumulation step.
#[inline(always)]
fn norms_generic(x: &[f32], n: usize, d: usize, out: &mut [f32], step: impl Fn(f32, f32) -> f32) {
    const R: usize = 8;
    let full = n / R * R;
    for i0 in (0..full).step_by(R) {
        let rows: [&[f32]; R] = std::array::from_fn(|r| &x[(i0 + r) * d..(i0 + r + 1) * d]);
        let mut acc = [0.0f32; R];
        #[allow(clippy::needless_range_loop)] // k indexes eight rows at once.
        for k in 0..d {
            for r in 0..R {
                acc[r] = step(acc[r], rows[r][k]);
            }
        }
        out[i0..i0 + R].copy_from_slice(&acc);
    }
    for i in full..n {
        out[i] = x[i * d..(i + 1) * d].iter().fold(0.0f32, |acc, &v| step(acc, v));
    }
}

/// Full symmetric `G = X·Xᵀ` (n × n, row-major): the upper triangle mirrored down, on the
/// fastest path this CPU has. The entries must be finite (unchecked here: NaN or ∞ give NaN
/// on the f32 paths and meaningless values on the AMX path; [`crate::distance`] checks).
pub fn gram(x: &[f32], n: usize, d: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; n * n];
    gram_upper(x, n, d, &mut out, KernelPath::detect());
    mirror_upper(&mut out, n);
    out
}

/// Copies the strict upper triangle onto the lower one, 16 × 16 blocks at a time through a
/// local buffer (contiguous reads and writes of whole cache lines).
pub(crate) fn mirror_upper(m: &mut [f32], n: usize) {
    const B: usize = 16;
    let mut blk = [[0.0f32; B]; B];
    for ib in (0..n).step_by(B) {
        let ie = (ib + B).min(n);
        for jb in (ib..n).step_by(B) {
            let je = (jb + B).min(n);
            for (r, i) in (ib..ie).enumerate() {
                if je - jb == B {
                    // Fixed length: an inlined 64-byte copy rather than a `memcpy` call.
                    blk[r].copy_from_slice(&m[i * n + jb..i * n + jb + B]);
                } else {
                    blk[r][..je - jb].copy_from_slice(&m[i * n + jb..i * n + je]);
                }
            }
            for (c, j) in (jb..je).enumerate() {
                let row = &mut m[j * n + ib..j * n + ie];
                if jb > ib {
                    for (v, src) in row.iter_mut().zip(&blk) {
                        *v = src[c];
                    }
                } else {
                    // Diagonal block: only columns i < j.
                    for (r, (v, src)) in row.iter_mut().zip(&blk).enumerate() {
                        if ib + r < j {
                            *v = src[c];
                        }
                    }
                }
            }
        }
    }
}

/// Dispatches one `MR × NR` tile over `kc` steps:
/// `c[r·ldc + col] = Σ_k a[r·kc + k] · b[k·NR + col]` (`a`: `MR` contiguous rows of `kc`).
fn micro(path: KernelPath, kc: usize, a: &[f32], b: &[f32], c: &mut [f32], ldc: usize) {
    let (mr, nr) = path.tile();
    assert!(a.len() >= kc * mr && b.len() >= kc * nr && c.len() >= (mr - 1) * ldc + nr && ldc >= nr, "micro: bad slices");
    match path {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `gram_upper` only picks this path when the CPU has AVX-512F; the assert above
        // keeps every access inside `a`, `b` and `c`.
        KernelPath::Avx512 => unsafe { x86::micro_avx512::<AVX512_MR, AVX512_NV>(kc, a.as_ptr(), b.as_ptr(), c.as_mut_ptr(), ldc, None) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above, with AVX2+FMA and a 6 × 16 tile.
        KernelPath::Avx2 => unsafe { x86::micro_avx2(kc, a.as_ptr(), b.as_ptr(), c.as_mut_ptr(), ldc) },
        _ => micro_portable(kc, a, b, c, ldc),
    }
}

/// Portable 4 × 8 micro-kernel; the fixed-size accumulator auto-vectorises.
fn micro_portable(kc: usize, a: &[f32], b: &[f32], c: &mut [f32], ldc: usize) {
    const MR: usize = 4;
    const NR: usize = 8;
    let mut acc = [[0.0f32; NR]; MR];
    let rows: [&[f32]; MR] = std::array::from_fn(|r| &a[r * kc..(r + 1) * kc]);
    for (k, bk) in b.chunks_exact(NR).take(kc).enumerate() {
        for (row, src) in acc.iter_mut().zip(&rows) {
            let av = src[k];
            for (x, &bv) in row.iter_mut().zip(bk) {
                *x += av * bv;
            }
        }
    }
    for (r, row) in acc.iter().enumerate() {
        c[r * ldc..r * ldc + NR].copy_from_slice(row);
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::PF;

    /// [`super::squared_norms`] with hardware FMA (`f32::mul_add` compiles to `vfmadd`).
    ///
    /// # Safety
    /// The CPU must support FMA.
    #[target_feature(enable = "fma")]
    pub(super) unsafe fn norms_fma(x: &[f32], n: usize, d: usize, out: &mut [f32]) {
        super::norms_generic(x, n, d, out, |acc, v| v.mul_add(v, acc));
    }

    /// AVX-512F micro-kernel: an `MR × 16·NV` tile in `MR · NV` zmm accumulators.
    ///
    /// With `norms = Some((ν_rows, ν_cols))` the tile is stored as squared distances (the
    /// epilogue of [`super::gram_upper_into`], diagonal not zeroed).
    ///
    /// # Safety
    /// The CPU must support AVX-512F; `a` must be valid for `MR` rows of `kc` floats, `b` for
    /// `kc·16·NV` floats, `c` for rows `r·ldc .. r·ldc + 16·NV`, `r < MR`; the norms for `MR`
    /// and `16·NV` floats.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn micro_avx512<const MR: usize, const NV: usize>(
        kc: usize,
        a: *const f32,
        b: *const f32,
        c: *mut f32,
        ldc: usize,
        norms: Option<(*const f32, *const f32)>,
    ) {
        let mut acc = [[_mm512_setzero_ps(); NV]; MR];
        for k in 0..kc {
            // SAFETY: k < kc, so the reads stay inside the operands (function contract).
            unsafe {
                let bk = b.add(k * 16 * NV);
                // The packed panel streams from L2: fetch the row PF steps ahead into L1
                // (a hint; past the end of `b` it is harmless and never faults).
                for v in (0..NV).filter(|_| PF > 0) {
                    _mm_prefetch::<_MM_HINT_T0>(bk.wrapping_add((PF * NV + v) * 16).cast());
                }
                let mut bv = [_mm512_setzero_ps(); NV];
                for (v, x) in bv.iter_mut().enumerate() {
                    *x = _mm512_loadu_ps(bk.add(16 * v));
                }
                for (r, row) in acc.iter_mut().enumerate() {
                    let av = _mm512_set1_ps(*a.add(r * kc + k));
                    for (x, &bx) in row.iter_mut().zip(&bv) {
                        *x = _mm512_fmadd_ps(av, bx, *x);
                    }
                }
            }
        }
        if let Some((ni, nj)) = norms {
            // The fused epilogue, exactly as `to_squared_distances`: max(0, (ν_i + ν_j) − 2g),
            // one rounding each for the sum and the difference (2g is exact); `max` maps a NaN
            // and −0 to +0 like the scalar comparison does.
            let (two, zero) = (_mm512_set1_ps(2.0), _mm512_setzero_ps());
            for v in 0..NV {
                // SAFETY: `nj` holds the tile's 16·NV column norms (function contract).
                let njv = unsafe { _mm512_loadu_ps(nj.add(16 * v)) };
                for (r, row) in acc.iter_mut().enumerate() {
                    // SAFETY: `ni` holds the tile's MR row norms (function contract).
                    let sum = _mm512_add_ps(_mm512_set1_ps(unsafe { *ni.add(r) }), njv);
                    row[v] = _mm512_max_ps(_mm512_sub_ps(sum, _mm512_mul_ps(two, row[v])), zero);
                }
            }
        }
        for (r, row) in acc.iter().enumerate() {
            for (v, &x) in row.iter().enumerate() {
                // SAFETY: row r of the tile is inside `c` (function contract).
                unsafe { _mm512_storeu_ps(c.add(r * ldc + 16 * v), x) };
            }
        }
    }

    /// AVX2+FMA 6 × 16 micro-kernel.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA; `a` must be valid for 6 rows of `kc` floats, `b` for
    /// `kc·16` floats, `c` for rows `r·ldc .. r·ldc + 16`, `r < 6`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn micro_avx2(kc: usize, a: *const f32, b: *const f32, c: *mut f32, ldc: usize) {
        let mut lo = [_mm256_setzero_ps(); 6];
        let mut hi = [_mm256_setzero_ps(); 6];
        for k in 0..kc {
            // SAFETY: k < kc, so the reads stay inside the operands (function contract).
            unsafe {
                let bk = b.add(k * 16);
                let b0 = _mm256_loadu_ps(bk);
                let b1 = _mm256_loadu_ps(bk.add(8));
                for r in 0..6 {
                    let av = _mm256_set1_ps(*a.add(r * kc + k));
                    lo[r] = _mm256_fmadd_ps(av, b0, lo[r]);
                    hi[r] = _mm256_fmadd_ps(av, b1, hi[r]);
                }
            }
        }
        for r in 0..6 {
            // SAFETY: the tile rows are inside `c` (function contract).
            unsafe {
                _mm256_storeu_ps(c.add(r * ldc), lo[r]);
                _mm256_storeu_ps(c.add(r * ldc + 8), hi[r]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn naive(x: &[f32], n: usize, d: usize) -> Vec<f64> {
        let mut g = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                g[i * n + j] = (0..d).map(|k| x[i * d + k] as f64 * x[j * d + k] as f64).sum();
            }
        }
        g
    }

    /// Every available path, on awkward sizes (edges of every tile shape), against a naive
    /// f64 loop. Source: docs/coreset-selection.md#cost (the GEMM trick needs an exact `XᵀX`).
    #[test]
    fn all_paths_match_naive_loop() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for &(n, d) in &[(1, 1), (3, 5), (13, 7), (33, 17), (50, 64), (71, 3), (37, 800), (13, 769)] {
            let x: Vec<f32> = (0..n * d).map(|_| rng.random_range(-1.0..1.0)).collect();
            let want = naive(&x, n, d);
            for path in [KernelPath::Amx, KernelPath::Avx512, KernelPath::Avx2, KernelPath::Portable] {
                if !path.available() {
                    continue;
                }
                let mut out = vec![f32::NAN; n * n];
                gram_upper(&x, n, d, &mut out, path);
                mirror_upper(&mut out, n);
                for (k, (&g, &w)) in out.iter().zip(&want).enumerate() {
                    assert!((g as f64 - w).abs() < 1e-4 * (1.0 + w.abs()), "{path:?} n={n} d={d} at {k}: {g} vs {w}");
                }
            }
        }
    }

    /// The separately computed norms are bit-identical to the Gram diagonal on every path (the
    /// fused distance epilogue relies on it), and the fused epilogue equals converting the
    /// finished Gram matrix afterwards.
    #[test]
    fn norms_match_diagonal_and_fused_epilogue_matches() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        // 48 and 96: the last full AVX-512 tile (8 × 48) ends exactly at the end of the matrix
        // (an off-by-one assert panicked there, found by fuzzing the Python API).
        for &(n, d) in &[(1, 1), (9, 3), (17, 800), (61, 33), (48, 5), (96, 17)] {
            let x: Vec<f32> = (0..n * d).map(|_| rng.random_range(-1.0..1.0)).collect();
            for path in [KernelPath::Amx, KernelPath::Avx512, KernelPath::Avx2, KernelPath::Portable] {
                if !path.available() {
                    continue;
                }
                let mut g = vec![0.0; n * n];
                gram_upper(&x, n, d, &mut g, path);
                let mut nu = vec![0.0; n];
                squared_norms(&x, n, d, path, &mut nu);
                for i in 0..n {
                    assert_eq!(nu[i].to_bits(), g[i * n + i].to_bits(), "{path:?} n={n} d={d} row {i}");
                }
                let mut fused = vec![f32::NAN; n * n];
                gram_upper_into(&x, n, d, &mut fused, path, &mut GramScratch::default(), Some(&nu));
                for i in 0..n {
                    for j in i..n {
                        let s = nu[i] + nu[j] - 2.0 * g[i * n + j];
                        let want = if i != j && s > 0.0 { s } else { 0.0 };
                        assert_eq!(fused[i * n + j].to_bits(), want.to_bits(), "{path:?} ({i},{j})");
                    }
                }
            }
        }
    }

    /// `detect_f32` picks an available f32 path, and `detect` the AMX one exactly where it is
    /// available (the sampler's `distances = f32` knob relies on the first).
    #[test]
    fn detection_picks_available_paths() {
        let f32_path = KernelPath::detect_f32();
        assert!(f32_path != KernelPath::Amx && f32_path.available());
        assert_eq!(KernelPath::detect() == KernelPath::Amx, KernelPath::Amx.available());
        assert!(KernelPath::detect().available());
    }

    /// The two FMA paths accumulate in the same order, so they agree bit for bit.
    #[test]
    fn fma_paths_bit_identical() {
        if !(KernelPath::Avx512.available() && KernelPath::Avx2.available()) {
            return;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let (n, d) = (45, 33);
        let x: Vec<f32> = (0..n * d).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut a = vec![0.0; n * n];
        let mut b = vec![0.0; n * n];
        gram_upper(&x, n, d, &mut a, KernelPath::Avx512);
        gram_upper(&x, n, d, &mut b, KernelPath::Avx2);
        mirror_upper(&mut a, n);
        mirror_upper(&mut b, n);
        assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()));
    }
}
