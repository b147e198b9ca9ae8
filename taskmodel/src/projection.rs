//! Turning raw row estimates into probabilities: plain row normalisation, the exact
//! sort-based Euclidean projection onto the simplex (one row at a time), and the Clarabel QP
//! that projects a whole matrix onto row-stochastic matrices with structural zeros and
//! declared equalities between entries, naming the declared constraints that conflict when
//! they cannot all hold.
//!
//! The matrix here is generic: rows are independent distributions (for a transition tensor,
//! one row per (action, state) pair), columns are outcomes.

use std::collections::{BTreeMap, BTreeSet};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};
use thiserror::Error;

/// Interior-point solutions sit near, not on, inactive bounds: entries below this are zero.
pub const QP_ZERO_CLAMP: f64 = 1e-9;

/// A declared group of equality constraints: within each set, all entries `(row, column)`
/// must be equal.
#[derive(Clone, Debug, PartialEq)]
pub struct EqualityGroup {
    pub name: String,
    pub sets: Vec<Vec<(usize, usize)>>,
}

/// Why a projection failed.
#[derive(Debug, Error, PartialEq)]
pub enum ProjectionError {
    #[error("projection: {0}")]
    Shape(String),
    /// Normalisation needs a positive row sum.
    #[error("projection: row {row} of the raw estimate sums to {sum}; it cannot be normalised")]
    ZeroRow { row: usize, sum: f64 },
    /// Normalisation needs non-negative estimates (the QP accepts any finite values).
    #[error(
        "projection: entry ({row}, {col}) of the raw estimate is {value}; normalisation needs non-negative values"
    )]
    NegativeEntry { row: usize, col: usize, value: f64 },
    /// The listed groups (indices into the caller's groups, a minimal conflicting subset)
    /// cannot hold together with rows summing to 1, non-negativity and the structural zeros.
    /// `empty_row` is a row the groups force to all zeros, when that is the reason.
    #[error(
        "projection: equality groups {groups:?} cannot all hold with row-stochastic rows and the structural zeros"
    )]
    Infeasible {
        groups: Vec<usize>,
        empty_row: Option<usize>,
    },
    #[error("projection: the QP solver stopped with status {status}")]
    Solver { status: String },
}

/// Divides every row by its sum.
pub fn normalize_rows(raw: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, ProjectionError> {
    raw.iter()
        .enumerate()
        .map(|(r, row)| {
            if let Some((c, &value)) = row
                .iter()
                .enumerate()
                .find(|(_, v)| v.is_nan() || **v < 0.0)
            {
                return Err(ProjectionError::NegativeEntry {
                    row: r,
                    col: c,
                    value,
                });
            }
            let sum: f64 = row.iter().sum();
            if !(sum > 0.0 && sum.is_finite()) {
                return Err(ProjectionError::ZeroRow { row: r, sum });
            }
            Ok(row.iter().map(|v| v / sum).collect())
        })
        .collect()
}

/// Exact Euclidean projection of `p` onto `{x >= 0, sum x = 1, x_i = 0 where !allowed[i]}`
/// by sorting (Duchi et al. 2008). `None` when no entry is allowed.
pub fn project_simplex_exact(p: &[f64], allowed: &[bool]) -> Option<Vec<f64>> {
    let idx: Vec<usize> = (0..p.len()).filter(|&i| allowed[i]).collect();
    if idx.is_empty() {
        return None;
    }
    let mut u: Vec<f64> = idx.iter().map(|&i| p[i]).collect();
    u.sort_by(|a, b| b.total_cmp(a));
    let mut cumulative = 0.0;
    let mut theta = 0.0;
    for (k, &uk) in u.iter().enumerate() {
        cumulative += uk;
        let t = (cumulative - 1.0) / (k as f64 + 1.0);
        if uk - t > 0.0 {
            theta = t;
        }
    }
    let mut x = vec![0.0; p.len()];
    for &i in &idx {
        x[i] = (p[i] - theta).max(0.0);
    }
    Some(x)
}

/// The QP after tying equal entries into shared variables ("classes") and dropping entries
/// fixed at zero: minimise sum_k weight_k z_k^2 - 2 linear_k z_k subject to the row sums.
/// Everything but `linear` depends on the structure alone (the allowed entries and the
/// groups), so [`RowQp`] builds it once for every raw estimate of the same structure.
struct Structure {
    /// Per entry, its class, or `None` when it is fixed at zero.
    class_of: Vec<Vec<Option<usize>>>,
    weight: Vec<f64>,
    /// Distinct row-sum constraints: (class, multiplicity) pairs, each summing to 1.
    constraints: Vec<Vec<(usize, f64)>>,
    /// Per class, the (constraint, multiplicity) pairs it appears in.
    incidence: Vec<Vec<(usize, f64)>>,
    clarabel: ClarabelForm,
}

/// The reduced problem of one raw estimate: the structure and the linear terms.
struct Reduced<'s> {
    structure: &'s Structure,
    linear: Vec<f64>,
}

fn find_root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

fn union(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (find_root(parent, a), find_root(parent, b));
    // The smaller index becomes the root so that the zero node (index 0) stays a root.
    if ra < rb {
        parent[rb] = ra;
    } else if rb < ra {
        parent[ra] = rb;
    }
}

/// Builds the reduced problem's structure, or returns a row left without any free entry.
fn structure(allowed: &[Vec<bool>], groups: &[&EqualityGroup]) -> Result<Structure, usize> {
    let cols = allowed.first().map_or(0, |r| r.len());
    let node = |r: usize, c: usize| 1 + r * cols + c; // node 0 = "fixed at zero"
    let mut parent: Vec<usize> = (0..1 + allowed.len() * cols).collect();
    for (r, row) in allowed.iter().enumerate() {
        for (c, &ok) in row.iter().enumerate() {
            if !ok {
                union(&mut parent, 0, node(r, c));
            }
        }
    }
    for g in groups {
        for set in &g.sets {
            for w in set.windows(2) {
                union(&mut parent, node(w[0].0, w[0].1), node(w[1].0, w[1].1));
            }
        }
    }
    let zero_root = find_root(&mut parent, 0);
    let mut class_of_root: BTreeMap<usize, usize> = BTreeMap::new();
    let mut class_of = vec![vec![None; cols]; allowed.len()];
    let mut weight = Vec::new();
    for (r, classes) in class_of.iter_mut().enumerate() {
        for (c, class) in classes.iter_mut().enumerate() {
            let root = find_root(&mut parent, node(r, c));
            if root == zero_root {
                continue;
            }
            let next = class_of_root.len();
            let k = *class_of_root.entry(root).or_insert(next);
            if k == weight.len() {
                weight.push(0.0);
            }
            weight[k] += 1.0;
            *class = Some(k);
        }
    }
    let mut constraints: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut seen = BTreeSet::new();
    for (r, row) in class_of.iter().enumerate() {
        let mut counts: BTreeMap<usize, u32> = BTreeMap::new();
        for k in row.iter().flatten() {
            *counts.entry(*k).or_insert(0) += 1;
        }
        if counts.is_empty() {
            return Err(r);
        }
        let key: Vec<(usize, u32)> = counts.into_iter().collect();
        if seen.insert(key.clone()) {
            constraints.push(key.into_iter().map(|(k, m)| (k, f64::from(m))).collect());
        }
    }
    let mut incidence: Vec<Vec<(usize, f64)>> = vec![Vec::new(); weight.len()];
    for (i, row) in constraints.iter().enumerate() {
        for &(k, a) in row {
            incidence[k].push((i, a));
        }
    }
    let clarabel = ClarabelForm::new(&weight, &constraints);
    Ok(Structure {
        class_of,
        weight,
        constraints,
        incidence,
        clarabel,
    })
}

impl Structure {
    /// The linear terms of `raw`: per class, the sum of its entries in row-major order.
    fn reduce(&self, raw: &[Vec<f64>]) -> Reduced<'_> {
        let mut linear = vec![0.0; self.weight.len()];
        for (row, classes) in raw.iter().zip(&self.class_of) {
            for (&v, class) in row.iter().zip(classes) {
                if let Some(k) = class {
                    linear[*k] += v;
                }
            }
        }
        Reduced {
            structure: self,
            linear,
        }
    }
}

enum QpOutcome {
    Solved(Vec<f64>),
    Infeasible,
}

/// The QP's matrices and cones in Clarabel's form, which depend on the structure alone.
struct ClarabelForm {
    p: CscMatrix<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl ClarabelForm {
    fn new(weight: &[f64], constraints: &[Vec<(usize, f64)>]) -> Self {
        let n = weight.len();
        let diag: Vec<usize> = (0..n).collect();
        let p = CscMatrix::new_from_triplets(n, n, diag.clone(), diag, weight.to_vec());
        let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (i, row) in constraints.iter().enumerate() {
            for &(k, m) in row {
                ai.push(i);
                aj.push(k);
                av.push(m);
            }
            b.push(1.0);
        }
        let m_eq = constraints.len();
        for k in 0..n {
            ai.push(m_eq + k);
            aj.push(k);
            av.push(-1.0);
            b.push(0.0);
        }
        let a = CscMatrix::new_from_triplets(m_eq + n, n, ai, aj, av);
        let cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(m_eq), NonnegativeConeT(n)];
        ClarabelForm { p, a, b, cones }
    }
}

fn solve_reduced(red: &Reduced) -> Result<QpOutcome, ProjectionError> {
    let s = red.structure;
    let q: Vec<f64> = red.linear.iter().map(|v| -v).collect();
    let m_eq = s.constraints.len();
    let settings = DefaultSettingsBuilder::<f64>::default()
        .verbose(false)
        .max_threads(1)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .map_err(|e| ProjectionError::Solver {
            status: format!("invalid settings: {e}"),
        })?;
    let form = &s.clarabel;
    let mut solver = DefaultSolver::new(&form.p, &q, &form.a, &form.b, &form.cones, settings)
        .map_err(|e| ProjectionError::Solver {
            status: format!("setup failed: {e:?}"),
        })?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let x = &solver.solution.x;
            // Duals of the non-negativity rows follow the equality rows.
            let bound_dual = &solver.solution.z[m_eq..];
            let by_dual: Vec<bool> = x.iter().zip(bound_dual).map(|(&v, &d)| v < d).collect();
            let by_size: Vec<bool> = x.iter().map(|&v| v < POLISH_ACTIVE).collect();
            let polished = polish(red, &by_dual).or_else(|| polish(red, &by_size));
            Ok(QpOutcome::Solved(polished.unwrap_or_else(|| x.clone())))
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Ok(QpOutcome::Infeasible)
        }
        s => Err(ProjectionError::Solver {
            status: format!("{s:?}"),
        }),
    }
}

/// Second guess for the active bounds when polishing: entries below this.
const POLISH_ACTIVE: f64 = 1e-7;

/// Interior-point solutions sit a little inside the boundary when a bound's multiplier is
/// small (e.g. 5e-7 instead of 0). Polishing takes a guess of the active bounds (`active[k]`:
/// class k is 0; first guess: primal value below its bound's dual), solves the
/// equality-constrained least-squares problem on the other classes exactly, and keeps the
/// result only if it satisfies the optimality conditions (then it is the exact optimum).
fn polish(red: &Reduced, active: &[bool]) -> Option<Vec<f64>> {
    let s = red.structure;
    let n = s.weight.len();
    let free: Vec<bool> = active.iter().map(|a| !a).collect();
    let m = s.constraints.len();
    // M = A_F W^-1 A_F^T and r = A_F W^-1 l - 1, so that nu = 2 M^-1 r; M row-major.
    let mut mat = vec![0.0; m * m];
    let mut rhs = vec![-1.0; m];
    for k in (0..n).filter(|&k| free[k]) {
        for &(i, a) in &s.incidence[k] {
            rhs[i] += a * red.linear[k] / s.weight[k];
            for &(j, b) in &s.incidence[k] {
                mat[i * m + j] += a * b / s.weight[k];
            }
        }
    }
    let nu: Vec<f64> = solve_psd(mat, rhs)?.into_iter().map(|v| 2.0 * v).collect();
    let mut at_nu = vec![0.0; n];
    for (i, row) in s.constraints.iter().enumerate() {
        for &(k, a) in row {
            at_nu[k] += a * nu[i];
        }
    }
    let mut out = vec![0.0; n];
    for k in 0..n {
        if free[k] {
            let v = (2.0 * red.linear[k] - at_nu[k]) / (2.0 * s.weight[k]);
            if v < -1e-12 {
                return None;
            }
            out[k] = v.max(0.0);
        } else if -2.0 * red.linear[k] + at_nu[k] < -1e-9 {
            // The bound's multiplier would be negative: the guessed active set is wrong.
            return None;
        }
    }
    for row in &s.constraints {
        let s: f64 = row.iter().map(|&(k, a)| a * out[k]).sum();
        if (s - 1.0).abs() > 1e-10 {
            return None;
        }
    }
    Some(out)
}

/// Solves M x = r for a symmetric positive semidefinite M (row-major, `r.len()` square) by
/// Gaussian elimination that skips (near-)zero pivots, setting those unknowns to 0; `None`
/// if the system is inconsistent.
fn solve_psd(mut mat: Vec<f64>, mut rhs: Vec<f64>) -> Option<Vec<f64>> {
    let m = rhs.len();
    let scale = (0..m)
        .map(|i| mat[i * m + i].abs())
        .fold(0.0, f64::max)
        .max(1.0);
    let mut pivot_ok = vec![false; m];
    for c in 0..m {
        if mat[c * m + c].abs() <= 1e-12 * scale {
            continue;
        }
        pivot_ok[c] = true;
        let (upper, lower) = mat.split_at_mut((c + 1) * m);
        let pivot = &upper[c * m..];
        for (offset, row) in lower.chunks_exact_mut(m).enumerate() {
            let f = row[c] / pivot[c];
            if f != 0.0 {
                for (v, p) in row[c..].iter_mut().zip(&pivot[c..]) {
                    *v -= f * p;
                }
                rhs[c + 1 + offset] -= f * rhs[c];
            }
        }
    }
    let mut x = vec![0.0; m];
    for c in (0..m).rev() {
        if !pivot_ok[c] {
            // A dependent constraint: consistent only if nothing is left on its right side.
            if rhs[c].abs() > 1e-9 * scale {
                return None;
            }
            continue;
        }
        let mut v = rhs[c];
        for k in (c + 1)..m {
            v -= mat[c * m + k] * x[k];
        }
        x[c] = v / mat[c * m + c];
    }
    Some(x)
}

fn check_shape(
    raw: &[Vec<f64>],
    allowed: &[Vec<bool>],
    groups: &[EqualityGroup],
) -> Result<(), ProjectionError> {
    let cols = raw.first().map_or(0, |r| r.len());
    if allowed.len() != raw.len() {
        return Err(ProjectionError::Shape(format!(
            "{} rows of estimates but {} rows of allowed entries",
            raw.len(),
            allowed.len()
        )));
    }
    for (r, (row, ok)) in raw.iter().zip(allowed).enumerate() {
        if row.len() != cols || ok.len() != cols {
            return Err(ProjectionError::Shape(format!(
                "row {r} does not have {cols} columns"
            )));
        }
        if row.iter().any(|v| !v.is_finite()) {
            return Err(ProjectionError::Shape(format!(
                "row {r} has a non-finite estimate"
            )));
        }
    }
    for g in groups {
        for &(r, c) in g.sets.iter().flatten() {
            if r >= raw.len() || c >= cols {
                return Err(ProjectionError::Shape(format!(
                    "equality group `{}` refers to entry ({r}, {c}) outside the matrix",
                    g.name
                )));
            }
        }
    }
    Ok(())
}

/// Least-squares projection of `raw` onto row-stochastic matrices that are zero where
/// `allowed` is false and satisfy every group's equalities, solved with Clarabel.
/// Entries the solver leaves below [`QP_ZERO_CLAMP`] become 0 and rows are renormalised.
/// When the constraints conflict, returns [`ProjectionError::Infeasible`] with a minimal
/// subset of groups that conflict (found by dropping groups one at a time).
pub fn project_rows_qp(
    raw: &[Vec<f64>],
    allowed: &[Vec<bool>],
    groups: &[EqualityGroup],
) -> Result<Vec<Vec<f64>>, ProjectionError> {
    check_shape(raw, allowed, groups)?;
    let all: Vec<&EqualityGroup> = groups.iter().collect();
    project_checked(raw, allowed, groups, structure(allowed, &all).as_ref())
}

/// [`project_rows_qp`] for many raw estimates of one structure (the same allowed entries
/// and groups): what depends on the structure alone (the classes of tied entries, the
/// row-sum constraints, the QP's matrices) is built once. Every projection is the same
/// bits as [`project_rows_qp`]'s, and fails the same way.
pub struct RowQp {
    allowed: Vec<Vec<bool>>,
    groups: Vec<EqualityGroup>,
    /// None when the groups do not fit the allowed entries' shape (every raw estimate of
    /// that shape then fails [`check_shape`]).
    structure: Option<Result<Structure, usize>>,
}

impl RowQp {
    pub fn new(allowed: Vec<Vec<bool>>, groups: Vec<EqualityGroup>) -> Self {
        let cols = allowed.first().map_or(0, |r| r.len());
        let fits = allowed.iter().all(|r| r.len() == cols)
            && groups
                .iter()
                .flat_map(|g| g.sets.iter().flatten())
                .all(|&(r, c)| r < allowed.len() && c < cols);
        let structure = fits.then(|| {
            let all: Vec<&EqualityGroup> = groups.iter().collect();
            structure(&allowed, &all)
        });
        RowQp {
            allowed,
            groups,
            structure,
        }
    }

    /// [`project_rows_qp`]`(raw, allowed, groups)` with this structure's allowed entries and
    /// groups.
    pub fn project(&self, raw: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, ProjectionError> {
        check_shape(raw, &self.allowed, &self.groups)?;
        match &self.structure {
            Some(s) => project_checked(raw, &self.allowed, &self.groups, s.as_ref()),
            // Not reached: a raw estimate that passes check_shape fits the groups.
            None => project_rows_qp(raw, &self.allowed, &self.groups),
        }
    }
}

/// The projection of a raw estimate that passed [`check_shape`], on its structure.
fn project_checked(
    raw: &[Vec<f64>],
    allowed: &[Vec<bool>],
    groups: &[EqualityGroup],
    structure: Result<&Structure, &usize>,
) -> Result<Vec<Vec<f64>>, ProjectionError> {
    let solution = match structure {
        Ok(s) => {
            let red = s.reduce(raw);
            match solve_reduced(&red)? {
                QpOutcome::Solved(z) => Some((s, z)),
                QpOutcome::Infeasible => None,
            }
        }
        Err(_) => None,
    };
    let Some((s, z)) = solution else {
        return Err(minimal_conflict(raw, allowed, groups)?);
    };
    let mut out = Vec::with_capacity(raw.len());
    for (r, classes) in s.class_of.iter().enumerate() {
        let mut row: Vec<f64> = classes
            .iter()
            .map(|k| match k {
                Some(k) if z[*k] >= QP_ZERO_CLAMP => z[*k],
                _ => 0.0,
            })
            .collect();
        let sum: f64 = row.iter().sum();
        if (sum - 1.0).abs() > 1e-6 {
            return Err(ProjectionError::Solver {
                status: format!("inaccurate solution: row {r} sums to {sum}"),
            });
        }
        row.iter_mut().for_each(|v| *v /= sum);
        out.push(row);
    }
    Ok(out)
}

/// Deletion filter: drop each group in turn and keep it dropped if the rest still conflict.
fn minimal_conflict(
    raw: &[Vec<f64>],
    allowed: &[Vec<bool>],
    groups: &[EqualityGroup],
) -> Result<ProjectionError, ProjectionError> {
    let feasible = |keep: &[usize]| -> Result<bool, ProjectionError> {
        let subset: Vec<&EqualityGroup> = keep.iter().map(|&g| &groups[g]).collect();
        match structure(allowed, &subset) {
            Err(_) => Ok(false),
            Ok(s) => Ok(matches!(
                solve_reduced(&s.reduce(raw))?,
                QpOutcome::Solved(_)
            )),
        }
    };
    let mut keep: Vec<usize> = (0..groups.len()).collect();
    for g in 0..groups.len() {
        let trial: Vec<usize> = keep.iter().copied().filter(|&k| k != g).collect();
        if !feasible(&trial)? {
            keep = trial;
        }
    }
    let subset: Vec<&EqualityGroup> = keep.iter().map(|&g| &groups[g]).collect();
    let empty_row = structure(allowed, &subset).err();
    Ok(ProjectionError::Infeasible {
        groups: keep,
        empty_row,
    })
}
