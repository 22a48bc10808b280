//! A small deterministic pseudo-random number generator.

use serde::{Deserialize, Serialize};

/// splitmix64 step: advances `state` and returns the next output.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256** generator seeded through splitmix64, with a cached second
/// normal deviate. Same seed, same sequence, on every platform; the full
/// state is serialisable so a simulation can be checkpointed and resumed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rng {
    s: [u64; 4],
    spare_normal: Option<f64>,
}

impl Rng {
    /// Creates a generator from a 64-bit seed (any value, including 0).
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Rng {
            s,
            spare_normal: None,
        }
    }

    /// Next 64 uniformly distributed bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform deviate in [0, 1) built from the top 53 bits of
    /// [`Rng::next_u64`].
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal deviate (mean 0, variance 1) by the Box–Muller
    /// transform; the second value of each pair is cached in the state.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        // 1 - u is in (0, 1], so the logarithm is finite.
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare_normal = Some(r * s);
        r * c
    }

    /// Derives an independent child generator for `stream` (e.g. one per
    /// sensor). Advances `self` by one step, so successive calls with the
    /// same `stream` also give different children; the whole tree is
    /// deterministic given the root seed.
    pub fn split(&mut self, stream: u64) -> Rng {
        let mut mix = stream ^ 0xD1B5_4A32_D192_ED03;
        let seed = self.next_u64() ^ splitmix64(&mut mix);
        Rng::new(seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_sequence() {
        // splitmix64 from state 0 has well-known first outputs.
        let mut sm = 0u64;
        assert_eq!(splitmix64(&mut sm), 0xE220_A839_7B1D_CDAF);
        assert_eq!(splitmix64(&mut sm), 0x6E78_9E6A_A1B9_65F4);
        // xoshiro256** with state [1, 2, 3, 4]: reference outputs from the
        // authors' C implementation.
        let mut r = Rng {
            s: [1, 2, 3, 4],
            spare_normal: None,
        };
        let got: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        assert_eq!(got, vec![11520, 0, 1509978240]);
    }

    #[test]
    fn deterministic_for_seed() {
        let mut a = Rng::new(42);
        let mut b = Rng::new(42);
        let mut c = Rng::new(43);
        let va: Vec<u64> = (0..100).map(|_| a.next_u64()).collect();
        let vb: Vec<u64> = (0..100).map(|_| b.next_u64()).collect();
        let vc: Vec<u64> = (0..100).map(|_| c.next_u64()).collect();
        assert_eq!(va, vb);
        assert_ne!(va, vc);
        assert_eq!(a, b);
        let na: Vec<f64> = (0..11).map(|_| a.normal()).collect();
        let nb: Vec<f64> = (0..11).map(|_| b.normal()).collect();
        assert_eq!(na, nb);
        // A clone (as after deserialising a checkpoint) continues identically,
        // including a cached normal deviate.
        let mut d = a.clone();
        assert_eq!(a.normal(), d.normal());
        assert_eq!(a.uniform(), d.uniform());
    }

    #[test]
    fn uniform_range_and_moments() {
        let mut r = Rng::new(1);
        let n = 100_000;
        let v: Vec<f64> = (0..n).map(|_| r.uniform()).collect();
        assert!(v.iter().all(|&u| (0.0..1.0).contains(&u)));
        let m = crate::mean(&v);
        let var = crate::std_dev(&v).powi(2);
        assert!((m - 0.5).abs() < 0.005, "{m}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "{var}");
    }

    #[test]
    fn normal_moments() {
        let mut r = Rng::new(2024);
        let n = 100_000;
        let v: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let m = crate::mean(&v);
        let var = crate::std_dev(&v).powi(2);
        // Standard errors: 1/sqrt(n) ≈ 0.0032 for the mean, sqrt(2/n) ≈ 0.0045
        // for the variance; allow about 4 sigma.
        assert!(m.abs() < 0.013, "mean {m}");
        assert!((var - 1.0).abs() < 0.018, "var {var}");
        let within1 = v.iter().filter(|x| x.abs() < 1.0).count() as f64 / n as f64;
        assert!((within1 - 0.6827).abs() < 0.006, "{within1}");
        assert!(v.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn split_streams_are_distinct_and_deterministic() {
        let mut root1 = Rng::new(9);
        let mut root2 = Rng::new(9);
        let mut a1 = root1.split(0);
        let mut b1 = root1.split(1);
        let mut a2 = root2.split(0);
        assert_eq!(a1, a2);
        assert_ne!(a1, b1);
        let xa: Vec<u64> = (0..8).map(|_| a1.next_u64()).collect();
        let xb: Vec<u64> = (0..8).map(|_| b1.next_u64()).collect();
        let xa2: Vec<u64> = (0..8).map(|_| a2.next_u64()).collect();
        assert_eq!(xa, xa2);
        assert!(xa.iter().all(|v| !xb.contains(v)));
        // Child streams are uncorrelated with each other.
        let mut c = root1.split(2);
        let mut d = root1.split(3);
        let n = 50_000;
        let cov: f64 = (0..n).map(|_| c.normal() * d.normal()).sum::<f64>() / n as f64;
        assert!(cov.abs() < 0.02, "{cov}");
    }
}
