//! Where each unknown of the corridor QP sits in its variable vector: the 6 inner Bernstein control
//! points of every piece and axis first, then 3 (x y z) per free joint.

use crate::traj::poly::NCOEF;
use crate::traj::types::{Corridor, CorridorMode};

/// Inner control points per axis and segment.
pub const NI: usize = NCOEF - 2;

/// Index of the variable for inner control point m (1..=6) of segment i, axis a.
#[inline]
pub fn var(i: usize, a: usize, m: usize) -> usize {
    (i * 3 + a) * NI + (m - 1)
}

/// The first QP variable of each waypoint's joint offset (3 variables, x y z, after every piece's
/// inner control points), or `None` where the joint is fixed to its waypoint: the ends, dwell
/// points, joints without freedom, every joint outside `Exact` mode and every joint of a QP with
/// kinematic cones (whose rows assume fixed ends).
pub fn joint_vars(c: &Corridor, m: usize, dwell: &[usize], limited: bool) -> Vec<Option<usize>> {
    let mut next = 3 * NI * m;
    (0..=m)
        .map(|j| {
            let free = !limited
                && c.mode == CorridorMode::Exact
                && j > 0
                && j < m
                && dwell.binary_search(&j).is_err()
                && c.joint_box_m.get(j).is_some_and(|&f| f > 0.0);
            free.then(|| {
                next += 3;
                next - 3
            })
        })
        .collect()
}

/// The variables of one QP: `jv` per waypoint ([`joint_vars`]), and how many there are.
pub struct Layout {
    pub jv: Vec<Option<usize>>,
    /// 3 per free joint.
    pub n_joint_vars: usize,
    /// Inner control points and joint offsets together.
    pub nvar: usize,
}

impl Layout {
    /// The layout of `m` pieces in corridor `c` (`limited`: the QP has kinematic cones).
    pub fn new(c: &Corridor, m: usize, dwell: &[usize], limited: bool) -> Self {
        let jv = joint_vars(c, m, dwell, limited);
        let n_joint_vars = 3 * jv.iter().flatten().count();
        let nvar = 3 * NI * m + n_joint_vars;
        Self {
            jv,
            n_joint_vars,
            nvar,
        }
    }
}
