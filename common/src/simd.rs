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
