//! Body force per unit mass in the computational frame, g_eff(t) (docs/method.md §1, §12.4).
//!
//! In an inertial frame g_eff = g = (0, −g). In a tank that sways as X_s = a0(1 − cos ωt),
//! the tank-fixed frame adds the inertial force −Ẍ_s e_x, Ẍ_s = a0 ω² cos ωt. The frame is a
//! property of the case; every method reads g_eff(t) through this type. Imports nothing.

/// g_eff(t) in m/s².
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BodyForce {
    /// Constant acceleration, e.g. (0, −g) or zero for the cavity.
    Constant([f64; 2]),
    /// Tank-fixed frame of a tank swaying as X_s = a0(1 − cos ωt): g_eff = (−a0ω² cos ωt, −g).
    Sway {
        /// Gravity g (m/s²), acting along −y.
        g: f64,
        /// Sway amplitude a0 (m).
        a0: f64,
        /// Angular frequency ω (rad/s).
        omega: f64,
    },
}

impl BodyForce {
    /// g_eff at time `t` (s).
    #[inline]
    pub fn at(&self, t: f64) -> [f64; 2] {
        match *self {
            BodyForce::Constant(g) => g,
            BodyForce::Sway { g, a0, omega } => [-a0 * omega * omega * (omega * t).cos(), -g],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sway_frame_force_is_minus_tank_acceleration() {
        let f = BodyForce::Sway { g: 9.81, a0: 0.05, omega: 4.0 };
        // Ẍ_s by central difference of X_s = a0(1 − cos ωt)
        let xs = |t: f64| 0.05 * (1.0 - (4.0 * t).cos());
        for &t in &[0.0, 0.3, 1.7] {
            let d = 1e-4;
            let acc = (xs(t + d) - 2.0 * xs(t) + xs(t - d)) / (d * d);
            assert!((f.at(t)[0] + acc).abs() < 1e-5, "t = {t}");
            assert_eq!(f.at(t)[1], -9.81);
        }
        assert_eq!(BodyForce::Sway { g: 9.81, a0: 0.0, omega: 4.0 }.at(0.2), [0.0, -9.81]);
    }
}
