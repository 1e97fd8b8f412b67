//! Element-wise slice kernels, compiled three times: portable, for AVX2+FMA and for AVX-512,
//! picked at run time.
//!
//! Rust never fuses `a * b + c` into an FMA on its own, so all versions give bit-identical
//! results; the wide ones only process 8 or 16 lanes at a time.

/// Defines `fn name(args)` whose body runs in an AVX-512- or AVX2+FMA-compiled copy when the CPU has it.
macro_rules! multiversion {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $body:block) => {
        $(#[$m])*
        $vis fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn imp($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2,fma")]
                unsafe fn widest($($arg: $ty),*) {
                    imp($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn wide($($arg: $ty),*) {
                    imp($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU supports the features `widest` was compiled for.
                    return unsafe { widest($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                    // SAFETY: the CPU supports the features `wide` was compiled for.
                    return unsafe { wide($($arg),*) };
                }
            }
            imp($($arg),*)
        }
    };
}
pub(crate) use multiversion;

multiversion! {
    /// `y[r][j] = max(y[r][j] + b[j], 0)` for every row `r` of width `b.len()`.
    pub fn bias_relu(y: &mut [f32], b: &[f32]) {
        for row in y.chunks_exact_mut(b.len()) {
            for (v, &bj) in row.iter_mut().zip(b) {
                *v = (*v + bj).max(0.0);
            }
        }
    }
}

multiversion! {
    /// `y[r][j] += b[j]` for every row `r` of width `b.len()`.
    pub fn bias_add(y: &mut [f32], b: &[f32]) {
        for row in y.chunks_exact_mut(b.len()) {
            for (v, &bj) in row.iter_mut().zip(b) {
                *v += bj;
            }
        }
    }
}

multiversion! {
    /// `d = 0` where the ReLU output `y ≤ 0`, branch-free.
    pub fn relu_backward(y: &[f32], d: &mut [f32]) {
        for (d, &y) in d.iter_mut().zip(y) {
            *d = if y > 0.0 { *d } else { 0.0 };
        }
    }
}

multiversion! {
    /// `d *= 1 − y²` (tanh's derivative in terms of its output `y`).
    pub fn tanh_backward(y: &[f32], d: &mut [f32]) {
        for (d, &y) in d.iter_mut().zip(y) {
            *d *= 1.0 - y * y;
        }
    }
}

multiversion! {
    /// `g[j] = Σ_r d[r][j]` over the rows of width `g.len()` (a bias gradient).
    pub fn column_sums(d: &[f32], g: &mut [f32]) {
        g.fill(0.0);
        for row in d.chunks_exact(g.len()) {
            for (g, &x) in g.iter_mut().zip(row) {
                *g += x;
            }
        }
    }
}

multiversion! {
    /// `t ← t + tau·(s − t)`.
    fn lerp_serial(t: &mut [f32], s: &[f32], tau: f32) {
        for (t, &s) in t.iter_mut().zip(s) {
            *t += tau * (s - *t);
        }
    }
}

/// `t ← t + tau·(s − t)`, in two halves on two threads when the slices are long and the
/// process may use more than one thread (element-wise, so the result is the same).
pub fn lerp(t: &mut [f32], s: &[f32], tau: f32) {
    if crate::matmul::threads() > 1 && t.len() >= PARALLEL_MIN {
        let h = t.len() / 2;
        let ((t0, t1), (s0, s1)) = (t.split_at_mut(h), s.split_at(h));
        rayon::join(|| lerp_serial(t0, s0, tau), || lerp_serial(t1, s1, tau));
    } else {
        lerp_serial(t, s, tau)
    }
}

/// Slices at least this long are worth splitting across two threads.
pub(crate) const PARALLEL_MIN: usize = 32 * 1024;
