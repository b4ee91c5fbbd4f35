//! The one place where the math backends meet.
//!
//! The project computes with nalgebra (`Vec3`, `Mat3`, `UnitQuat`); parry3d-f64 0.31 speaks glam
//! (`parry3d_f64::math::Vector`, `Pose`). Every conversion between the two lives here, so no other
//! module names glam.

pub use nalgebra::Vector3;

/// A 3x3 matrix.
pub type Mat3 = nalgebra::Matrix3<f64>;
/// A rotation.
pub type UnitQuat = nalgebra::UnitQuaternion<f64>;

/// A 3-D vector or point in metres (world frame: x across the quay, boom toward -x over the water;
/// y along the quay; z up).
pub type Vec3 = nalgebra::Vector3<f64>;

/// parry's vector type (glam `DVec3` under the `f64` feature).
pub type PVec = parry3d_f64::math::Vector;
/// parry's rigid pose type.
pub type PPose = parry3d_f64::math::Pose;

/// nalgebra -> parry.
#[inline]
pub fn to_parry(v: &Vec3) -> PVec {
    PVec::new(v.x, v.y, v.z)
}

/// parry -> nalgebra.
#[inline]
pub fn from_parry(v: PVec) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

/// A parry pose from a translation and a unit quaternion.
pub fn pose(translation: &Vec3, rotation: &UnitQuat) -> PPose {
    let q = rotation.quaternion();
    let rot = parry3d_f64::math::Rot3::from_xyzw(q.i, q.j, q.k, q.w);
    PPose::from_parts(to_parry(translation), rot)
}

/// `[x, y, z]` as used on the wire -> `Vec3`.
#[inline]
pub fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// `Vec3` -> `[x, y, z]`.
#[inline]
pub fn arr(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Whether every component is finite.
#[inline]
pub fn finite3(a: &[f64; 3]) -> bool {
    a.iter().all(|c| c.is_finite())
}

/// Distance from point `p` to the segment `a`-`b`, and the parameter in [0, 1] of the nearest point.
pub fn point_segment_distance(p: &Vec3, a: &Vec3, b: &Vec3) -> (f64, f64) {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let s = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((a + ab * s - p).norm(), s)
}
