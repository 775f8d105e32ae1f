//! Hidden-layer activation functions, named as in the policy metadata.

use serde::{Deserialize, Serialize};

/// Activation applied after every hidden dense layer (never after the output layer).
///
/// The definitions match `jax.nn` / `flax.linen`: `swish(x) = x * sigmoid(x)` (a.k.a. SiLU) and
/// `elu(x) = x` for `x > 0`, else `exp(x) - 1` (alpha = 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// `max(x, 0)`.
    Relu,
    /// `tanh(x)`.
    Tanh,
    /// `x * sigmoid(x)`.
    Swish,
    /// `x` if `x > 0`, else `exp(x) - 1`.
    Elu,
}

impl Activation {
    /// The metadata name (`"relu"`, `"tanh"`, `"swish"`, `"elu"`).
    pub fn name(self) -> &'static str {
        match self {
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
            Activation::Swish => "swish",
            Activation::Elu => "elu",
        }
    }

    /// Applies the activation to one value.
    #[inline]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Activation::Relu => x.max(0.0),
            Activation::Tanh => x.tanh(),
            Activation::Swish => x / (1.0 + (-x).exp()),
            Activation::Elu => {
                if x > 0.0 {
                    x
                } else {
                    x.exp_m1()
                }
            }
        }
    }

    /// Applies the activation in place; the match is hoisted out of the loop so that ReLU vectorises.
    #[inline]
    pub fn apply_slice(self, xs: &mut [f32]) {
        match self {
            Activation::Relu => xs.iter_mut().for_each(|x| *x = x.max(0.0)),
            other => xs.iter_mut().for_each(|x| *x = other.apply(*x)),
        }
    }
}
