//! The rigid-body quadrotor of the paper's section 3 (z-up world), its rotors and their mixer, and
//! one RK4 step: translation under gravity, thrust and drag, rotation under the body torques,
//! the attitude as a unit quaternion and a first-order lag on each rotor's speed.
//! Equations: docs/sim.md.

use crate::math::{Mat3, UnitQuat, Vec3};
use nalgebra::{Matrix4, Quaternion, SVector, Vector4};

/// Standard gravity, m/s^2.
pub const G: f64 = 9.80665;

/// Where the rotors sit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Frame {
    /// Rotors at +-45 degrees from the body x axis (the usual camera-forward layout).
    #[default]
    X,
    /// Rotors on the body x and y axes.
    Plus,
}

/// The airframe, rotors and motors.
///
/// The default is a 3.0 kg, 650 mm-wheelbase X quadrotor with 13-inch propellers: the class of
/// inspection platforms such as the DJI Matrice 100 airframe (650 mm wheelbase, 3.6 kg maximum
/// take-off) or Tarot/Holybro 650 research frames carrying a gimbal camera. The numbers are
/// estimates made here, not measurements of a particular vehicle:
///
/// - `mass_kg` 3.0: airframe, 6S battery and a small gimbal camera.
/// - `arm_m` 0.325: half the 650 mm motor-to-motor diagonal.
/// - `inertia_kg_m2` [0.054, 0.054, 0.099]: lumped masses, 2.2 kg central body as a 0.20 x 0.20 x
///   0.15 m box (Ixx = m (b^2 + c^2) / 12 = 0.0115, Izz = 0.0147) plus four 0.2 kg motor/propeller/
///   arm-tip masses at 0.325 m (Ixx = 4 * 0.2 * 0.2298^2 = 0.0422, Izz = 4 * 0.2 * 0.325^2 =
///   0.0845). Lee, Leok and McClamroch (2010) simulate a 4.34 kg vehicle with 0.315 m arms and
///   J = diag(0.082, 0.0845, 0.1377): the same scale.
/// - `thrust_coeff` 3.7e-5 N/(rad/s)^2: k_f = C_T rho D^4 / (4 pi^2) with a static thrust
///   coefficient C_T = 0.10 (typical of 13-inch two-blade propellers in static tests), rho = 1.225
///   kg/m^3, D = 0.330 m.
/// - `torque_coeff` 8.7e-7 N m/(rad/s)^2: k_m = C_Q rho D^5 / (4 pi^2) with C_Q = C_P / (2 pi) and a
///   static power coefficient C_P = 0.045 (k_m / k_f = 0.024 m).
/// - `rotor_max_rad_s` 660 (6300 rpm, a ~400 KV motor on 6S under load): 16.1 N per rotor, thrust to
///   weight 64.5 N / 29.4 N = 2.19. Hover is at 446 rad/s.
/// - `rotor_min_rad_s` 100: the idle speed electronic speed controllers hold (0.37 N).
/// - `motor_time_constant_s` 0.03: first-order speed response of a 13-inch propeller motor (PX4's
///   x500 simulation model uses 12.5 ms up and 25 ms down for smaller 10-inch propellers).
/// - `drag_area_m2` 0.08: C_d A of the frame, arms, landing gear and gimbal (a conservative guess;
///   used only when aerodynamic drag is enabled in the disturbances).
#[derive(Clone, Debug, PartialEq)]
pub struct Vehicle {
    pub mass_kg: f64,
    /// Principal moments of inertia about the body x, y, z axes (kg m^2).
    pub inertia_kg_m2: [f64; 3],
    /// Distance from the centre of mass to each rotor axis (m).
    pub arm_m: f64,
    /// k_f: rotor thrust = k_f W^2 (N / (rad/s)^2).
    pub thrust_coeff: f64,
    /// k_m: rotor reaction torque = k_m W^2 (N m / (rad/s)^2).
    pub torque_coeff: f64,
    pub rotor_min_rad_s: f64,
    pub rotor_max_rad_s: f64,
    /// Time constant of the first-order rotor speed response (s).
    pub motor_time_constant_s: f64,
    pub frame: Frame,
    /// Drag coefficient times reference area, C_d A (m^2), isotropic.
    pub drag_area_m2: f64,
}

impl Default for Vehicle {
    fn default() -> Self {
        Self {
            mass_kg: 3.0,
            inertia_kg_m2: [0.054, 0.054, 0.099],
            arm_m: 0.325,
            thrust_coeff: 3.7e-5,
            torque_coeff: 8.7e-7,
            rotor_min_rad_s: 100.0,
            rotor_max_rad_s: 660.0,
            motor_time_constant_s: 0.03,
            frame: Frame::X,
            drag_area_m2: 0.08,
        }
    }
}

impl Vehicle {
    /// The largest thrust one rotor gives (N).
    pub fn rotor_max_thrust(&self) -> f64 {
        self.thrust_coeff * self.rotor_max_rad_s * self.rotor_max_rad_s
    }

    /// Total maximum thrust over weight.
    pub fn thrust_to_weight(&self) -> f64 {
        4.0 * self.rotor_max_thrust() / (self.mass_kg * G)
    }

    /// Rotor positions in the body plane and yaw-torque signs. Rotors 1 and 2 (diagonal, or front
    /// and rear) spin counter-clockwise seen from above, so their reaction torque is -k_m W^2 about
    /// z_B; rotors 3 and 4 spin clockwise.
    fn rotors(&self) -> [(f64, f64, f64); 4] {
        let l = self.arm_m;
        match self.frame {
            Frame::X => {
                let d = l * std::f64::consts::FRAC_1_SQRT_2;
                [(d, -d, -1.0), (-d, d, -1.0), (d, d, 1.0), (-d, -d, 1.0)]
            }
            Frame::Plus => [
                (l, 0.0, -1.0),
                (-l, 0.0, -1.0),
                (0.0, l, 1.0),
                (0.0, -l, 1.0),
            ],
        }
    }

    /// The allocation matrix A with [u1, u2, u3, u4] = A [T1, T2, T3, T4] (rotor thrusts).
    pub fn allocation(&self) -> Matrix4<f64> {
        let r = self.rotors();
        let c = self.torque_coeff / self.thrust_coeff;
        let mut a = Matrix4::zeros();
        for (i, &(x, y, s)) in r.iter().enumerate() {
            a[(0, i)] = 1.0;
            a[(1, i)] = y;
            a[(2, i)] = -x;
            a[(3, i)] = s * c;
        }
        a
    }
}

/// The simulated state, packed for RK4: position (0..3), velocity (3..6), quaternion w, i, j, k
/// (6..10), body rates (10..13), rotor speeds (13..17).
pub type State = SVector<f64, 17>;

/// The parts of the vehicle the dynamics need, precomputed.
#[derive(Clone, Debug)]
pub struct Plant {
    pub mass: f64,
    pub inertia: Vec3,
    pub allocation: Matrix4<f64>,
    /// A^-1: rotor thrusts from [u1, u2, u3, u4].
    pub mixer: Matrix4<f64>,
    pub kf: f64,
    pub tau_m: f64,
    pub rotor_min: f64,
    pub rotor_max: f64,
    /// 1/2 rho C_d A, or 0 without drag.
    pub drag_k: f64,
}

/// What the mixer made of a wrench command.
#[derive(Clone, Copy, Debug)]
pub struct MotorCommand {
    /// Commanded rotor speeds after clamping (rad/s).
    pub speed: Vector4<f64>,
    /// Largest unclamped rotor thrust over the rotor's maximum thrust.
    pub thrust_ratio: f64,
    /// Whether any rotor was clamped at its minimum or maximum speed.
    pub saturated: bool,
}

impl Plant {
    /// `None` when the allocation matrix is singular.
    pub fn new(v: &Vehicle, drag_k: f64) -> Option<Self> {
        let allocation = v.allocation();
        let mixer = allocation.try_inverse()?;
        Some(Self {
            mass: v.mass_kg,
            inertia: Vec3::from(v.inertia_kg_m2),
            allocation,
            mixer,
            kf: v.thrust_coeff,
            tau_m: v.motor_time_constant_s,
            rotor_min: v.rotor_min_rad_s,
            rotor_max: v.rotor_max_rad_s,
            drag_k,
        })
    }

    /// The X/+ mixer: rotor speeds for thrust `f` and body torques `m`, clamped to the motor limits.
    pub fn mix(&self, f: f64, m: &Vec3) -> MotorCommand {
        let thrusts = self.mixer * Vector4::new(f, m.x, m.y, m.z);
        let t_max = self.kf * self.rotor_max * self.rotor_max;
        let mut speed = Vector4::zeros();
        let mut ratio = f64::NEG_INFINITY;
        let mut saturated = false;
        for i in 0..4 {
            let t = thrusts[i];
            ratio = ratio.max(t / t_max);
            let w = (t.max(0.0) / self.kf).sqrt();
            let wc = w.clamp(self.rotor_min, self.rotor_max);
            // A NaN command would fail both comparisons; treat it as saturated at idle.
            if wc.is_nan() {
                speed[i] = self.rotor_min;
                saturated = true;
                continue;
            }
            saturated |= w < self.rotor_min || w > self.rotor_max;
            speed[i] = wc;
        }
        MotorCommand {
            speed,
            thrust_ratio: ratio,
            saturated,
        }
    }

    /// The state derivative with rotor speed commands `cmd` held and air velocity `wind` (world).
    #[inline]
    pub fn derivative(&self, x: &State, cmd: &Vector4<f64>, wind: &Vec3) -> State {
        let v = Vec3::new(x[3], x[4], x[5]);
        let q = Quaternion::new(x[6], x[7], x[8], x[9]);
        let w = Vec3::new(x[10], x[11], x[12]);
        let rot = UnitQuat::new_normalize(q);
        let mut thrusts = Vector4::zeros();
        let mut rotor_rate = Vector4::zeros();
        for i in 0..4 {
            let s = x[13 + i];
            thrusts[i] = self.kf * s * s.abs();
            rotor_rate[i] = (cmd[i] - s) / self.tau_m;
        }
        let wrench = self.allocation * thrusts;
        let torque = Vec3::new(wrench[1], wrench[2], wrench[3]);
        let mut acc = rot * Vec3::new(0.0, 0.0, wrench[0] / self.mass);
        acc.z -= G;
        if self.drag_k > 0.0 {
            let rel = wind - v;
            acc += rel * (self.drag_k * rel.norm() / self.mass);
        }
        let jw = self.inertia.component_mul(&w);
        let wdot = (torque - w.cross(&jw)).component_div(&self.inertia);
        let qdot = q * Quaternion::new(0.0, w.x, w.y, w.z) * 0.5;
        let mut d = State::zeros();
        d.fixed_rows_mut::<3>(0).copy_from(&v);
        d.fixed_rows_mut::<3>(3).copy_from(&acc);
        d[6] = qdot.w;
        d[7] = qdot.i;
        d[8] = qdot.j;
        d[9] = qdot.k;
        d.fixed_rows_mut::<3>(10).copy_from(&wdot);
        d.fixed_rows_mut::<4>(13).copy_from(&rotor_rate);
        d
    }

    /// One classical RK4 step of length `h`, then the quaternion back onto the unit sphere.
    pub fn step(&self, x: &State, cmd: &Vector4<f64>, wind: &Vec3, h: f64) -> State {
        let k1 = self.derivative(x, cmd, wind);
        let k2 = self.derivative(&(x + k1 * (0.5 * h)), cmd, wind);
        let k3 = self.derivative(&(x + k2 * (0.5 * h)), cmd, wind);
        let k4 = self.derivative(&(x + k3 * h), cmd, wind);
        let mut n = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        let qn = (n[6] * n[6] + n[7] * n[7] + n[8] * n[8] + n[9] * n[9]).sqrt();
        if qn > 0.0 {
            for i in 6..10 {
                n[i] /= qn;
            }
        }
        n
    }
}

/// Packs a state.
pub fn pack(p: &Vec3, v: &Vec3, r: &UnitQuat, w: &Vec3, rotors: &Vector4<f64>) -> State {
    let mut x = State::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(p);
    x.fixed_rows_mut::<3>(3).copy_from(v);
    let q = r.quaternion();
    x[6] = q.w;
    x[7] = q.i;
    x[8] = q.j;
    x[9] = q.k;
    x.fixed_rows_mut::<3>(10).copy_from(w);
    x.fixed_rows_mut::<4>(13).copy_from(rotors);
    x
}

/// Position, velocity, attitude and body rates of a packed state.
pub fn unpack(x: &State) -> (Vec3, Vec3, UnitQuat, Vec3) {
    (
        Vec3::new(x[0], x[1], x[2]),
        Vec3::new(x[3], x[4], x[5]),
        UnitQuat::new_normalize(Quaternion::new(x[6], x[7], x[8], x[9])),
        Vec3::new(x[10], x[11], x[12]),
    )
}

/// The yaw of an attitude: the angle of the body y axis' horizontal projection from the world y
/// axis (Z-X-Y Euler yaw). Lee's construction b2d = b3d x b1c / |.| keeps b2d perpendicular to
/// b1c = (cos psi, sin psi, 0), so this recovers psi exactly from R_d at any tilt.
pub fn yaw_of(r: &Mat3) -> f64 {
    (-r[(0, 1)]).atan2(r[(1, 1)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_vehicle_numbers() {
        let v = Vehicle::default();
        let tw = v.thrust_to_weight();
        assert!((2.0..=2.5).contains(&tw), "{tw}");
        let hover = (v.mass_kg * G / 4.0 / v.thrust_coeff).sqrt();
        assert!(hover > v.rotor_min_rad_s && hover < 0.75 * v.rotor_max_rad_s);
    }

    #[test]
    fn mixer_inverts_allocation_for_both_frames() {
        for frame in [Frame::X, Frame::Plus] {
            let v = Vehicle {
                frame,
                ..Vehicle::default()
            };
            let p = Plant::new(&v, 0.0).unwrap();
            let m = Vec3::new(0.3, -0.2, 0.05);
            let c = p.mix(30.0, &m);
            assert!(!c.saturated);
            let t = c.speed.map(|s| p.kf * s * s);
            let u = p.allocation * t;
            assert!((u[0] - 30.0).abs() < 1e-9 && (Vec3::new(u[1], u[2], u[3]) - m).norm() < 1e-9);
            let big = p.mix(100.0, &Vec3::zeros());
            assert!(big.saturated && big.thrust_ratio > 1.0);
        }
    }

    #[test]
    fn torque_free_spin_keeps_unit_quaternion_and_energy() {
        let v = Vehicle::default();
        let p = Plant::new(&v, 0.0).unwrap();
        let hover = (v.mass_kg * G / 4.0 / v.thrust_coeff).sqrt();
        let rotors = Vector4::repeat(hover);
        let w0 = Vec3::new(1.0, 0.2, 2.0);
        let mut x = pack(
            &Vec3::zeros(),
            &Vec3::zeros(),
            &UnitQuat::identity(),
            &w0,
            &rotors,
        );
        let energy = |x: &State| {
            let w = Vec3::new(x[10], x[11], x[12]);
            w.dot(&p.inertia.component_mul(&w))
        };
        let e0 = energy(&x);
        for _ in 0..5000 {
            x = p.step(&x, &rotors, &Vec3::zeros(), 1e-3);
        }
        let qn = (x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9]).sqrt();
        assert!((qn - 1.0).abs() < 1e-12);
        assert!((energy(&x) - e0).abs() < 1e-9 * e0);
    }
}
