//! The geometric tracking controller on SE(3) of Lee, Leok and McClamroch (2010), in the z-up form of
//! the paper's section 3, with the desired attitude, body rates and body angular acceleration from
//! differential flatness. The gains are diagonal (per world axis for k_x, k_v, per body axis for
//! k_R, k_W). [`FeedForward`] picks how F' and F'' are formed: along the closed loop, or from the
//! nominal jerk and snap only.
//! Control law and the derivatives of the desired attitude: docs/sim.md.

use super::model::{G, Vehicle};
use crate::math::{Mat3, Vec3};
use crate::traj::FlatState;

/// How F' and F'' (hence W_d and W_d') are computed. Both use the trajectory's jerk and snap.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FeedForward {
    /// F' = -k_x e_v - k_v (a - x_d''') + m x_d''', F'' likewise, with the vehicle's acceleration a
    /// and its derivative predicted from the commanded thrust f = F . R e3 and the measured attitude
    /// and rates (drag and motor lag are not known to the controller). W_d is then the exact rate of
    /// the R_d the controller commands, as in Lee et al.'s analysis. Exact for the ideal vehicle,
    /// but an unmodelled force biases the predicted acceleration: in a steady wind the vehicle
    /// leans into the wind, the prediction reads that as a lasting acceleration error and W_d, W_d'
    /// turn spurious. On the test inspection flight with 8 m/s wind, gusts and estimate noise (four
    /// wind headings): 0.28-0.31 m worst error, up to 0.048 rad yaw error and 0.7-3.6 % of the steps
    /// saturated, against 0.19-0.23 m, 0.018 rad and at most 0.01 % with [`FeedForward::Nominal`].
    Full,
    /// The default: the error-free flatness map, F' = m x_d''', F'' = m x_d'''' (the trajectory's
    /// jerk and snap). Ignores the error dynamics in W_d, W_d'; R_d itself still comes from the
    /// feedback force F. Robust to unmodelled forces and sensor noise, and identical to the full
    /// one when the errors vanish.
    #[default]
    Nominal,
}

/// Controller gains. Diagonal: k_x and k_v per world axis (N/m, N s/m), k_R and k_W per body axis
/// (N m/rad, N m s/rad).
#[derive(Clone, Debug, PartialEq)]
pub struct Gains {
    pub kx: [f64; 3],
    pub kv: [f64; 3],
    pub kr: [f64; 3],
    pub komega: [f64; 3],
    /// Bound on the norm of the feedback acceleration (-k_x e_x - k_v e_v) / m (m/s^2), so a large
    /// error asks for a bounded tilt instead of saturating the rotors (practical autopilots limit
    /// it the same way). Smooth errors below the bound are untouched.
    pub max_feedback_accel_mps2: f64,
}

/// Default position loop natural frequency (rad/s). Lee et al. (2010) use k_x = 16 m, i.e. 4 rad/s.
pub const POS_RAD_S: f64 = 4.0;
/// Default position loop damping ratio.
pub const POS_DAMPING: f64 = 0.9;
/// Default attitude loop natural frequencies about the body x, y, z axes (rad/s). Roll and pitch
/// are kept below the rotors' 1 / tau_m (33 rad/s). Yaw is a little slower, as in practical
/// autopilots, because the reaction torque is weak (k_m / k_f = 0.024 m against a 0.23 m lever for
/// roll): at 16 rad/s the yaw loop turns estimate noise into rotor thrust differences of several
/// newtons (0.4 % of the steps saturated in the windy test flight); at 6 rad/s it rejects the yaw
/// coupling of the tilt corrections poorly (0.04 rad yaw error there); 12 rad/s gives at most
/// 0.018 rad and saturation on at most 0.01 % of the steps.
pub const ATT_RAD_S: [f64; 3] = [16.0, 16.0, 12.0];
/// Default bound on the feedback acceleration (m/s^2), about half a g.
pub const MAX_FEEDBACK_ACCEL: f64 = 5.0;
/// Default attitude loop damping ratio.
pub const ATT_DAMPING: f64 = 0.9;

impl Default for Gains {
    /// [`Gains::for_vehicle`] of the default vehicle.
    fn default() -> Self {
        Self::for_vehicle(&Vehicle::default())
    }
}

impl Gains {
    /// The default bandwidths ([`POS_RAD_S`], [`POS_DAMPING`], [`ATT_RAD_S`], [`ATT_DAMPING`]) for `v`.
    pub fn for_vehicle(v: &Vehicle) -> Self {
        Self::from_bandwidth(
            v.mass_kg,
            v.inertia_kg_m2,
            POS_RAD_S,
            POS_DAMPING,
            ATT_RAD_S,
            ATT_DAMPING,
        )
    }

    /// Gains that place the linearised position loop at natural frequency `pos_rad_s` (rad/s) and
    /// damping `pos_damping`, and each body attitude axis i at `att_rad_s[i]` and `att_damping`:
    /// k_x = m w^2, k_v = 2 zeta m w, k_R,i = J_i w_i^2, k_W,i = 2 zeta J_i w_i.
    pub fn from_bandwidth(
        mass_kg: f64,
        inertia_kg_m2: [f64; 3],
        pos_rad_s: f64,
        pos_damping: f64,
        att_rad_s: [f64; 3],
        att_damping: f64,
    ) -> Self {
        let kx = mass_kg * pos_rad_s * pos_rad_s;
        let kv = 2.0 * pos_damping * mass_kg * pos_rad_s;
        Self {
            kx: [kx; 3],
            kv: [kv; 3],
            kr: std::array::from_fn(|i| inertia_kg_m2[i] * att_rad_s[i] * att_rad_s[i]),
            komega: std::array::from_fn(|i| 2.0 * att_damping * inertia_kg_m2[i] * att_rad_s[i]),
            max_feedback_accel_mps2: MAX_FEEDBACK_ACCEL,
        }
    }
}

/// A desired attitude with its body rates and body angular acceleration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatAttitude {
    pub r: Mat3,
    pub omega: Vec3,
    pub omega_dot: Vec3,
}

/// Unit vector of `a` and its first two derivatives, from `a`, `a'`, `a''`.
/// With a = n u: n' = u.a', u' = (a' - n' u) / n, n'' = u'.a' + u.a'', u'' = (a'' - 2 n' u' - n'' u) / n.
/// `None` when |a| is too small to normalise.
#[inline]
fn unit_derivs(a: &Vec3, da: &Vec3, dda: &Vec3) -> Option<(Vec3, Vec3, Vec3)> {
    let n = a.norm();
    if n.is_nan() || n <= DEGENERATE {
        return None;
    }
    let u = a / n;
    let dn = u.dot(da);
    let du = (da - u * dn) / n;
    let ddn = du.dot(da) + u.dot(dda);
    let ddu = (dda - du * (2.0 * dn) - u * ddn) / n;
    Some((u, du, ddu))
}

/// Below this norm a thrust vector or b3d x b1c is treated as degenerate.
const DEGENERATE: f64 = 1e-9;

/// The flatness map: R_d, W_d and W_d' from the thrust vector F and its two derivatives and from
/// yaw and its two derivatives. At the singularities the result stays a finite rotation: with
/// |F| = 0 (free fall) b3d = e3, and with b3d parallel to b1c (a 90 degree pitch) b2d is the
/// horizontal (-sin psi, cos psi, 0); the rates of the degenerate column are then taken as zero.
pub fn flat_attitude(
    f: &Vec3,
    df: &Vec3,
    ddf: &Vec3,
    psi: f64,
    dpsi: f64,
    ddpsi: f64,
) -> FlatAttitude {
    let zero = Vec3::zeros();
    let (b3, db3, ddb3) = unit_derivs(f, df, ddf).unwrap_or((Vec3::z(), zero, zero));
    let (s, c) = psi.sin_cos();
    let b1c = Vec3::new(c, s, 0.0);
    let side = Vec3::new(-s, c, 0.0);
    let db1c = side * dpsi;
    let ddb1c = side * ddpsi - b1c * (dpsi * dpsi);
    let k = b3.cross(&b1c);
    let dk = db3.cross(&b1c) + b3.cross(&db1c);
    let ddk = ddb3.cross(&b1c) + db3.cross(&db1c) * 2.0 + b3.cross(&ddb1c);
    let (b2, db2, ddb2) = unit_derivs(&k, &dk, &ddk).unwrap_or((side, zero, zero));
    let b1 = b2.cross(&b3);
    let db1 = db2.cross(&b3) + b2.cross(&db3);
    let ddb1 = ddb2.cross(&b3) + db2.cross(&db3) * 2.0 + b2.cross(&ddb3);
    let omega = Vec3::new(b3.dot(&db2), b1.dot(&db3), b2.dot(&db1));
    let omega_dot = Vec3::new(
        db3.dot(&db2) + b3.dot(&ddb2),
        db1.dot(&db3) + b1.dot(&ddb3),
        db2.dot(&db1) + b2.dot(&ddb1),
    );
    FlatAttitude {
        r: Mat3::from_columns(&[b1, b2, b3]),
        omega,
        omega_dot,
    }
}

/// The nominal (error-free) attitude of a flat state: F = m (x_d'' + g e3), F' = m x_d''', F'' = m x_d''''.
/// The mass cancels; it is left out.
pub fn nominal_attitude(d: &FlatState) -> FlatAttitude {
    let f = d.acc + Vec3::new(0.0, 0.0, G);
    flat_attitude(&f, &d.jerk, &d.snap, d.yaw, d.yaw_rate, d.yaw_acc)
}

/// The state the controller sees.
#[derive(Clone, Copy, Debug)]
pub struct Measured {
    pub pos: Vec3,
    pub vel: Vec3,
    pub r: Mat3,
    pub omega: Vec3,
}

/// A thrust and torque command with the attitude it aimed at.
#[derive(Clone, Copy, Debug)]
pub struct Command {
    pub thrust: f64,
    pub torque: Vec3,
    pub desired: FlatAttitude,
}

/// The controller: gains and the vehicle constants it knows.
#[derive(Clone, Debug)]
pub struct Controller {
    pub mass: f64,
    pub inertia: Vec3,
    pub kx: Vec3,
    pub kv: Vec3,
    pub kr: Vec3,
    pub komega: Vec3,
    pub max_fb: f64,
    pub feedforward: FeedForward,
}

#[inline]
fn hat(w: &Vec3) -> Mat3 {
    Mat3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

#[inline]
fn vee(m: &Mat3) -> Vec3 {
    Vec3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

impl Controller {
    pub fn new(mass: f64, inertia: [f64; 3], g: &Gains, feedforward: FeedForward) -> Self {
        Self {
            mass,
            inertia: Vec3::from(inertia),
            kx: Vec3::from(g.kx),
            kv: Vec3::from(g.kv),
            kr: Vec3::from(g.kr),
            komega: Vec3::from(g.komega),
            max_fb: g.max_feedback_accel_mps2,
            feedforward,
        }
    }

    /// The thrust and torques for the measured state `s` and the desired flat state `d`.
    pub fn command(&self, s: &Measured, d: &FlatState) -> Command {
        let m = self.mass;
        let e3 = Vec3::z();
        let ex = s.pos - d.pos;
        let ev = s.vel - d.vel;
        // Feedback acceleration, bounded in norm: a_fb = -(k_x e_x + k_v e_v) / m.
        let fb = -(self.kx.component_mul(&ex) + self.kv.component_mul(&ev)) / m;
        let fb_norm = fb.norm();
        let clamped = fb_norm > self.max_fb;
        let fb_sat = if clamped {
            fb * (self.max_fb / fb_norm)
        } else {
            fb
        };
        let f_vec = (fb_sat + d.acc + e3 * G) * m;
        let b3 = s.r.column(2).into_owned();
        let thrust = f_vec.dot(&b3);
        let (df, ddf) = match self.feedforward {
            FeedForward::Nominal => (d.jerk * m, d.snap * m),
            FeedForward::Full => {
                // The acceleration the commanded thrust gives and its rate with the measured rates;
                // drag and motor lag are unknown to the controller.
                let db3 = s.r * s.omega.cross(&e3);
                let acc = b3 * (thrust / m) - e3 * G;
                let dev = acc - d.acc;
                let dfb = -(self.kx.component_mul(&ev) + self.kv.component_mul(&dev)) / m;
                let fb_deriv2 = |dfb: &Vec3, ddfb: &Vec3| {
                    // Clamped: a_fb,sat = max_fb fb / |fb| with |fb| > max_fb > 0, so the unit
                    // vector's derivatives exist.
                    match unit_derivs(&fb, dfb, ddfb) {
                        Some((_, du, ddu)) if clamped => (du * self.max_fb, ddu * self.max_fb),
                        _ => (*dfb, *ddfb),
                    }
                };
                // F' needs only the first derivative; compute it, then the thrust rate, then F''.
                let (dfb_sat, _) = fb_deriv2(&dfb, &Vec3::zeros());
                let df = (dfb_sat + d.jerk) * m;
                let dthrust = df.dot(&b3) + f_vec.dot(&db3);
                let jerk = (b3 * dthrust + db3 * thrust) / m;
                let ddev = jerk - d.jerk;
                let ddfb = -(self.kx.component_mul(&dev) + self.kv.component_mul(&ddev)) / m;
                let (_, ddfb_sat) = fb_deriv2(&dfb, &ddfb);
                (df, (ddfb_sat + d.snap) * m)
            }
        };
        let des = flat_attitude(&f_vec, &df, &ddf, d.yaw, d.yaw_rate, d.yaw_acc);
        let rt_rd = s.r.transpose() * des.r;
        let er = vee(&(des.r.transpose() * s.r - rt_rd)) * 0.5;
        let wd_body = rt_rd * des.omega;
        let ew = s.omega - wd_body;
        let jw = self.inertia.component_mul(&s.omega);
        let ff = hat(&s.omega) * wd_body - rt_rd * des.omega_dot;
        let torque = -self.kr.component_mul(&er) - self.komega.component_mul(&ew)
            + s.omega.cross(&jw)
            - self.inertia.component_mul(&ff);
        Command {
            thrust,
            torque,
            desired: des,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::model::Vehicle;
    use super::*;
    use crate::traj::{Coeffs, Segment, Trajectory};

    /// A circle of radius r at angular rate w: x = r cos wt, y = r sin wt, z const.
    fn circle(r: f64, w: f64, t: f64, psi: f64, dpsi: f64) -> FlatState {
        let (s, c) = (w * t).sin_cos();
        FlatState {
            pos: Vec3::new(r * c, r * s, 10.0),
            vel: Vec3::new(-r * w * s, r * w * c, 0.0),
            acc: Vec3::new(-r * w * w * c, -r * w * w * s, 0.0),
            jerk: Vec3::new(r * w.powi(3) * s, -r * w.powi(3) * c, 0.0),
            snap: Vec3::new(r * w.powi(4) * c, r * w.powi(4) * s, 0.0),
            yaw: psi,
            yaw_rate: dpsi,
            yaw_acc: 0.0,
        }
    }

    fn log_so3(r: &Mat3) -> Vec3 {
        let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
        rot.scaled_axis()
    }

    #[test]
    fn circle_with_heading_yaw_matches_closed_form() {
        // Yaw turning with the circle: R_d(t) = Rz(wt) R_d(0), so W_d is constant in the body frame:
        // W_d = w (b1.e3, b2.e3, b3.e3) = w (0, -sin(theta), cos(theta)), theta = atan(r w^2 / g).
        let (r, w) = (5.0, 1.2);
        let theta = (r * w * w / G).atan();
        for &t in &[0.0, 0.7, 2.3] {
            let d = circle(r, w, t, w * t + std::f64::consts::FRAC_PI_2, w);
            let a = nominal_attitude(&d);
            let tilt = a.r[(2, 2)].clamp(-1.0, 1.0).acos();
            assert!((tilt - theta).abs() < 1e-12, "{tilt} {theta}");
            let expect = Vec3::new(0.0, -theta.sin(), theta.cos()) * w;
            assert!(
                (a.omega - expect).norm() < 1e-12,
                "{:?} {expect:?}",
                a.omega
            );
            assert!(a.omega_dot.norm() < 1e-12, "{:?}", a.omega_dot);
            let yaw = super::super::model::yaw_of(&a.r);
            let dy = (yaw - d.yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            assert!(dy.abs() < 1e-12);
        }
    }

    #[test]
    fn circle_with_constant_yaw_matches_finite_differences() {
        let (r, w, psi) = (4.0, 1.5, 0.3);
        let theta = (r * w * w / G).atan();
        let att = |t: f64| nominal_attitude(&circle(r, w, t, psi, 0.0));
        let h = 1e-4;
        for &t in &[0.1, 1.0, 3.7] {
            let a = att(t);
            let tilt = a.r[(2, 2)].clamp(-1.0, 1.0).acos();
            assert!((tilt - theta).abs() < 1e-12);
            // W_d from the central difference of R_d: log(R(t-h)^T R(t+h)) / 2h.
            let (am, ap) = (att(t - h), att(t + h));
            let w_fd = log_so3(&(am.r.transpose() * ap.r)) / (2.0 * h);
            assert!((w_fd - a.omega).norm() < 1e-6, "{w_fd:?} {:?}", a.omega);
            let wd_fd = (ap.omega - am.omega) / (2.0 * h);
            assert!(
                (wd_fd - a.omega_dot).norm() < 1e-6,
                "{wd_fd:?} {:?}",
                a.omega_dot
            );
        }
    }

    /// A 4 s curved climb with a yaw turn: non-zero jerk and snap on every axis.
    fn curved_flight() -> Trajectory {
        Trajectory {
            segments: vec![Segment {
                duration_s: 4.0,
                coeffs: Coeffs {
                    x: [0.0, 1.0, 0.8, -0.3, 0.04, 0.002, 0.0, 0.0],
                    y: [2.0, -0.5, 0.6, 0.1, -0.05, 0.003, 0.0, 0.0],
                    z: [10.0, 0.2, -0.4, 0.05, 0.01, 0.0, -0.0002, 0.0],
                    yaw: [0.1, 0.3, -0.1, 0.02, 0.0, 0.0, 0.0, 0.0],
                },
            }],
        }
    }

    /// The full feed-forward is the exact rate of the commanded R_d along the model the controller
    /// assumes: thrust f = F . R e3 applied at once and body rates W held (R(t) = R0 exp(W^ t)).
    /// Integrate that model around t0 and difference R_d(t) and W_d(t); with and without the
    /// feedback clamp.
    #[test]
    fn full_feedforward_is_the_rate_of_the_commanded_attitude() {
        let traj = curved_flight();
        let ev = traj.evaluator();
        let v = Vehicle::default();
        for max_fb in [1e9, 1.0] {
            let mut g = Gains::for_vehicle(&v);
            g.max_feedback_accel_mps2 = max_fb;
            let ctrl = Controller::new(v.mass_kg, v.inertia_kg_m2, &g, FeedForward::Full);
            let t0 = 1.7;
            let d0 = ev.state(t0);
            let w = Vec3::new(0.3, -0.2, 0.15);
            let r0 = nalgebra::Rotation3::from_scaled_axis(Vec3::new(0.1, -0.05, 0.4)).into_inner();
            let rot =
                |t: f64| r0 * nalgebra::Rotation3::from_scaled_axis(w * (t - t0)).into_inner();
            let meas = |p: Vec3, vel: Vec3, t: f64| Measured {
                pos: p,
                vel,
                r: rot(t),
                omega: w,
            };
            let accel = |p: Vec3, vel: Vec3, t: f64| {
                let c = ctrl.command(&meas(p, vel, t), &ev.state(t));
                rot(t).column(2) * (c.thrust / v.mass_kg) - Vec3::z() * G
            };
            // RK4 on (p, v) from t0 to t.
            let state_at = |t: f64| {
                let (mut p, mut vel) = (
                    d0.pos + Vec3::new(0.3, -0.2, 0.1),
                    d0.vel + Vec3::new(0.1, 0.2, -0.1),
                );
                let n = 200;
                let h = (t - t0) / n as f64;
                for i in 0..n {
                    let s = t0 + i as f64 * h;
                    let (k1p, k1v) = (vel, accel(p, vel, s));
                    let (k2p, k2v) = (
                        vel + k1v * (h / 2.0),
                        accel(p + k1p * (h / 2.0), vel + k1v * (h / 2.0), s + h / 2.0),
                    );
                    let (k3p, k3v) = (
                        vel + k2v * (h / 2.0),
                        accel(p + k2p * (h / 2.0), vel + k2v * (h / 2.0), s + h / 2.0),
                    );
                    let (k4p, k4v) = (vel + k3v * h, accel(p + k3p * h, vel + k3v * h, s + h));
                    p += (k1p + k2p * 2.0 + k3p * 2.0 + k4p) * (h / 6.0);
                    vel += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
                }
                ctrl.command(&meas(p, vel, t), &ev.state(t)).desired
            };
            let h = 1e-3;
            let (am, a, ap) = (state_at(t0 - h), state_at(t0), state_at(t0 + h));
            let w_fd = log_so3(&(am.r.transpose() * ap.r)) / (2.0 * h);
            assert!(
                (w_fd - a.omega).norm() < 1e-5,
                "clamp {max_fb}: {w_fd:?} {:?}",
                a.omega
            );
            let wd_fd = (ap.omega - am.omega) / (2.0 * h);
            assert!(
                (wd_fd - a.omega_dot).norm() < 1e-4,
                "clamp {max_fb}: {wd_fd:?} {:?}",
                a.omega_dot
            );
            // The nominal map differs here: the errors are not small.
            let nominal = nominal_attitude(&d0);
            assert!((nominal.omega - a.omega).norm() > 1e-2);
        }
    }

    #[test]
    fn singular_thrust_directions_stay_rotations() {
        let z = Vec3::zeros();
        for (f, psi) in [
            (z, 0.3),
            (Vec3::new(2.0, 0.0, 0.0), 0.0),
            (Vec3::new(0.0, -3.0, 0.0), -std::f64::consts::FRAC_PI_2),
        ] {
            let a = flat_attitude(&f, &Vec3::new(0.1, 0.2, 0.3), &z, psi, 0.5, 0.1);
            assert!(
                (a.r.transpose() * a.r - Mat3::identity()).norm() < 1e-12,
                "{f:?}"
            );
            assert!((a.r.determinant() - 1.0).abs() < 1e-12);
            assert!(
                a.omega
                    .iter()
                    .chain(a.omega_dot.iter())
                    .all(|v| v.is_finite())
            );
        }
    }

    #[test]
    fn polynomial_trajectory_rates_match_finite_differences() {
        let traj = curved_flight();
        let ev = traj.evaluator();
        let att = |t: f64| nominal_attitude(&ev.state(t));
        let h = 1e-4;
        for &t in &[0.5, 1.9, 3.2] {
            let (am, a, ap) = (att(t - h), att(t), att(t + h));
            let w_fd = log_so3(&(am.r.transpose() * ap.r)) / (2.0 * h);
            assert!((w_fd - a.omega).norm() < 1e-6, "{w_fd:?} {:?}", a.omega);
            let wd_fd = (ap.omega - am.omega) / (2.0 * h);
            assert!(
                (wd_fd - a.omega_dot).norm() < 1e-5,
                "{wd_fd:?} {:?}",
                a.omega_dot
            );
            let yaw = super::super::model::yaw_of(&a.r);
            assert!((yaw - ev.state(t).yaw).abs() < 1e-12);
            // R_d is a rotation.
            assert!((a.r.transpose() * a.r - Mat3::identity()).norm() < 1e-12);
            assert!((a.r.determinant() - 1.0).abs() < 1e-12);
        }
    }
}
