//! A tiny deterministic generator for the unit tests (Numerical Recipes' linear congruential
//! generator): the same sequence on every platform, without a dependency.

pub(crate) struct Lcg(u32);

impl Lcg {
    pub fn new(seed: u32) -> Self {
        Self(seed)
    }

    /// The next state.
    pub fn next_u32(&mut self) -> u32 {
        self.0 = self.0.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        self.0
    }

    /// Uniform in [−1, 1) on a grid of 2⁻²³ (the state's top 24 bits).
    pub fn symmetric(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 / (1u32 << 23) as f32 - 1.0
    }
}
