//! CSV export of a plan's sampled trajectory in the local frame (`GET /v1/plans/{id}/samples.csv`).

use crate::pipeline::PlanResult;
use crate::plot::data::sample_plan;
use std::fmt::Write;

/// The media type of [`samples_csv`] (RFC 4180, with a header row).
pub const CSV_CONTENT_TYPE: &str = "text/csv; charset=utf-8; header=present";

/// The CSV header, one column per field of a row.
pub const SAMPLES_CSV_HEADER: &str = "t_s,x_m,y_m,z_m,yaw_rad,vx_mps,vy_mps,vz_mps,deviation_m";

/// Most data rows [`samples_csv`] writes; a longer plan is sampled more coarsely.
pub const MAX_CSV_ROWS: usize = 200_000;

/// Every `dt` seconds of the trajectory (endpoints included): time, position, yaw, velocity and
/// the distance to the nearest point of the route polyline. `dt` that is not positive and finite
/// falls back to the plan's `params.sample_dt_s`, then 0.1 s; it is stretched so that at most
/// [`MAX_CSV_ROWS`] rows come out. Non-finite values are left empty. Lines end in `\n`.
pub fn samples_csv(result: &PlanResult, dt: f64) -> String {
    let s = sample_plan(result, dt, MAX_CSV_ROWS);
    let mut out = String::with_capacity(64 * (s.len() + 1));
    out.push_str(SAMPLES_CSV_HEADER);
    out.push('\n');
    let cell = |out: &mut String, v: f64, last: bool| {
        if v.is_finite() {
            // Six decimals: micrometres and microseconds, no float noise.
            let _ = write!(out, "{v:.6}");
        }
        out.push(if last { '\n' } else { ',' });
    };
    for i in 0..s.len() {
        let (p, v) = (s.pos[i], s.vel[i]);
        for x in [s.t[i], p.x, p.y, p.z, s.yaw[i], v.x, v.y, v.z] {
            cell(&mut out, x, false);
        }
        cell(&mut out, s.deviation[i], true);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::fixtures;

    fn rows(csv: &str) -> Vec<Vec<&str>> {
        csv.lines()
            .skip(1)
            .map(|l| l.split(',').collect())
            .collect()
    }

    #[test]
    fn header_and_one_row_per_sample() {
        let plan = fixtures::plan(3, false);
        let csv = samples_csv(&plan, 0.1);
        assert_eq!(csv.lines().next(), Some(SAMPLES_CSV_HEADER));
        // 6 s at 0.1 s: t = 0, 0.1, ..., 6.0 (61 rows, the end may be appended once).
        let r = rows(&csv);
        assert!((61..=62).contains(&r.len()), "{}", r.len());
        assert!(r.iter().all(|c| c.len() == 9));
        let t: Vec<f64> = r.iter().map(|c| c[0].parse().unwrap()).collect();
        assert_eq!(t[0], 0.0);
        assert!((t.last().unwrap() - 6.0).abs() < 1e-6);
        assert!(t.windows(2).all(|w| w[1] > w[0]));
        // Start on the route, mid-leg 1 bulges up to 0.5 m away from it.
        let dev: Vec<f64> = r.iter().map(|c| c[8].parse().unwrap()).collect();
        assert!(dev[0] < 1e-9);
        let max = dev.iter().copied().fold(0.0, f64::max);
        assert!(
            max > 0.3 && max <= fixtures::bump(3).max(1.0) + 1e-9,
            "{max}"
        );
        // Position columns are the trajectory's.
        let x0: f64 = r[0][1].parse().unwrap();
        let z0: f64 = r[0][3].parse().unwrap();
        assert_eq!((x0, z0), (0.0, 20.0));
    }

    #[test]
    fn bad_dt_falls_back_to_the_plan_and_the_count_is_bounded() {
        let plan = fixtures::plan(3, false);
        assert_eq!(samples_csv(&plan, f64::NAN), samples_csv(&plan, 0.1));
        assert_eq!(
            samples_csv(&plan, -1.0).lines().count(),
            samples_csv(&plan, 0.1).lines().count()
        );
        let long = fixtures::plan(2_000, false);
        let csv = samples_csv(&long, 1e-4);
        assert!(csv.lines().count() <= MAX_CSV_ROWS + 1);
        let empty = PlanResult {
            trajectory: Default::default(),
            ..plan
        };
        assert_eq!(samples_csv(&empty, 0.1), format!("{SAMPLES_CSV_HEADER}\n"));
    }
}
