//! Standard normal deviates for the MEKF's Monte Carlo tests (Box–Muller on
//! a seeded ChaCha8, so every test run draws the same numbers).

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One standard normal deviate.
pub fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Three independent standard normal deviates (x, y, z in that order).
pub fn gaussian3(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::from_fn(|_, _| gaussian(rng))
}
