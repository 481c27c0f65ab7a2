//! Distortion risk measures (in progress).
use serde::{Deserialize, Serialize};

/// Which distortion of the return distribution the advantage uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Distortion {
    /// The plain mean (β ignored).
    Neutral,
    /// Wang: `g(τ) = Φ(Φ⁻¹(τ) + β)`, β ∈ [−1, 1], β > 0 risk-averse.
    Wang,
    /// CVaR: `g(τ) = min(τ/β, 1)`, β ∈ (0, 1], 1 = neutral.
    Cvar,
}
