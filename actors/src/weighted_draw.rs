//! Drawing an index with probability proportional to a weight, shared by the draws that follow a
//! running success rate (the adaptive head-start lengths, the object curriculum's targets).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// An index of `weights` drawn with probability proportional to its weight, from one uniform draw
/// of `rng`. The weights must be finite and non-negative with a positive sum (callers check or
/// build them so); a zero weight is never drawn.
pub fn weighted_index(rng: &mut ChaCha8Rng, weights: &[f64]) -> usize {
    let mut pick = rng.random_range(0.0..weights.iter().sum::<f64>());
    for (i, w) in weights.iter().enumerate() {
        if pick < *w {
            return i;
        }
        pick -= w;
    }
    // Rounding can leave `pick` just past the last weight.
    weights.iter().rposition(|w| *w > 0.0).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    #[test]
    fn draws_follow_the_weights_and_skip_zero_weights() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let weights = [0.0, 3.0, 0.0, 1.0, 0.0];
        let mut counts = [0usize; 5];
        for _ in 0..4000 {
            counts[weighted_index(&mut rng, &weights)] += 1;
        }
        assert_eq!(counts[0] + counts[2] + counts[4], 0, "zero weights drawn: {counts:?}");
        // Binomial(4000, 0.75): mean 3000, sd 27; 2900 is 3.7 sd below.
        assert!(counts[1] > 2900 && counts[3] > 900, "{counts:?}");
    }
}
