//! The functions over slices, in place, on a chosen SIMD kernel. Each kernel runs the
//! scalar code on wider registers, and every kernel gives the scalar function's bits.
//! `tanh`, `logistic` and `exp` are branch-free, so their loops vectorise, and so does
//! `sincos` for angles below π/4; `ln`, `sin` and `cos` branch on their argument's range
//! and run lane by lane.

use crate::simd::kernel_fn;

macro_rules! in_place {
    ($($(#[$meta:meta])* $name:ident => $($scalar:ident)::+ $(::<$r:ident>)?;)+) => {
        $(
            kernel_fn! {
                $(#[$meta])*
                pub fn $name<R>(values: &mut [f64]) {
                    for v in values.iter_mut() {
                        *v = $($scalar)::+ $(::<$r>)?(*v);
                    }
                }
            }
        )+
    };
}

in_place! {
    /// `v ← tanh v` for every element.
    tanh => super::tanh_branch_free_with::<R>;
    /// `v ← logistic v` for every element.
    logistic => super::logistic_with::<R>;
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
    /// `sines[i], cosines[i] ← sincos(angles[i])` over the shortest of the three slices,
    /// eight at a time through [`super::sincos_lanes`] (which vectorises).
    pub fn sincos(angles: &[f64], sines: &mut [f64], cosines: &mut [f64]) {
        let n = angles.len().min(sines.len()).min(cosines.len());
        let (angles, sines, cosines) = (&angles[..n], &mut sines[..n], &mut cosines[..n]);
        let groups = angles
            .chunks_exact(8)
            .zip(sines.chunks_exact_mut(8))
            .zip(cosines.chunks_exact_mut(8));
        for ((a, s), c) in groups {
            let a: &[f64; 8] = a.try_into().expect("chunks of eight");
            let (group_sines, group_cosines) = super::sincos_lanes(a);
            s.copy_from_slice(&group_sines);
            c.copy_from_slice(&group_cosines);
        }
        let done = n - n % 8;
        for i in done..n {
            (sines[i], cosines[i]) = super::sincos(angles[i]);
        }
    }
}
