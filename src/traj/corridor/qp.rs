//! The clarabel call: the fast settings, the solver kept per thread for the next QP of the same
//! sparsity pattern, and the fallback to clarabel's defaults. Why the fast settings are safe, with
//! the measurements: docs/corridor.md, "Solving".

use crate::traj::error::TrajError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// How closely the solver closes the duality gap of a corridor QP (relative and absolute, on the
/// objective divided by the reference cost, so of order 1). Feasibility keeps clarabel's 1e-8
/// either way, and every answer passes the same accuracy checks (residual, continuity jump), so a
/// coarse answer is as feasible as a fine one and differs only in how close to the optimum its
/// cost is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Gap {
    /// 1e-7: `balanced`, the paper's methods and every call that does not ask for less.
    #[default]
    Fine,
    /// 1e-3: `fastest`. Its re-timing rounds only read each piece's limit ratios, and its flight
    /// is proven from the answer it gets, not from the optimum's cost.
    Coarse,
}

impl Gap {
    pub fn tol(self) -> f64 {
        match self {
            Gap::Fine => 1e-7,
            Gap::Coarse => 1e-3,
        }
    }
}

/// What one clarabel run returned.
pub struct QpAnswer {
    pub status: SolverStatus,
    pub x: Vec<f64>,
    pub iterations: u32,
    /// Solved with the fast settings (so a failed accuracy check may retry with the defaults).
    pub fast: bool,
}

/// The fast settings: no equilibration, no presolve, no iterative refinement, and a relative and
/// absolute duality gap of `gap` (1e-7 for [`Gap::Fine`]) instead of 1e-8.
///
/// The problem is scaled by construction (variables are metres of offset from the UQP optimum, the
/// objective is divided by the UQP cost, every constraint row has entries of at most 1 in
/// magnitude), so equilibration only moves the iterates. Presolve only removes rows with infinite
/// bounds, and there are none. Feasibility (`tol_feas`) keeps clarabel's 1e-8, and the result is
/// still checked (residual, continuity jump). Without equilibration and presolve clarabel accepts
/// new data for the same sparsity pattern, and a solve after `update_data` is then bit for bit the
/// solve of a fresh solver (checked by a test): the AMD ordering, the symbolic factorisation and
/// the KKT assembly are done once per pattern.
fn fast_settings(gap: Gap) -> Result<DefaultSettings<f64>, TrajError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .equilibrate_enable(false)
        .presolve_enable(false)
        .iterative_refinement_enable(false)
        .tol_gap_abs(gap.tol())
        .tol_gap_rel(gap.tol())
        .build()
        .map_err(|e| TrajError::Solver {
            detail: format!("settings: {e}"),
        })
}

/// A solver kept for the next QP of the same sparsity pattern and cones on this thread (the
/// re-timing rounds solve the same pattern with new durations).
pub struct CachedSolver {
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    cones: Vec<SupportedConeT<f64>>,
    solver: DefaultSolver<f64>,
}

impl CachedSolver {
    fn fits(&self, p: &CscMatrix<f64>, a: &CscMatrix<f64>, cones: &[SupportedConeT<f64>]) -> bool {
        self.p_colptr == p.colptr
            && self.p_rowval == p.rowval
            && self.a_colptr == a.colptr
            && self.a_rowval == a.rowval
            && self.cones == cones
    }
}

/// The largest QP (nonzeros of P and A together) whose solver a thread keeps for the next solve.
/// A kept solver outlives its job and is not counted in the service's memory budget, so only
/// problems of the size of a few cranes are kept (the default crane's 84 pieces give roughly
/// 30,000 nonzeros, counted from the rows, and a solver of a few MB); a client's larger scene gets
/// a fresh solver per solve, freed with it.
const CACHE_MAX_NNZ: usize = 200_000;

thread_local! {
    pub(super) static CACHED: std::cell::RefCell<Option<CachedSolver>> = const { std::cell::RefCell::new(None) };
}

/// Runs clarabel on 1/2 y^T P y + q^T y subject to A y + s = b, s in `cones`: with the fast settings
/// and the duality gap `fast` on the thread's cached solver, or (`None`) on a fresh solver with
/// clarabel's defaults.
pub fn solve_qp(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    fast: Option<Gap>,
) -> Result<QpAnswer, TrajError> {
    let answer = |s: &DefaultSolver<f64>| QpAnswer {
        status: s.solution.status,
        x: s.solution.x.clone(),
        iterations: s.solution.iterations,
        fast: fast.is_some(),
    };
    let setup = |e: clarabel::solver::SolverError| TrajError::Solver {
        detail: format!("setup: {e:?}"),
    };
    let Some(gap) = fast else {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .build()
            .map_err(|e| TrajError::Solver {
                detail: format!("settings: {e}"),
            })?;
        let mut solver = DefaultSolver::new(p, q, a, b, cones, settings).map_err(setup)?;
        solver.solve();
        return Ok(answer(&solver));
    };
    if p.nnz() + a.nnz() > CACHE_MAX_NNZ {
        // Too big to keep past this solve (see `CACHE_MAX_NNZ`): a fresh solver with the same
        // settings, dropped at the end; the same bits as a cached one.
        let mut solver =
            DefaultSolver::new(p, q, a, b, cones, fast_settings(gap)?).map_err(setup)?;
        solver.solve();
        return Ok(answer(&solver));
    }
    CACHED.with(|cell| {
        let mut slot = cell.borrow_mut();
        // Reuse the cached solver when the pattern matches and clarabel takes the new data.
        let reused = match slot.as_mut() {
            Some(c) if c.fits(p, a, cones) => {
                c.solver.update_data(p, &q.to_vec(), a, &b.to_vec()).is_ok()
            }
            _ => false,
        };
        if !reused {
            *slot = None;
            let solver =
                DefaultSolver::new(p, q, a, b, cones, fast_settings(gap)?).map_err(setup)?;
            *slot = Some(CachedSolver {
                p_colptr: p.colptr.clone(),
                p_rowval: p.rowval.clone(),
                a_colptr: a.colptr.clone(),
                a_rowval: a.rowval.clone(),
                cones: cones.to_vec(),
                solver,
            });
        }
        let c = slot.as_mut().expect("just filled");
        // The kept solver may come from a solve at the other gap.
        if c.solver.settings().tol_gap_rel != gap.tol() {
            c.solver
                .update_settings(fast_settings(gap)?)
                .map_err(|e| TrajError::Solver {
                    detail: format!("settings: {e:?}"),
                })?;
        }
        c.solver.solve();
        Ok(answer(&c.solver))
    })
}
