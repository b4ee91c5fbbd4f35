//! CSV export of a plan's sampled trajectory in the local frame (`GET /v1/plans/{id}/samples.csv`).

use crate::eval::sampling::{RouteDistance, bounded_dt};
use crate::pipeline::PlanResult;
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
///
/// This is [`SamplesCsv`] written out whole; the service streams it instead.
pub fn samples_csv(result: &PlanResult, dt: f64) -> String {
    let mut w = SamplesCsv::new(result, dt);
    let mut out = String::with_capacity(64 * (w.rows_left() + 1));
    while let Some(chunk) = w.next_chunk(usize::MAX) {
        out.push_str(&chunk);
    }
    out
}

/// [`samples_csv`] in pieces: each [`SamplesCsv::next_chunk`] evaluates and formats at most the
/// rows asked for, so a download of 200,000 rows never holds more than one piece of text (and no
/// table of samples at all). The concatenated pieces are exactly [`samples_csv`].
pub struct SamplesCsv<R: std::ops::Deref<Target = PlanResult>> {
    result: R,
    route: RouteDistance,
    dt: f64,
    /// Grid samples t = i dt for i in 0..=last_grid.
    last_grid: usize,
    next: usize,
    /// Whether the final instant comes after the grid (when the grid misses it).
    tail: bool,
    rows_left: usize,
    header_done: bool,
}

impl<R: std::ops::Deref<Target = PlanResult>> SamplesCsv<R> {
    pub fn new(result: R, dt: f64) -> Self {
        let traj = &result.trajectory;
        let total = traj.duration_s();
        let usable = !traj.is_empty() && total.is_finite() && total >= 0.0;
        let dt = bounded_dt(dt, result.params.sample_dt_s, total, MAX_CSV_ROWS);
        let (last_grid, tail, rows) = if usable {
            // The same grid as `Trajectory::sample`.
            let n = (total / dt).floor() as usize;
            let tail = total - n as f64 * dt > 1e-9 * total.max(1.0);
            let rows = (n + 1 + usize::from(tail)).min(MAX_CSV_ROWS);
            (n, tail, rows)
        } else {
            (0, false, 0)
        };
        let route = RouteDistance::new(&result.route.waypoints);
        SamplesCsv {
            result,
            route,
            dt,
            last_grid,
            next: 0,
            tail,
            rows_left: rows,
            header_done: false,
        }
    }

    /// Data rows still to come.
    pub fn rows_left(&self) -> usize {
        self.rows_left
    }

    /// The next piece: the header first, then up to `max_rows` rows; None when done.
    pub fn next_chunk(&mut self, max_rows: usize) -> Option<String> {
        let mut out = String::new();
        if !self.header_done {
            self.header_done = true;
            out.push_str(SAMPLES_CSV_HEADER);
            out.push('\n');
        }
        if self.rows_left == 0 {
            return (!out.is_empty()).then_some(out);
        }
        let rows = max_rows.max(1).min(self.rows_left);
        out.reserve(64 * rows);
        let traj = &self.result.trajectory;
        let ev = traj.evaluator();
        for _ in 0..rows {
            let i = self.next;
            self.next += 1;
            let (t, st) = if i <= self.last_grid {
                let t = i as f64 * self.dt;
                let (seg, lt) = ev.locate(t);
                (t, traj.segments[seg].state(lt))
            } else {
                debug_assert!(self.tail);
                let last = &traj.segments[traj.segments.len() - 1];
                (traj.duration_s(), last.state(last.duration_s))
            };
            let (p, v) = (st.pos, st.vel);
            for x in [t, p.x, p.y, p.z, st.yaw, v.x, v.y, v.z] {
                cell(&mut out, x, false);
            }
            cell(&mut out, self.route.distance(&st.pos), true);
        }
        self.rows_left -= rows;
        Some(out)
    }
}

fn cell(out: &mut String, v: f64, last: bool) {
    if v.is_finite() {
        // Six decimals: micrometres and microseconds, no float noise.
        let _ = write!(out, "{v:.6}");
    }
    out.push(if last { '\n' } else { ',' });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures;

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

    /// The writer before streaming: sample the whole table, then format it.
    fn whole_table(result: &PlanResult, dt: f64) -> String {
        let s = crate::eval::sampling::sample_plan(result, dt, MAX_CSV_ROWS);
        let mut out = format!("{SAMPLES_CSV_HEADER}\n");
        for i in 0..s.len() {
            let (p, v) = (s.pos[i], s.vel[i]);
            for x in [s.t[i], p.x, p.y, p.z, s.yaw[i], v.x, v.y, v.z] {
                cell(&mut out, x, false);
            }
            cell(&mut out, s.deviation[i], true);
        }
        out
    }

    #[test]
    fn streamed_pieces_are_the_whole_table_byte_for_byte() {
        for (legs, dt) in [(3, 0.1), (3, 0.07), (40, 0.013), (2_000, 1e-4)] {
            let plan = fixtures::plan(legs, false);
            let whole = whole_table(&plan, dt);
            assert_eq!(samples_csv(&plan, dt), whole, "legs {legs}, dt {dt}");
            let mut w = SamplesCsv::new(std::sync::Arc::new(plan.clone()), dt);
            let rows = w.rows_left();
            assert_eq!(rows + 1, whole.lines().count());
            let mut joined = String::new();
            let mut pieces = 0;
            while let Some(c) = w.next_chunk(97) {
                assert!(c.lines().count() <= 98);
                joined.push_str(&c);
                pieces += 1;
            }
            assert_eq!(joined, whole);
            assert_eq!(pieces, rows.div_ceil(97).max(1));
            assert!(w.next_chunk(97).is_none());
        }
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
