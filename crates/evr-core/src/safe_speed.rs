//! Choosing the safe contact speed `v_s` in embodied units (3.6).

use crate::error::{Error, Result};

/// (3.6.1) Multiples of the touch target's size: a designer who wants contact at
/// `speed_mps` on a target `target_m` wide sets `v_s = (speed/target) d` per second; the
/// robot converts with its estimate `d/b` of the target's width in embodied units.
/// Returns `v_s` in embodied units per second. Example: 0.2 m/s on a 0.5 m target is
/// 0.4 target widths per second.
///
/// # Errors
/// [`Error::InvalidArgument`] on non-positive or non-finite arguments.
pub fn from_target_size(speed_mps: f64, target_m: f64, d_over_b: f64) -> Result<f64> {
    all_positive([
        ("speed_mps", speed_mps),
        ("target_m", target_m),
        ("d_over_b", d_over_b),
    ])?;
    Ok(speed_mps / target_m * d_over_b)
}

/// (3.6.2) Multiples of the maximum force: with constant deceleration over
/// `decel_time_s` on contact, the mean deceleration `v_s / T` must not exceed `alpha`
/// times the largest acceleration `u_max` the robot's own actuators produce (embodied
/// units), so `v_s <= alpha T u_max`. Returns that bound (embodied units per second).
///
/// # Errors
/// [`Error::InvalidArgument`] on non-positive or non-finite arguments.
pub fn from_max_force(alpha: f64, decel_time_s: f64, u_max: f64) -> Result<f64> {
    all_positive([
        ("alpha", alpha),
        ("decel_time_s", decel_time_s),
        ("u_max", u_max),
    ])?;
    Ok(alpha * decel_time_s * u_max)
}

/// `Ok` when every value is finite and `> 0`, else the first offender's error.
fn all_positive<const N: usize>(values: [(&'static str, f64); N]) -> Result<()> {
    for (name, v) in values {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::invalid(name, format!("must be positive, got {v}")));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dissertation_example_gives_point_four_widths_per_second() {
        // 0.2 m/s on a 0.5 m target, with the scale known to be d/b = 1: 0.4 d per s.
        assert!((from_target_size(0.2, 0.5, 1.0).unwrap() - 0.4).abs() < 1e-12);
        assert!(from_target_size(0.2, -0.5, 1.0).is_err());
        // With b = 0.5 m/s^2 per unit, the 0.5 m target is d/b = 1 embodied unit wide and
        // the embodied speed times b is the requested physical speed.
        let b = 0.5;
        assert!((from_target_size(0.2, 0.5, 0.5 / b).unwrap() * b - 0.2).abs() < 1e-12);
        assert!((from_max_force(0.5, 0.1, 2.0).unwrap() - 0.1).abs() < 1e-12);
        assert!(from_max_force(0.0, 0.1, 2.0).is_err());
    }
}
