//! The functions over slices, in place, on a chosen SIMD kernel. Each kernel runs the
//! scalar code on wider registers, and every kernel gives the scalar function's bits.
//! `tanh`, `logistic` and `exp` are branch-free, so their loops vectorise; `ln`, `sin`
//! and `cos` branch on their argument's range and run lane by lane.

use crate::simd::kernel_fn;

macro_rules! in_place {
    ($($(#[$meta:meta])* $name:ident => $scalar:path;)+) => {
        $(
            kernel_fn! {
                $(#[$meta])*
                pub fn $name(values: &mut [f64]) {
                    for v in values.iter_mut() {
                        *v = $scalar(*v);
                    }
                }
            }
        )+
    };
}

in_place! {
    /// `v ← tanh v` for every element.
    tanh => super::tanh_branch_free;
    /// `v ← logistic v` for every element.
    logistic => super::logistic;
    /// `v ← eᵛ` for every element.
    exp => super::exp;
    /// `v ← ln v` for every element.
    ln => super::ln;
    /// `v ← sin v` for every element.
    sin => super::sin;
    /// `v ← cos v` for every element.
    cos => super::cos;
}

kernel_fn! {
    /// `sines[i], cosines[i] ← sincos(angles[i])` over the shortest of the three slices.
    pub fn sincos(angles: &[f64], sines: &mut [f64], cosines: &mut [f64]) {
        for ((&a, s), c) in angles.iter().zip(sines.iter_mut()).zip(cosines.iter_mut()) {
            (*s, *c) = super::sincos(a);
        }
    }
}
