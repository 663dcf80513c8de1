//! A function's value at its last argument, kept: the decay factors of a
//! filter whose time constant and sample period rarely change then cost a
//! comparison a sample instead of an `expf` (about 25 instructions; 200 a
//! sample in all before). The value is the function's own, bit for bit.

/// The last argument's bits and the value there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Memo {
    argument_bits: u32,
    value: f32,
}

impl Default for Memo {
    fn default() -> Self {
        // No argument has these bits but this NaN, whose value is NaN anyway.
        Self {
            argument_bits: f32::NAN.to_bits(),
            value: f32::NAN,
        }
    }
}

impl Memo {
    /// `f(x)`, computed only when `x` differs from the last argument.
    pub fn get(&mut self, x: f32, f: fn(f32) -> f32) -> f32 {
        if x.to_bits() != self.argument_bits {
            self.argument_bits = x.to_bits();
            self.value = f(x);
        }
        self.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_value_is_the_functions_and_follows_the_argument() {
        let mut memo = Memo::default();
        assert_eq!(memo.get(-0.15, f32::exp), (-0.15_f32).exp());
        assert_eq!(memo.get(-0.15, f32::exp), (-0.15_f32).exp());
        assert_eq!(memo.get(0.5, f32::exp), 0.5_f32.exp());
        assert!(memo.get(f32::NAN, f32::exp).is_nan());
        assert_eq!(memo.get(0.0, f32::exp_m1), 0.0);
    }
}
