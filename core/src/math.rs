//! The float functions the per-sample code calls, for a `no_std` build:
//! there `f32` and `f64` have no `exp`, `sqrt` or `round` of their own, and
//! this trait gives them `libm`'s. A file that uses them imports it only
//! without `std`; with `std` the standard library's own are called, so a
//! host build is unchanged.

/// `f32` functions through `libm`.
pub trait FloatMath32 {
    /// `e^x`.
    #[must_use]
    fn exp(self) -> Self;
    /// `e^x - 1`, exact near 0.
    #[must_use]
    fn exp_m1(self) -> Self;
    /// Square root.
    #[must_use]
    fn sqrt(self) -> Self;
    /// Hyperbolic tangent.
    #[must_use]
    fn tanh(self) -> Self;
    /// Sine.
    #[must_use]
    fn sin(self) -> Self;
    /// Nearest integer, halves away from zero.
    #[must_use]
    fn round(self) -> Self;
}

impl FloatMath32 for f32 {
    fn exp(self) -> Self {
        libm::expf(self)
    }
    fn exp_m1(self) -> Self {
        libm::expm1f(self)
    }
    fn sqrt(self) -> Self {
        libm::sqrtf(self)
    }
    fn tanh(self) -> Self {
        libm::tanhf(self)
    }
    fn sin(self) -> Self {
        libm::sinf(self)
    }
    fn round(self) -> Self {
        libm::roundf(self)
    }
}

/// `f64` functions through `libm`.
pub trait FloatMath64 {
    /// Nearest integer, halves away from zero.
    #[must_use]
    fn round(self) -> Self;
}

impl FloatMath64 for f64 {
    fn round(self) -> Self {
        libm::round(self)
    }
}
