//! Runtime choice of wider vector instructions. Only plain IEEE additions, multiplications
//! and divisions are vectorised (Rust never fuses them into FMAs), so every kernel gives
//! the same bits on every machine: a cluster of mixed CPUs still agrees exactly.

/// Which implementation of a hot loop to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// The widest this CPU supports.
    Auto,
    /// Baseline instructions only (used by tests to compare against `Auto`).
    Portable,
}

/// Whether this CPU runs AVX2 code (the check is cached by the standard library).
#[cfg(target_arch = "x86_64")]
pub fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// Other architectures run the portable kernels.
#[cfg(not(target_arch = "x86_64"))]
pub fn has_avx2() -> bool {
    false
}

/// Whether this CPU runs AVX-512 (foundation) code.
#[cfg(target_arch = "x86_64")]
pub fn has_avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
}

/// Defines `fn name(kernel: Kernel, args…)` whose body is compiled three times, for the
/// baseline target, with AVX2 and with AVX-512, and runs the widest copy the CPU has.
/// Bodies must be plain loops over independent elements, so all copies round alike.
macro_rules! kernel_fn {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $body:block) => {
        $crate::simd::kernel_fn! {
            $(#[$meta])* $vis fn $name($($arg: $ty),*) -> () $body
        }
    };
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) -> $ret:ty $body:block) => {
        $(#[$meta])*
        // Kernels take their slices one by one, so that the loops see plain arrays.
        #[allow(clippy::too_many_arguments)]
        $vis fn $name(kernel: $crate::simd::Kernel, $($arg: $ty),*) -> $ret {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn portable($($arg: $ty),*) -> $ret $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            #[allow(clippy::too_many_arguments)]
            fn avx2($($arg: $ty),*) -> $ret {
                portable($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f")]
            #[allow(clippy::too_many_arguments)]
            fn avx512($($arg: $ty),*) -> $ret {
                portable($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if kernel == $crate::simd::Kernel::Auto {
                if $crate::simd::has_avx512() {
                    // SAFETY: the CPU supports AVX-512F, as checked just above.
                    return unsafe { avx512($($arg),*) };
                }
                if $crate::simd::has_avx2() {
                    // SAFETY: the CPU supports AVX2, as checked just above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            let _ = kernel;
            portable($($arg),*)
        }
    };
}
pub(crate) use kernel_fn;
