//! The float functions the per-sample code calls, for a `no_std` build:
//! there `f32` and `f64` have no `exp`, `sqrt` or `round` of their own, and
//! this trait gives them `libm`'s. A file that uses them imports it only
//! without `std`; with `std` the standard library's own are called, so a
//! host build is unchanged. And [`Clamp`], bounds in one comparison each.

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

/// `max`, `min` and `clamp` against bounds that are numbers (a constant, a
/// validated threshold or setting): then each equals the standard one for
/// every `self`, NaN included (a NaN gives the bound to `at_least` and
/// `at_most`, and stays NaN through `within`), in one comparison, where the
/// standard ones also handle a NaN bound (and `clamp` checks its order) on
/// every call, some ten instructions a sample point of the pipeline.
pub trait Clamp {
    /// `self.max(floor)`, `floor` a number.
    #[must_use]
    fn at_least(self, floor: Self) -> Self;
    /// `self.min(ceiling)`, `ceiling` a number.
    #[must_use]
    fn at_most(self, ceiling: Self) -> Self;
    /// `self.clamp(low, high)`, `low <= high` numbers.
    #[must_use]
    fn within(self, low: Self, high: Self) -> Self;
}

impl Clamp for f32 {
    #[inline]
    fn at_least(self, floor: Self) -> Self {
        if self > floor { self } else { floor }
    }
    #[inline]
    fn at_most(self, ceiling: Self) -> Self {
        if self < ceiling { self } else { ceiling }
    }
    #[inline]
    fn within(self, low: Self, high: Self) -> Self {
        // The comparisons' order keeps a NaN: one `maxss` and one `minss`.
        let raised = if low > self { low } else { self };
        if high < raised { high } else { raised }
    }
}

/// `a.signum() == b.signum()` for numbers, as one test of their sign bits.
#[inline]
pub fn same_sign(a: f32, b: f32) -> bool {
    a.is_sign_negative() == b.is_sign_negative()
}

#[cfg(test)]
mod tests {
    use super::{Clamp, same_sign};

    #[test]
    fn same_sign_is_the_signums_equality_for_numbers() {
        let values = [
            f32::NEG_INFINITY,
            -2.0,
            -0.0,
            0.0,
            1e-30,
            3.0,
            f32::INFINITY,
        ];
        for a in values {
            for b in values {
                assert_eq!(same_sign(a, b), a.signum() == b.signum(), "{a} {b}");
            }
        }
    }

    #[test]
    fn bounds_equal_the_standard_ones_for_every_value() {
        let values = [
            f32::NAN,
            f32::NEG_INFINITY,
            -3.5,
            -1.0,
            -0.25,
            0.0,
            0.25,
            1.0,
            7.0,
            f32::INFINITY,
        ];
        for x in values {
            for bound in [-1.0, 0.0, 0.25, 5.0] {
                assert_eq!(
                    x.at_least(bound).to_bits(),
                    x.max(bound).to_bits(),
                    "{x} {bound}"
                );
                assert_eq!(
                    x.at_most(bound).to_bits(),
                    x.min(bound).to_bits(),
                    "{x} {bound}"
                );
            }
            let within = x.within(-1.0, 1.0);
            let clamp = x.clamp(-1.0, 1.0);
            assert!(within.to_bits() == clamp.to_bits(), "{x}: {within} {clamp}");
        }
    }
}
