//! `setpoints.csv`: the trajectory sampled at the plan's `sample_dt_s`, in WGS84, for offboard
//! control. This is the faithful form of the plan (a waypoint mission is always an approximation).
//!
//! Columns: `t_s, lat_deg, lon_deg, alt_m` (height above the WGS84 ellipsoid, the origin's datum),
//! `vn_mps, ve_mps, vd_mps` (north, east, down in the tangent plane under the vehicle) and
//! `heading_deg` (clockwise from true north, from the plan's yaw).

use super::input::ExportInput;
use super::samples::MAX_CSV_ROWS;
use crate::eval::sampling::sample_plan;
use std::fmt::Write;

/// The header row.
pub const SETPOINTS_CSV_HEADER: &str = "t_s,lat_deg,lon_deg,alt_m,vn_mps,ve_mps,vd_mps,heading_deg";

/// The setpoints, one row per sample (at most [`MAX_CSV_ROWS`]), lines ending in `\n`.
pub fn csv(input: &ExportInput<'_>) -> String {
    let o = &input.origin;
    let s = sample_plan(input.result, input.result.params.sample_dt_s, MAX_CSV_ROWS);
    let mut out = String::with_capacity(96 * (s.len() + 1));
    out.push_str(SETPOINTS_CSV_HEADER);
    out.push('\n');
    for i in 0..s.len() {
        let p = s.pos[i];
        let g = o.to_geodetic(&p);
        let [vn, ve, vd] = o.velocity_ned_at(&p, &s.vel[i]);
        let h = o.heading_at_deg(&p, s.yaw[i]);
        // 1e-10 degree is about 0.01 mm; micrometres and micro-units elsewhere.
        let _ = writeln!(
            out,
            "{:.6},{:.10},{:.10},{:.6},{vn:.6},{ve:.6},{vd:.6},{h:.6}",
            s.t[i], g.lat_deg, g.lon_deg, g.alt_m
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::testing;
    use super::*;
    use crate::geo::Geodetic;

    #[test]
    fn rows_convert_back_to_the_trajectory() {
        let (plan, scene) = (testing::plan(), testing::scene());
        let input = ExportInput::new(&plan, &scene).unwrap();
        let text = csv(&input);
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(SETPOINTS_CSV_HEADER));
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
            .collect();
        // 12 s at 0.1 s.
        assert!((121..=122).contains(&rows.len()), "{}", rows.len());
        for r in &rows {
            assert_eq!(r.len(), 8);
            let st = plan.trajectory.state(r[0]);
            let back = input.origin.to_local(&Geodetic {
                lat_deg: r[1],
                lon_deg: r[2],
                alt_m: r[3],
            });
            assert!((back - st.pos).norm() < 1e-3, "{back} {}", st.pos);
            // Speed is preserved by the rotation; down is minus up.
            let speed = (r[4] * r[4] + r[5] * r[5] + r[6] * r[6]).sqrt();
            assert!((speed - st.vel.norm()).abs() < 1e-5);
            assert!((r[6] + st.vel.z).abs() < 1e-3);
            assert!((0.0..360.0).contains(&r[7]));
            let want = input.origin.heading_deg(st.yaw);
            assert!(crate::geo::signed_deg(r[7] - want).abs() < 0.01);
        }
    }
}
