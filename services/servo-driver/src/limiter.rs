//! Step and rate limit of the drive target, shared by both bus kinds.

/// Step and rate limit of the drive target.
#[derive(Clone, Copy, Debug)]
pub struct Limiter {
    /// Largest step per cycle [rad] (the smaller of `max_step` and `max_rate · T_d`).
    pub max_step: f64,
    /// The last target, once there is one.
    pub last: Option<f64>,
}

impl Limiter {
    /// A limiter with no target yet.
    pub fn new(max_step: f64) -> Self {
        Limiter {
            max_step,
            last: None,
        }
    }

    /// The target for command `theta_c`, and whether it was limited.
    pub fn apply(&mut self, theta_c: f64) -> (f64, bool) {
        let Some(last) = self.last else {
            if theta_c.is_finite() {
                self.last = Some(theta_c);
            }
            return (theta_c, false);
        };
        if !theta_c.is_finite() {
            return (last, true);
        }
        let step = theta_c - last;
        // within the limits the command passes through untouched, to the bit
        let out = if step.abs() <= self.max_step {
            theta_c
        } else {
            last + step.signum() * self.max_step
        };
        self.last = Some(out);
        (out, out != theta_c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_limited_and_nan_holds() {
        let mut l = Limiter {
            max_step: 0.125,
            last: Some(1.0),
        };
        assert_eq!(l.apply(1.0625), (1.0625, false));
        assert_eq!(l.apply(2.0), (1.1875, true));
        assert_eq!(l.apply(f64::NAN), (1.1875, true));
        // within the limit a command passes to the bit
        let c = 1.1875 - 0.1 + 1e-12;
        assert_eq!(l.apply(c).0.to_bits(), c.to_bits());
    }
}
