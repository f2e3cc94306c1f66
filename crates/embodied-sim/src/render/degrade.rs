//! Sensor degradation of a rendered row: additive Gaussian noise or a corrupted row (a
//! wireless link's dropout, uniform random values), then clamping to `[0, 1]`.
//!
//! Each image row draws from its own ChaCha8 stream (key `seed`, stream = row index),
//! always from column 0, so the result depends neither on the thread count nor on the
//! region rendered.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::RenderParams;

/// Noise or corruption of image row `v` (values from column `x0` on, `channels` per
/// pixel), then clamping to `[0, 1]`. The row's stream is drawn from column 0, so a
/// region gets the full render's values.
pub(crate) fn degrade_row(
    params: &RenderParams,
    values: &mut [f32],
    channels: usize,
    v: usize,
    x0: usize,
    seed: u64,
) {
    let sigma = params.noise_sigma;
    let p = params.corrupted_row_probability;
    if sigma > 0.0 || p > 0.0 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(v as u64);
        let lo = x0 * channels;
        if p > 0.0 && rng.random::<f64>() < p {
            for _ in 0..lo {
                let _: f32 = rng.random();
            }
            for x in values.iter_mut() {
                *x = rng.random::<f32>();
            }
        } else if sigma > 0.0 {
            for _ in 0..lo {
                let _: f32 = StandardNormal.sample(&mut rng);
            }
            for x in values.iter_mut() {
                let z: f32 = StandardNormal.sample(&mut rng);
                *x += sigma * z;
            }
        }
    }
    for x in values.iter_mut() {
        *x = x.clamp(0.0, 1.0);
    }
}
