//! Jump planning: the projectile (3.24) gives the launch velocity for the embodied gap
//! and gravity; the minimum-total-variation push (3.25) reaches it within the push
//! duration over the displacement `d_m`, `u >= 0`, `u(0) = u(T) = 0`; the result is
//! offset by the component of the gravity estimate along the tilted legs.

use std::time::Instant;

use embodied_core::qp::{Qp, QpParams, QpStatus};

use crate::error::{Error, Result};
use crate::identify::Identification;

/// Launch velocity and flight time of (3.24): `0 = t_f sin(theta) v - t_f^2 g / 2`,
/// `d = t_f cos(theta) v`, so `v = sqrt(d g / sin 2 theta)`, `t_f = 2 v sin(theta) / g`.
/// Units are those of `d` and `g` (embodied ones, or metres).
///
/// # Errors
/// [`Error::InvalidArgument`] unless `d > 0`, `g > 0` and `0 < theta < pi/2`.
pub fn projectile(d: f64, g: f64, launch_angle_rad: f64) -> Result<(f64, f64)> {
    if !(d.is_finite() && d > 0.0 && g.is_finite() && g > 0.0) {
        return Err(Error::invalid(
            "d/g",
            format!("need a positive distance and gravity, got d = {d}, g = {g}"),
        ));
    }
    if !(launch_angle_rad > 0.0 && launch_angle_rad < std::f64::consts::FRAC_PI_2) {
        return Err(Error::invalid(
            "launch_angle",
            format!(
                "must lie strictly between 0 and 90 degrees, got {} degrees",
                launch_angle_rad.to_degrees()
            ),
        ));
    }
    let v = (d * g / (2.0 * launch_angle_rad).sin()).sqrt();
    Ok((v, 2.0 * v * launch_angle_rad.sin() / g))
}

/// Settings of [`plan_jump`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanParams {
    /// Launch angle above the horizontal (rad); the legs are tilted to it. Default 70
    /// degrees (the body tilted 20 degrees forward).
    pub launch_angle_rad: f64,
    /// Duration of the push (s). Default 0.25.
    pub duration_s: f64,
    /// Control step (s). Default 0.001.
    pub dt_s: f64,
    /// Time the gravity offset is held before the push so the leg's lag settles (s).
    /// Default 1.
    pub preload_s: f64,
    /// The leg's command limit (embodied units, offset included), when it has one.
    pub max_command: Option<f64>,
    /// Solver settings.
    pub qp: QpParams,
}

impl Default for PlanParams {
    fn default() -> Self {
        Self {
            launch_angle_rad: 70f64.to_radians(),
            duration_s: 0.25,
            dt_s: 1e-3,
            preload_s: 1.0,
            max_command: None,
            qp: QpParams::default(),
        }
    }
}

/// An open-loop jump: play `ctrl[k]` over `[k dt, (k+1) dt)` after tilting the legs to
/// the launch angle, then switch the legs off.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct JumpPlan {
    /// Control step (s).
    pub dt_s: f64,
    /// The whole leg command: `preload_steps` of the gravity offset, then the push plus
    /// the offset (embodied units). Legs off after the last entry.
    pub ctrl: Vec<f64>,
    /// Leading entries of `ctrl` that only hold the gravity offset.
    pub preload_steps: usize,
    /// The push of (3.25) without the offset, `u(0) = u(T) = 0` (the last value, at T,
    /// is the moment the legs switch off and is not played).
    pub push: Vec<f64>,
    /// Launch velocity (embodied units / s).
    pub v_launch: f64,
    /// Flight time of the projectile (s).
    pub t_flight_s: f64,
    /// Push displacement (embodied units).
    pub d_m: f64,
    /// The gap planned for (embodied units).
    pub d_embodied: f64,
    /// The gravity estimate (embodied units).
    pub g_bias: f64,
    /// The offset added to the push: `g_bias sin(theta)`, gravity along the legs.
    pub g_offset: f64,
    /// Launch angle (rad).
    pub launch_angle_rad: f64,
    /// Wall time of the QP (ms).
    pub qp_ms: f64,
    /// Interior-point iterations.
    pub qp_iterations: u32,
    /// `true` when clarabel solved to full accuracy (`false`: reduced accuracy).
    pub qp_solved: bool,
}

/// `H1(t) = ∫_0^t h` and `H2(t) = ∫_0^t H1` of the unit-DC step response `h` (t < 4 s).
fn step_integrals(id: &Identification, t: f64) -> (f64, f64) {
    let (mut h1, mut h2) = (0.0, 0.0);
    for (tau, c) in id.basis.taus_s.iter().zip(&id.coefficients) {
        let e = -(-t / tau).exp_m1(); // 1 - e^{-t/tau}
        h1 += c * (t - tau * e);
        h2 += c * (0.5 * t * t - tau * t + tau * tau * e);
    }
    (h1, h2)
}

/// Velocity and displacement at the end of the push per unit of command held over each
/// step `j = 1..n-1` (exact for the identified response under a held input).
fn push_gains(id: &Identification, n: usize, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut vel, mut disp) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for j in 1..n {
        let (l1, l0) = ((n - j) as f64 * dt, (n - j - 1) as f64 * dt);
        let (a1, a2) = step_integrals(id, l1);
        let (b1, b2) = step_integrals(id, l0);
        vel.push(a1 - b1);
        disp.push(a2 - b2);
    }
    (vel, disp)
}

/// Plans the jump over the identified gap (3.24, 3.25).
///
/// # Errors
/// [`Error::InvalidArgument`] for bad parameters or `d_m <= 0`; [`Error::OutOfReach`]
/// when the legs cannot reach the launch velocity over `d_m` under the command limit
/// (with the reachable velocity and gap); [`Error::Core`] when the solver fails.
pub fn plan_jump(id: &Identification, d_m: f64, params: &PlanParams) -> Result<JumpPlan> {
    if !(d_m.is_finite() && d_m > 0.0) {
        return Err(Error::invalid(
            "d_m",
            format!("push displacement must be positive, got {d_m}"),
        ));
    }
    let dt = params.dt_s;
    if !(dt.is_finite() && dt > 0.0 && params.duration_s >= 3.0 * dt && params.preload_s >= 0.0) {
        return Err(Error::invalid(
            "dt_s/duration_s/preload_s",
            "need dt > 0, a push of at least 3 steps, preload >= 0",
        ));
    }
    let (v_l, t_f) = projectile(id.d_embodied, id.g_bias, params.launch_angle_rad)?;
    let g_offset = id.g_bias * params.launch_angle_rad.sin();
    let n = (params.duration_s / dt).round() as usize;
    let (vel, disp) = push_gains(id, n, dt);
    // Scale: x = u / s with s the constant command that alone reaches v_l.
    let s = v_l / vel.iter().sum::<f64>();
    let nv = n - 1;
    let mut qp = Qp::new(nv)?;
    for k in 0..n {
        // (x_{k+1} - x_k)^2 with x_0 = x_n = 0: variable j holds x_{j+1}.
        let (a, b) = (k.checked_sub(1), (k < nv).then_some(k));
        for i in [a, b].into_iter().flatten() {
            qp.add_quadratic(i, i, 2.0)?;
        }
        if let (Some(i), Some(j)) = (a, b) {
            qp.add_quadratic(i, j, -2.0)?;
        }
    }
    let vrow: Vec<f64> = vel.iter().map(|v| v * s / v_l).collect();
    let drow: Vec<f64> = disp.iter().map(|d| d * s / d_m).collect();
    qp.add_equality_dense(&vrow, 1.0)?;
    qp.add_equality_dense(&drow, 1.0)?;
    qp.set_all_nonnegative();
    if let Some(max) = params.max_command {
        let head = (max - g_offset) / s;
        if head.is_nan() || head <= 0.0 {
            return Err(Error::invalid(
                "max_command",
                format!("{max} does not exceed the gravity offset {g_offset}"),
            ));
        }
        for j in 0..nv {
            qp.add_inequality(&[(j, 1.0)], head)?;
        }
    }
    let t0 = Instant::now();
    let sol = match qp.solve(&params.qp) {
        Ok(sol) => sol,
        Err(embodied_core::Error::QpInfeasible { .. }) => {
            return Err(out_of_reach(id, d_m, params, &vel, &disp, g_offset, v_l));
        }
        Err(e) => return Err(e.into()),
    };
    let qp_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut push = Vec::with_capacity(n + 1);
    push.push(0.0);
    push.extend(sol.x.iter().map(|x| x.max(0.0) * s));
    push.push(0.0);
    let preload_steps = (params.preload_s / dt).round() as usize;
    let mut ctrl = vec![g_offset; preload_steps];
    ctrl.extend(push[..n].iter().map(|u| u + g_offset));
    Ok(JumpPlan {
        dt_s: dt,
        ctrl,
        preload_steps,
        push,
        v_launch: v_l,
        t_flight_s: t_f,
        d_m,
        d_embodied: id.d_embodied,
        g_bias: id.g_bias,
        g_offset,
        launch_angle_rad: params.launch_angle_rad,
        qp_ms,
        qp_iterations: sol.iterations,
        qp_solved: sol.status == QpStatus::Solved,
    })
}

/// The [`Error::OutOfReach`] of an infeasible push: the largest launch velocity the
/// legs reach within the displacement `d_m` under the limit (an LP on clarabel) and the gap it clears.
fn out_of_reach(
    id: &Identification,
    d_m: f64,
    params: &PlanParams,
    vel: &[f64],
    disp: &[f64],
    g_offset: f64,
    v_l: f64,
) -> Error {
    let head = params.max_command.map_or(f64::INFINITY, |m| m - g_offset);
    let reachable_v = (|| -> Result<f64> {
        let mut lp = Qp::new(vel.len())?;
        let scale = head.min(1e12);
        lp.set_linear(&vel.iter().map(|v| -v * scale).collect::<Vec<_>>())?;
        lp.add_inequality_dense(
            &disp.iter().map(|d| d * scale / d_m).collect::<Vec<_>>(),
            1.0,
        )?;
        lp.set_all_nonnegative();
        for j in 0..vel.len() {
            lp.add_inequality(&[(j, 1.0)], 1.0)?;
        }
        Ok(-lp.solve(&params.qp)?.objective)
    })()
    .unwrap_or(0.0);
    let th = params.launch_angle_rad;
    Error::OutOfReach {
        needed_v: v_l,
        reachable_v,
        shortfall_percent: 100.0 * (v_l - reachable_v) / v_l,
        reachable_d: reachable_v * reachable_v * (2.0 * th).sin() / id.g_bias,
        d_m,
        duration_s: params.duration_s,
    }
}
