//! The activations: the enum a network names and the scalar functions every kernel shares
//! (branch-free, so the loops that call them vectorise).
use serde::{Deserialize, Serialize};

/// The nonlinearity applied after every hidden layer (the last layer stays linear).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// ELU with alpha = 1: `x` for `x > 0`, else `exp(x) - 1`.
    Elu,
    /// Hyperbolic tangent.
    Tanh,
    /// `max(x, 0)`; its derivative at 0 is taken as 0 (as PyTorch does).
    Relu,
}

impl Activation {
    /// Applies the activation to one number (the same arithmetic as the batched kernels).
    #[inline(always)]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Activation::Elu => elu(x),
            Activation::Tanh => tanh(x),
            Activation::Relu => relu(x),
        }
    }
}

// NaN inputs give NaN outputs.

/// `e^x` for f32 (within about 2 ulp; inputs are clamped to [-87, 88], so very negative inputs
/// give about 1.6e-38 instead of 0). Cody-Waite reduction `x = n ln2 + r`, a degree-7 Taylor
/// polynomial for `e^r` on `|r| <= ln2/2`, and `2^n` built from its exponent bits.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split into a part with few mantissa bits (so n * LN2_HI is exact) and the rest.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // 1.5 * 2^23: adding it rounds to an integer, which then sits in the low mantissa bits.
    const MAGIC: f32 = 12_582_912.0;
    let x = if x < -87.0 { -87.0 } else { x };
    let x = if x > 88.0 { 88.0 } else { x };
    let t = x * LOG2E + MAGIC;
    let n = t - MAGIC;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    let ni = (t.to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
    let scale = f32::from_bits((ni.wrapping_add(127) << 23) as u32);
    p * scale
}

/// `e^x - 1`, accurate also near 0 (a Taylor polynomial for `|x| < 0.35`, `exp(x) - 1` beyond).
#[inline(always)]
pub fn expm1(x: f32) -> f32 {
    let small = x
        * (1.0
            + x * (0.5
                + x * (1.0 / 6.0
                    + x * (1.0 / 24.0
                        + x * (1.0 / 120.0
                            + x * (1.0 / 720.0 + x * (1.0 / 5040.0 + x * (1.0 / 40320.0))))))));
    let big = exp(x) - 1.0;
    if x.abs() < 0.35 { small } else { big }
}

/// ELU with alpha = 1.
#[inline(always)]
pub fn elu(x: f32) -> f32 {
    let neg = expm1(if x > 0.0 { 0.0 } else { x });
    // `x <= 0` is false for NaN, so NaN passes through.
    if x <= 0.0 { neg } else { x }
}

/// ELU's derivative from its output: 1 for y > 0, else exp(x) = y + 1.
#[inline(always)]
pub(super) fn elu_grad(y: f32) -> f32 {
    if y > 0.0 { 1.0 } else { y + 1.0 }
}

/// `tanh(x) = expm1(2|x|) / (expm1(2|x|) + 2)` with the sign of x (|x| clamped at 9, where
/// tanh is 1 in f32).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let a = x.abs();
    let a = if a > 9.0 { 9.0 } else { a };
    let e = expm1(2.0 * a);
    (e / (e + 2.0)).copysign(x)
}

#[inline(always)]
pub(super) fn tanh_grad(y: f32) -> f32 {
    1.0 - y * y
}

/// `max(x, 0)`, NaN passing through.
#[inline(always)]
pub fn relu(x: f32) -> f32 {
    if x < 0.0 { 0.0 } else { x }
}

#[inline(always)]
pub(super) fn relu_grad(y: f32) -> f32 {
    if y > 0.0 { 1.0 } else { 0.0 }
}
