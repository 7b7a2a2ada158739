//! Points in the unit hypercube for Monte Carlo runs, each a pure function of (seed, run index),
//! so a run's inputs never depend on which thread ran it or in which chunk.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::ParamError;

/// How the unit hypercube is filled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sampling {
    /// Independent uniform draws: run `i` uses ChaCha8 stream `i` of the seed.
    Random,
    /// Latin hypercube: each dimension's `N` strata are each hit once, through a keyed
    /// permutation of the run index; the position inside the stratum from the run's stream.
    Lhs,
    /// Owen-scrambled Sobol sequence (Burley's hash-based scrambling), the seed choosing the
    /// scramble; best with `N` a power of two; at most 256 dimensions and 2³² runs.
    Sobol,
}

impl Sampling {
    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Sampling::Random => "random",
            Sampling::Lhs => "lhs",
            Sampling::Sobol => "sobol",
        }
    }

    /// Look a sampling up by name.
    pub fn from_name(name: &str) -> Result<Self, ParamError> {
        [Sampling::Random, Sampling::Lhs, Sampling::Sobol]
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| ParamError::invalid("--sampling", name, "must be one of random, lhs, sobol"))
    }

    /// Check that `samples` runs in `dims` dimensions fit the method.
    pub fn check(self, samples: u64, dims: usize) -> Result<(), ParamError> {
        if self == Sampling::Sobol {
            if dims > sobol_burley::NUM_DIMENSIONS as usize {
                return Err(ParamError::invalid(
                    "tolerances",
                    dims,
                    "sobol supports at most 256 toleranced parameters",
                ));
            }
            // Sobol' indices are 32-bit: runs 0 ..= 2^32 − 1.
            if samples > 1u64 << 32 {
                return Err(ParamError::invalid(
                    "samples",
                    samples,
                    "sobol supports at most 2^32 runs",
                ));
            }
        }
        Ok(())
    }
}

/// The stream of run `index`: ChaCha8 seeded with `seed`, stream number `index`.
pub fn run_stream(seed: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    rng
}

/// A uniform draw in the open interval (0, 1): 53 random bits, offset by half a unit in the last
/// place so that inverse CDFs stay finite.
fn open_unit(rng: &mut ChaCha8Rng) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// The point of run `index` of `samples` in `dims` dimensions, every coordinate in (0, 1).
pub fn unit_point(sampling: Sampling, seed: u64, index: u64, samples: u64, dims: usize) -> Vec<f64> {
    let mut rng = run_stream(seed, index);
    match sampling {
        Sampling::Random => (0..dims).map(|_| open_unit(&mut rng)).collect(),
        Sampling::Lhs => (0..dims)
            .map(|d| {
                let stratum = permute(index, samples, splitmix64(seed ^ splitmix64(d as u64 + 1)));
                let jitter = open_unit(&mut rng);
                (stratum as f64 + jitter) / samples as f64
            })
            .collect(),
        Sampling::Sobol => {
            let scramble = (splitmix64(seed) >> 32) as u32;
            (0..dims)
                .map(|d| {
                    // `sample` gives 24 significant bits in [0, 1): centre them in their cell.
                    let s = f64::from(sobol_burley::sample(index as u32, d as u32, scramble));
                    ((s * 16_777_216.0).floor() + 0.5) / 16_777_216.0
                })
                .collect()
        }
    }
}

/// SplitMix64's finaliser: a fast, well-mixed 64-bit hash.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A keyed bijection of `[0, n)`: a 4-round balanced Feistel network on the smallest even
/// number of bits that covers `n`, cycle-walking back into range. Written here because Latin
/// hypercube strata for millions of runs must be assigned in constant memory and by index
/// (no crate offers a keyed random-access permutation); the expected number of walks is < 4.
pub fn permute(index: u64, n: u64, key: u64) -> u64 {
    debug_assert!(index < n);
    if n <= 1 {
        return 0;
    }
    let bits = 64 - (n - 1).leading_zeros();
    let half = bits.div_ceil(2).max(1);
    let mask = (1u64 << half) - 1;
    let mut x = index;
    loop {
        let (mut l, mut r) = (x >> half, x & mask);
        for round in 0..4u64 {
            let f = splitmix64(key ^ (round << 58) ^ r) & mask;
            (l, r) = (r, l ^ f);
        }
        x = (l << half) | r;
        if x < n {
            return x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sobol_takes_exactly_two_to_the_32_runs_and_no_more() {
        assert!(Sampling::Sobol.check(1 << 32, 3).is_ok());
        let e = Sampling::Sobol.check((1 << 32) + 1, 3).unwrap_err().to_string();
        assert_eq!(e, "samples = 4294967297: sobol supports at most 2^32 runs");
        assert!(Sampling::Random.check((1 << 32) + 1, 3).is_ok());
    }

    #[test]
    fn permutation_is_a_bijection_for_awkward_sizes() {
        for n in [1u64, 2, 3, 7, 100, 1000, 1025] {
            let mut seen = vec![false; n as usize];
            for i in 0..n {
                let j = permute(i, n, 42) as usize;
                assert!(!seen[j], "n = {n}: {j} twice");
                seen[j] = true;
            }
        }
        // Different keys give different orders.
        assert_ne!(
            (0..10).map(|i| permute(i, 10, 1)).collect::<Vec<_>>(),
            (0..10).map(|i| permute(i, 10, 2)).collect::<Vec<_>>()
        );
    }

    #[test]
    fn lhs_hits_every_stratum_once_and_points_depend_only_on_the_index() {
        let n = 500;
        for d in 0..3 {
            let mut strata = vec![0; n as usize];
            for i in 0..n {
                let u = unit_point(Sampling::Lhs, 7, i, n, 3)[d];
                assert!(u > 0.0 && u < 1.0);
                strata[(u * n as f64) as usize] += 1;
            }
            assert!(strata.iter().all(|&c| c == 1), "dimension {d}");
        }
        for s in [Sampling::Random, Sampling::Lhs, Sampling::Sobol] {
            assert_eq!(unit_point(s, 7, 123, 1000, 4), unit_point(s, 7, 123, 1000, 4));
            assert_ne!(
                unit_point(s, 7, 123, 1000, 4),
                unit_point(s, 8, 123, 1000, 4),
                "{s:?}: the seed matters"
            );
        }
    }

    #[test]
    fn random_and_sobol_are_uniform_enough() {
        // Mean of N uniforms: 0.5 ± 0.29/√N; Sobol's is far closer.
        let n = 4096;
        for (s, tol) in [
            (Sampling::Random, 4.0 * 0.29 / (n as f64).sqrt()),
            (Sampling::Sobol, 1e-3),
        ] {
            let mean = (0..n).map(|i| unit_point(s, 3, i, n, 2)[1]).sum::<f64>() / n as f64;
            assert!((mean - 0.5).abs() < tol, "{s:?}: {mean}");
        }
    }
}
