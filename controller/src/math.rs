//! The math backend: where `tanh` comes from.
//!
//! The gait is defined by `tanh`, so the function that computes it is part of what a
//! genome means. [`MathBackend::Libm`] is the default: `libm` is a pure-Rust port of
//! musl's libm, computed with IEEE-754 single-precision operations only, so it gives the
//! same bits on x86-64 and on every Cortex-M (soft-float or FPU). Rust never contracts
//! `a * b + c` into a fused multiply-add on its own, and nothing here enables fast-math,
//! so the sums around it are bit-reproducible too.
//!
//! [`MathBackend::Micromath`] (feature `micromath`) is a faster approximation for MCUs
//! without an FPU. It gives different bits, so a genome records which backend it was
//! evolved with and the [`Controller`](crate::Controller) refuses a genome made for the
//! other backend unless told otherwise.

/// Which implementation of `tanh` a genome was evolved with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "std", serde(rename_all = "lowercase"))]
pub enum MathBackend {
    /// `libm::tanhf`: bit-reproducible everywhere. The default.
    Libm,
    /// `tanh` from `micromath`'s `exp` approximation: faster without an FPU, not
    /// bit-identical to libm.
    Micromath,
}

impl MathBackend {
    /// The backend this build computes with: `Micromath` when the `micromath` feature
    /// is on, `Libm` otherwise.
    pub const NATIVE: MathBackend = if cfg!(feature = "micromath") {
        MathBackend::Micromath
    } else {
        MathBackend::Libm
    };

    /// The code stored in binary genome files.
    pub const fn code(self) -> u8 {
        match self {
            MathBackend::Libm => 1,
            MathBackend::Micromath => 2,
        }
    }

    /// The backend for a binary code, or `None` for an unknown one.
    pub const fn from_code(code: u8) -> Option<MathBackend> {
        match code {
            1 => Some(MathBackend::Libm),
            2 => Some(MathBackend::Micromath),
            _ => None,
        }
    }

    /// Whether this build can compute with this backend.
    pub const fn is_available(self) -> bool {
        match self {
            MathBackend::Libm => true,
            MathBackend::Micromath => cfg!(feature = "micromath"),
        }
    }

    /// A short lower-case name: `libm` or `micromath`.
    pub const fn name(self) -> &'static str {
        match self {
            MathBackend::Libm => "libm",
            MathBackend::Micromath => "micromath",
        }
    }

    /// `tanh(x)` with this backend. An unavailable backend falls back to libm; the
    /// controller never constructs one (see [`MathBackend::is_available`]).
    #[inline]
    pub fn tanh(self, x: f32) -> f32 {
        match self {
            MathBackend::Libm => libm::tanhf(x),
            #[cfg(feature = "micromath")]
            MathBackend::Micromath => micromath_tanh(x),
            #[cfg(not(feature = "micromath"))]
            MathBackend::Micromath => libm::tanhf(x),
        }
    }
}

impl core::fmt::Display for MathBackend {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// tanh(x) = sign(x) · (1 − 2 / (e^{2|x|} + 1)), written so that it cannot overflow:
/// for |x| > 9, tanh rounds to ±1 in f32 anyway.
#[cfg(feature = "micromath")]
fn micromath_tanh(x: f32) -> f32 {
    // Called through the trait: with `std`, `f32::exp` (the inherent method) would win.
    use micromath::F32Ext;
    let ax = if x < 0.0 { -x } else { x };
    if ax > 9.0 {
        return if x < 0.0 { -1.0 } else { 1.0 };
    }
    let t = 1.0 - 2.0 / (F32Ext::exp(2.0 * ax) + 1.0);
    if x < 0.0 { -t } else { t }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_unknown_codes_are_none() {
        for b in [MathBackend::Libm, MathBackend::Micromath] {
            assert_eq!(MathBackend::from_code(b.code()), Some(b));
        }
        assert_eq!(MathBackend::from_code(0), None);
        assert_eq!(MathBackend::from_code(3), None);
    }

    #[test]
    fn libm_tanh_is_odd_and_saturates() {
        for x in [0.0f32, 0.01, 0.5, 1.0, 3.0, 20.0] {
            let t = MathBackend::Libm.tanh(x);
            assert_eq!(MathBackend::Libm.tanh(-x).to_bits(), (-t).to_bits());
        }
        assert_eq!(MathBackend::Libm.tanh(50.0), 1.0);
    }

    #[cfg(feature = "micromath")]
    #[test]
    fn micromath_tanh_is_close_to_libm() {
        let mut x = -6.0f32;
        while x < 6.0 {
            let d = (micromath_tanh(x) - libm::tanhf(x)).abs();
            assert!(d < 2e-3, "x={x} d={d}");
            x += 0.01;
        }
    }
}
