//! The virtual coupling of section 4.2.2: a spring K_vc = 2 delta / T with zero damping between
//! the device position and the environment's input (a massless proxy).
//!
//! With an impedance environment (position in, force out), the proxy position x_p solves the
//! force balance K_vc (x_d - x_p) + F(x_p) = 0 at each sample, where F is the environment's
//! force probed around its current state. The solve is bounded: a bracket is found by
//! doubling steps from the device position (at most 20 doublings), then safeguarded secant /
//! bisection (Illinois variant of regula falsi) for at most `max_iterations`; the best point
//! so far is used if the budget runs out. The force rendered is then -K_vc (x_d - x_p).

/// The virtual coupling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualCoupling {
    /// Coupling stiffness K_vc [N/m].
    pub stiffness: f64,
    /// Iteration budget of the proxy solve.
    pub max_iterations: u32,
}

impl VirtualCoupling {
    /// The coupling for available dissipation `delta` [N s/m] at period `t` [s]:
    /// K_vc = 2 delta / T.
    pub fn new(delta: f64, t: f64, max_iterations: u32) -> Self {
        Self {
            stiffness: 2.0 * delta / t,
            max_iterations,
        }
    }

    /// Proxy position [m] for device position `x_d` [m] and environment force `f(x)` [N].
    pub fn proxy(&self, x_d: f64, f: impl Fn(f64) -> f64) -> f64 {
        let k = self.stiffness;
        let r = |x: f64| k * (x_d - x) + f(x);
        let r0 = r(x_d);
        if r0 == 0.0 || !r0.is_finite() {
            return x_d;
        }
        // r decreases with x for a spring-like environment: the root lies on the side of r0
        let dir = r0.signum();
        let mut step = (r0.abs() / k).max(1e-12);
        let (mut a, mut ra) = (x_d, r0);
        let (mut b, mut rb) = (x_d, r0);
        let mut found = false;
        for _ in 0..20 {
            b = x_d + dir * step;
            rb = r(b);
            if rb.signum() != ra.signum() {
                found = true;
                break;
            }
            a = b;
            ra = rb;
            step *= 2.0;
        }
        if !found {
            return if ra.abs() < rb.abs() { a } else { b };
        }
        let mut side = 0i8;
        for _ in 0..self.max_iterations {
            let c = (a * rb - b * ra) / (rb - ra);
            let rc = r(c);
            if rc == 0.0 || (b - a).abs() < 1e-15 {
                return c;
            }
            if rc.signum() == rb.signum() {
                b = c;
                rb = rc;
                if side == -1 {
                    ra *= 0.5;
                }
                side = -1;
            } else {
                a = c;
                ra = rc;
                if side == 1 {
                    rb *= 0.5;
                }
                side = 1;
            }
        }
        if ra.abs() < rb.abs() { a } else { b }
    }

    /// Force on the device [N] for device position `x_d` and proxy `x_p`.
    #[inline]
    pub fn force(&self, x_d: f64, x_p: f64) -> f64 {
        -self.stiffness * (x_d - x_p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coupling_in_series_with_a_wall_is_the_series_spring() {
        // K_vc = 2 * 0.5 / 1e-3 = 1000 N/m in series with a 3000 N/m wall at 0: 750 N/m
        let c = VirtualCoupling::new(0.5, 1e-3, 40);
        assert!((c.stiffness - 1000.0).abs() < 1e-9);
        let wall = |x: f64| if x > 0.0 { -3000.0 * x } else { 0.0 };
        let xd = 0.002;
        let xp = c.proxy(xd, wall);
        assert!((xp - 0.0005).abs() < 1e-12, "{xp}");
        assert!((c.force(xd, xp) + 750.0 * xd).abs() < 1e-9);
        // outside the wall the proxy follows the device
        assert!((c.proxy(-0.001, wall) + 0.001).abs() < 1e-15);
        // an attracting environment pulls the proxy ahead of the device
        let pull = |_x: f64| 0.1;
        assert!((c.proxy(0.0, pull) - 1e-4).abs() < 1e-12);
    }
}
