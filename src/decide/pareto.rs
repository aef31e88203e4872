//! Pareto sets for two minimised objectives (docs/model.md §6).
//!
//! Each row is an instance with a fuel index `F` and an NVH index `N`, both to be
//! minimised. This module knows nothing about the driveline: the caller groups instances
//! per speed window (and any other non-decision axis) and passes one group at a time, so
//! the same code serves every window and every table rule.
//!
//! # Definitions
//!
//! * **Dominance.** Point `a` dominates point `b` iff
//!
//!   ```text
//!   a.f <= b.f  &&  a.n <= b.n  &&  (a.f < b.f || a.n < b.n)
//!   ```
//!
//!   (Pareto dominance: no worse in both objectives, strictly better in at least one).
//!   See [`dominates`].
//! * **Duplicates.** Points with identical `(f, n)` do not dominate each other. They form
//!   one [`FrontEntry`] that carries all their ids (in ascending id order). `-0.0` and `+0.0`
//!   are the same coordinate (IEEE `==`); entries store `+0.0`.
//! * **Non-finite rows.** A row with NaN or ±inf in `f` or `n` never enters a front; its id
//!   is returned in [`ParetoFronts::non_finite`] (input order).
//! * **Ranks.** Rank 1 is the set of finite points no finite point dominates; rank `r + 1` is
//!   rank 1 of what remains after removing ranks `1..=r`.
//!
//! # Algorithm
//!
//! The finite rows are sorted once by `(f, n, id)` ascending, `O(n log n)`, and runs of equal
//! `(f, n)` are merged into entries. After the sort every entry that precedes entry `e` has
//! `f <= e.f`, and if it has `f == e.f` it has `n < e.n`; so `e` is dominated iff some earlier
//! entry has `n <= e.n`. One sweep keeping the running minimum of `n` therefore extracts
//! rank 1 in `O(n)`; the remainder keeps its order, so each further rank costs one more sweep:
//! `O(n log n + r·n)` for `r` ranks. Every front comes out sorted by `f` strictly ascending,
//! hence `n` strictly descending.
//!
//! # Table rules
//!
//! [`min_f_subject_to_n`], [`min_n_subject_to_f`] and [`knee`] pick one entry per window. They
//! are generic over [`Objectives`], so they take a front (`&[FrontEntry]`) or raw points
//! (`&[Point]`); the first two give the same `(f, n)` either way, because the lexicographic
//! optimum of a constrained set is never dominated. A window where no point meets the rule is
//! an [`Infeasible`] value naming the reason, never a silently filled cell.

use serde::{Deserialize, Serialize};

/// One input row: an instance's objectives, both minimised.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Caller's instance id (e.g. the sweep's instance index); carried through unchanged.
    pub id: u64,
    /// Fuel index `F` (dimensionless, docs/model.md §5); lower is better.
    pub f: f64,
    /// NVH index `N` (dimensionless, docs/model.md §5); lower is better.
    pub n: f64,
}

/// One point of a front: a distinct `(f, n)` and every input id that has it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrontEntry {
    /// Fuel index `F` shared by all `ids`.
    pub f: f64,
    /// NVH index `N` shared by all `ids`.
    pub n: f64,
    /// Ids of the input rows with exactly this `(f, n)`, ascending (never empty when built by
    /// [`non_dominated_sort`]).
    pub ids: Vec<u64>,
}

/// The result of [`non_dominated_sort`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParetoFronts {
    /// `fronts[r]` is rank `r + 1`, sorted by `f` strictly ascending (so `n` strictly
    /// descending). At most `max_rank` fronts; no empty fronts.
    pub fronts: Vec<Vec<FrontEntry>>,
    /// Ids of rows with a NaN or infinite objective, in input order. They are in no front.
    pub non_finite: Vec<u64>,
    /// Number of finite input rows (not entries) left outside the returned fronts because
    /// `max_rank` was reached.
    pub unranked: usize,
}

/// Access to the two objectives, so the table rules take points or front entries alike.
pub trait Objectives {
    /// Fuel index `F`.
    fn f(&self) -> f64;
    /// NVH index `N`.
    fn n(&self) -> f64;
}

impl Objectives for Point {
    fn f(&self) -> f64 {
        self.f
    }
    fn n(&self) -> f64 {
        self.n
    }
}

impl Objectives for FrontEntry {
    fn f(&self) -> f64 {
        self.f
    }
    fn n(&self) -> f64 {
        self.n
    }
}

/// Pareto dominance for minimisation of both objectives:
///
/// ```text
/// a ≺ b  ⇔  a.f ≤ b.f ∧ a.n ≤ b.n ∧ (a.f < b.f ∨ a.n < b.n)
/// ```
///
/// Any comparison with NaN is false, so NaN neither dominates nor is dominated.
pub fn dominates(a: (f64, f64), b: (f64, f64)) -> bool {
    a.0 <= b.0 && a.1 <= b.1 && (a.0 < b.0 || a.1 < b.1)
}

/// Map `-0.0` to `+0.0` (`-0.0 + 0.0 = +0.0` under round-to-nearest) so that the total order
/// used for sorting agrees with IEEE `==` on finite values.
fn canonical(x: f64) -> f64 {
    x + 0.0
}

/// Non-dominated sorting of `points` into at most `max_rank` fronts (see the module doc for
/// the definitions and the `O(n log n + r·n)` sort-and-sweep). `max_rank == 0` returns no
/// fronts, only the non-finite ids and the count of unranked rows.
pub fn non_dominated_sort(points: &[Point], max_rank: usize) -> ParetoFronts {
    let mut non_finite = Vec::new();
    let mut finite: Vec<(f64, f64, u64)> = Vec::with_capacity(points.len());
    for p in points {
        if p.f.is_finite() && p.n.is_finite() {
            finite.push((canonical(p.f), canonical(p.n), p.id));
        } else {
            non_finite.push(p.id);
        }
    }
    let n_finite = finite.len();

    // Sort by (f, n, id) ascending; total_cmp is a total order and, after `canonical`,
    // agrees with `<`/`==` on finite values. The key is the whole tuple, so an unstable sort gives
    // the same order as a stable one.
    finite.sort_unstable_by(|a, b| {
        a.0.total_cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then(a.2.cmp(&b.2))
    });

    // Runs of equal (f, n) become groups `(f, n, ids[start..end])`, in the sorted order; ids are
    // copied into a `FrontEntry` only when their group joins a front (most rows of a large window
    // never do).
    let ids: Vec<u64> = finite.iter().map(|x| x.2).collect();
    let mut remaining: Vec<(f64, f64, usize, usize)> = Vec::new();
    for (k, &(f, n, _)) in finite.iter().enumerate() {
        match remaining.last_mut() {
            Some(last) if last.0 == f && last.1 == n => last.3 = k + 1,
            _ => remaining.push((f, n, k, k + 1)),
        }
    }

    let mut fronts = Vec::new();
    let mut ranked = 0usize;
    while fronts.len() < max_rank && !remaining.is_empty() {
        // Sweep: group g is non-dominated iff g.n < min{n of all earlier groups}.
        let mut front = Vec::new();
        let mut rest = Vec::with_capacity(remaining.len());
        let mut min_n = f64::INFINITY;
        for g in remaining {
            if g.1 < min_n {
                min_n = g.1;
                ranked += g.3 - g.2;
                front.push(FrontEntry {
                    f: g.0,
                    n: g.1,
                    ids: ids[g.2..g.3].to_vec(),
                });
            } else {
                rest.push(g);
            }
        }
        fronts.push(front);
        remaining = rest;
    }

    ParetoFronts {
        fronts,
        non_finite,
        unranked: n_finite - ranked,
    }
}

/// Area dominated by `front` and bounded by `reference = (f_ref, n_ref)`:
///
/// ```text
/// HV = area( ⋃_i [f_i, f_ref] × [n_i, n_ref] )   over entries with f_i < f_ref and n_i < n_ref
/// ```
///
/// Entries not strictly better than the reference in both objectives, and entries with a
/// non-finite coordinate, contribute nothing. The input need not be a front or sorted (any
/// set of points gives the area of the union of their quadrants). Sorting the kept entries by
/// `f` ascending, each entry that lowers the running minimum `n_run` (initially `n_ref`) adds
/// the strip
///
/// ```text
/// ΔHV = (f_ref − f_i) · (n_run − n_i),   n_run ← n_i
/// ```
///
/// A NaN reference gives 0 (nothing is better than NaN); an infinite one gives +inf when
/// any entry is kept.
pub fn hypervolume(front: &[FrontEntry], reference: (f64, f64)) -> f64 {
    let (f_ref, n_ref) = reference;
    let mut kept: Vec<(f64, f64)> = front
        .iter()
        .filter(|e| e.f.is_finite() && e.n.is_finite() && e.f < f_ref && e.n < n_ref)
        .map(|e| (e.f, e.n))
        .collect();
    kept.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));

    let mut area = 0.0;
    let mut n_run = n_ref;
    for (f, n) in kept {
        if n < n_run {
            area += (f_ref - f) * (n_run - n);
            n_run = n;
        }
    }
    area
}

/// Why a table rule selected nothing for a window.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, thiserror::Error)]
pub enum Infeasible {
    /// The input had no point with finite `f` and `n`.
    #[error("no point with finite F and N")]
    NoFinitePoints,
    /// The limit of the rule is NaN, so no point can satisfy it.
    #[error("the limit is NaN")]
    NanLimit,
    /// No point has `N ≤ n_max`; `least_n` is the smallest `N` available.
    #[error("no point has N <= {n_max} (least N is {least_n})")]
    NoPointWithNAtMost {
        /// The limit asked for.
        n_max: f64,
        /// The smallest finite `N` in the input.
        least_n: f64,
    },
    /// No point has `F ≤ f_max`; `least_f` is the smallest `F` available.
    #[error("no point has F <= {f_max} (least F is {least_f})")]
    NoPointWithFAtMost {
        /// The limit asked for.
        f_max: f64,
        /// The smallest finite `F` in the input.
        least_f: f64,
    },
}

/// Lexicographic minimum of `key` over the finite items passing `keep`; ties keep the first.
fn lex_min<T: Objectives>(
    items: &[T],
    keep: impl Fn(&T) -> bool,
    key: impl Fn(&T) -> (f64, f64),
) -> Option<&T> {
    let mut best: Option<&T> = None;
    for it in items {
        if !(it.f().is_finite() && it.n().is_finite() && keep(it)) {
            continue;
        }
        let better = match best {
            None => true,
            Some(b) => {
                let (k, kb) = (key(it), key(b));
                k.0 < kb.0 || (k.0 == kb.0 && k.1 < kb.1)
            }
        };
        if better {
            best = Some(it);
        }
    }
    best
}

/// Rule "min F subject to N ≤ N_max":
///
/// ```text
/// argmin_lex { (F_i, N_i) : N_i ≤ n_max }
/// ```
///
/// (least `F`; among equal `F`, least `N`; among exact duplicates in raw points, the first).
/// Non-finite items are ignored. On a front sorted by `f` this is the first entry with
/// `n ≤ n_max`.
pub fn min_f_subject_to_n<T: Objectives>(items: &[T], n_max: f64) -> Result<&T, Infeasible> {
    if n_max.is_nan() {
        return Err(Infeasible::NanLimit);
    }
    let least_n = lex_min(items, |_| true, |p| (p.n(), p.f()))
        .ok_or(Infeasible::NoFinitePoints)?
        .n();
    lex_min(items, |p| p.n() <= n_max, |p| (p.f(), p.n()))
        .ok_or(Infeasible::NoPointWithNAtMost { n_max, least_n })
}

/// Rule "min N subject to F ≤ F_max":
///
/// ```text
/// argmin_lex { (N_i, F_i) : F_i ≤ f_max }
/// ```
///
/// (least `N`; among equal `N`, least `F`). Non-finite items are ignored.
pub fn min_n_subject_to_f<T: Objectives>(items: &[T], f_max: f64) -> Result<&T, Infeasible> {
    if f_max.is_nan() {
        return Err(Infeasible::NanLimit);
    }
    let least_f = lex_min(items, |_| true, |p| (p.f(), p.n()))
        .ok_or(Infeasible::NoFinitePoints)?
        .f();
    lex_min(items, |p| p.f() <= f_max, |p| (p.n(), p.f()))
        .ok_or(Infeasible::NoPointWithFAtMost { f_max, least_f })
}

/// The knee chosen by [`knee`], with its normalised distance to the chord.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Knee<'a, T> {
    /// The selected item.
    pub point: &'a T,
    /// Signed distance `d` (see [`knee`]) in normalised units; `0.0` for the degenerate
    /// cases (one distinct point, two points, or no point strictly below the chord).
    pub distance: f64,
}

/// The knee of a front: the point farthest from the chord joining the front's extremes, on
/// the side of the utopia point, after normalising both objectives to `[0, 1]` over the front.
///
/// With the extremes `A = argmin_lex (F, N)` (least F) and `B = argmin_lex (N, F)` (least N),
///
/// ```text
/// f' = (F − F_A) / (F_B − F_A),   n' = (N − N_B) / (N_A − N_B)
/// d  = (1 − f' − n') / √2
/// ```
///
/// so `A ↦ (0, 1)`, `B ↦ (1, 0)`, the chord is `f' + n' = 1` and `d > 0` towards `(0, 0)`.
/// The knee maximises `d`; exact ties go to the earlier item in the slice (on a sorted front,
/// the smaller `F`).
///
/// Degenerate cases, all with `distance == 0.0`:
/// * one distinct `(F, N)` (`A == B`): the knee is `A`;
/// * two distinct points, or no point strictly below the chord (a straight or concave
///   front): the knee is `A`, the least-F extreme.
///
/// On a front the normalisation equals min–max scaling of each objective. For raw points the
/// maximiser of `d` is never dominated (in exact arithmetic a dominating point has strictly
/// larger `d`). Items
/// with a non-finite coordinate are ignored; no finite item gives
/// [`Infeasible::NoFinitePoints`].
pub fn knee<T: Objectives>(items: &[T]) -> Result<Knee<'_, T>, Infeasible> {
    let a = lex_min(items, |_| true, |p| (p.f(), p.n())).ok_or(Infeasible::NoFinitePoints)?;
    let b = lex_min(items, |_| true, |p| (p.n(), p.f())).ok_or(Infeasible::NoFinitePoints)?;
    let (f_a, n_a, f_b, n_b) = (a.f(), a.n(), b.f(), b.n());
    // A has the least F and, among those, the least N; B the least N. If F_B == F_A then
    // N_A <= N_B, so A == B: one distinct non-dominated point.
    if !(f_b > f_a && n_a > n_b) {
        return Ok(Knee {
            point: a,
            distance: 0.0,
        });
    }
    let (df, dn) = (f_b - f_a, n_a - n_b);
    let mut best: Option<(&T, f64)> = None;
    for it in items {
        if !(it.f().is_finite() && it.n().is_finite()) {
            continue;
        }
        let fp = (it.f() - f_a) / df;
        let np = (it.n() - n_b) / dn;
        let d = (1.0 - fp - np) / std::f64::consts::SQRT_2;
        if best.is_none_or(|(_, bd)| d > bd) {
            best = Some((it, d));
        }
    }
    let (point, d) = best.ok_or(Infeasible::NoFinitePoints)?;
    // Only the utopia side counts: without a point strictly below the chord the knee is A.
    if d <= 0.0 {
        return Ok(Knee {
            point: a,
            distance: 0.0,
        });
    }
    Ok(Knee { point, distance: d })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pts(v: &[(f64, f64)]) -> Vec<Point> {
        v.iter()
            .enumerate()
            .map(|(i, &(f, n))| Point { id: i as u64, f, n })
            .collect()
    }

    /// O(n²) reference: ranks by repeated removal of non-dominated finite points, grouped
    /// into entries with sorted ids, each front sorted by f.
    fn brute_fronts(points: &[Point], max_rank: usize) -> (Vec<Vec<FrontEntry>>, Vec<u64>) {
        let non_finite: Vec<u64> = points
            .iter()
            .filter(|p| !(p.f.is_finite() && p.n.is_finite()))
            .map(|p| p.id)
            .collect();
        let mut rest: Vec<Point> = points
            .iter()
            .filter(|p| p.f.is_finite() && p.n.is_finite())
            .copied()
            .collect();
        let mut fronts = Vec::new();
        while !rest.is_empty() && fronts.len() < max_rank {
            let (nd, dom): (Vec<Point>, Vec<Point>) = rest
                .iter()
                .partition(|p| !rest.iter().any(|q| dominates((q.f, q.n), (p.f, p.n))));
            let mut entries: Vec<FrontEntry> = Vec::new();
            for p in &nd {
                match entries.iter_mut().find(|e| e.f == p.f && e.n == p.n) {
                    Some(e) => e.ids.push(p.id),
                    None => entries.push(FrontEntry {
                        f: p.f + 0.0,
                        n: p.n + 0.0,
                        ids: vec![p.id],
                    }),
                }
            }
            for e in &mut entries {
                e.ids.sort_unstable();
            }
            entries.sort_by(|a, b| a.f.total_cmp(&b.f));
            fronts.push(entries);
            rest = dom;
        }
        (fronts, non_finite)
    }

    /// Hypervolume by decomposing the bounding box into the grid of all distinct coordinates
    /// and summing the cells whose lower-left corner some kept point dominates weakly.
    fn brute_hv(entries: &[FrontEntry], r: (f64, f64)) -> f64 {
        let kept: Vec<(f64, f64)> = entries
            .iter()
            .filter(|e| e.f.is_finite() && e.n.is_finite() && e.f < r.0 && e.n < r.1)
            .map(|e| (e.f, e.n))
            .collect();
        let mut xs: Vec<f64> = kept.iter().map(|p| p.0).chain([r.0]).collect();
        let mut ys: Vec<f64> = kept.iter().map(|p| p.1).chain([r.1]).collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        ys.sort_by(f64::total_cmp);
        ys.dedup();
        let mut area = 0.0;
        for i in 0..xs.len().saturating_sub(1) {
            for j in 0..ys.len().saturating_sub(1) {
                if kept.iter().any(|p| p.0 <= xs[i] && p.1 <= ys[j]) {
                    area += (xs[i + 1] - xs[i]) * (ys[j + 1] - ys[j]);
                }
            }
        }
        area
    }

    fn check_against_brute(points: &[Point]) -> Result<(), TestCaseError> {
        for max_rank in [0, 1, 2, usize::MAX] {
            let got = non_dominated_sort(points, max_rank);
            let (want, want_nf) = brute_fronts(points, max_rank);
            prop_assert_eq!(&got.fronts, &want);
            prop_assert_eq!(&got.non_finite, &want_nf);
            let placed: usize = got.fronts.iter().flatten().map(|e| e.ids.len()).sum();
            prop_assert_eq!(placed + got.unranked + got.non_finite.len(), points.len());
            for front in &got.fronts {
                prop_assert!(!front.is_empty());
                for w in front.windows(2) {
                    prop_assert!(w[0].f < w[1].f && w[0].n > w[1].n);
                }
            }
        }
        Ok(())
    }

    /// Coordinates that force ties: small integers, repeated values, ±0, and non-finite.
    fn adversarial_coord() -> impl Strategy<Value = f64> {
        prop_oneof![
            8 => (0i32..5).prop_map(f64::from),
            1 => Just(-0.0),
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
            1 => Just(f64::NEG_INFINITY),
        ]
    }

    proptest! {
        #[test]
        fn sort_matches_brute_force_random(
            v in prop::collection::vec((-1e3f64..1e3, -1e3f64..1e3), 0..80)
        ) {
            check_against_brute(&pts(&v))?;
        }

        #[test]
        fn sort_matches_brute_force_adversarial(
            v in prop::collection::vec((adversarial_coord(), adversarial_coord()), 0..60)
        ) {
            check_against_brute(&pts(&v))?;
        }

        #[test]
        fn sort_matches_brute_force_ties_in_f(
            v in prop::collection::vec((0i32..3, -1e3f64..1e3), 0..60)
        ) {
            let v: Vec<(f64, f64)> = v.into_iter().map(|(f, n)| (f64::from(f), n)).collect();
            check_against_brute(&pts(&v))?;
        }

        #[test]
        fn sort_matches_brute_force_ties_in_n(
            v in prop::collection::vec((-1e3f64..1e3, 0i32..3), 0..60)
        ) {
            let v: Vec<(f64, f64)> = v.into_iter().map(|(f, n)| (f, f64::from(n))).collect();
            check_against_brute(&pts(&v))?;
        }

        #[test]
        fn sort_matches_brute_force_one_front(
            xs in prop::collection::vec(-1e3f64..1e3, 1..50), copies in 1usize..4
        ) {
            // Points on n = -f (a single front), each repeated `copies` times.
            let v: Vec<(f64, f64)> = xs
                .iter()
                .flat_map(|&x| std::iter::repeat_n((x, -x), copies))
                .collect();
            check_against_brute(&pts(&v))?;
            let got = non_dominated_sort(&pts(&v), usize::MAX);
            prop_assert_eq!(got.fronts.len(), 1);
        }

        #[test]
        fn hypervolume_matches_grid(
            v in prop::collection::vec((adversarial_coord(), adversarial_coord()), 0..40),
            rf in -1i32..6, rn in -1i32..6
        ) {
            let p = pts(&v);
            let r = (f64::from(rf), f64::from(rn));
            let fronts = non_dominated_sort(&p, 1);
            let front = fronts.fronts.first().cloned().unwrap_or_default();
            let hv = hypervolume(&front, r);
            prop_assert!((hv - brute_hv(&front, r)).abs() <= 1e-9 * (1.0 + hv));
            // The dominated area of all points equals that of rank 1.
            let all: Vec<FrontEntry> =
                p.iter().map(|q| FrontEntry { f: q.f, n: q.n, ids: vec![q.id] }).collect();
            prop_assert!((hypervolume(&all, r) - hv).abs() <= 1e-9 * (1.0 + hv));
        }

        #[test]
        fn hypervolume_matches_grid_random(
            v in prop::collection::vec((0f64..1.0, 0f64..1.0), 0..40)
        ) {
            let front = non_dominated_sort(&pts(&v), 1).fronts.pop().unwrap_or_default();
            let hv = hypervolume(&front, (1.0, 1.0));
            prop_assert!((hv - brute_hv(&front, (1.0, 1.0))).abs() <= 1e-12);
        }

        #[test]
        fn rules_match_brute_force(
            v in prop::collection::vec((adversarial_coord(), adversarial_coord()), 0..40),
            lim in -1i32..6
        ) {
            let p = pts(&v);
            let lim = f64::from(lim);
            let finite: Vec<&Point> =
                p.iter().filter(|q| q.f.is_finite() && q.n.is_finite()).collect();
            let front = non_dominated_sort(&p, 1).fronts.pop().unwrap_or_default();

            let want = finite
                .iter()
                .filter(|q| q.n <= lim)
                .map(|q| (q.f + 0.0, q.n + 0.0))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
            let got_p = min_f_subject_to_n(&p, lim).ok().map(|q| (q.f, q.n));
            let got_e = min_f_subject_to_n(&front, lim).ok().map(|q| (q.f, q.n));
            prop_assert_eq!(got_p.is_some(), want.is_some());
            prop_assert_eq!(got_e.is_some(), want.is_some());
            if let (Some(w), Some(a), Some(b)) = (want, got_p, got_e) {
                prop_assert!(w.0 == a.0 && w.1 == a.1 && a.0 == b.0 && a.1 == b.1);
            }

            let want = finite
                .iter()
                .filter(|q| q.f <= lim)
                .map(|q| (q.n + 0.0, q.f + 0.0))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
            let got_p = min_n_subject_to_f(&p, lim).ok().map(|q| (q.n, q.f));
            let got_e = min_n_subject_to_f(&front, lim).ok().map(|q| (q.n, q.f));
            prop_assert_eq!(got_p.is_some(), want.is_some());
            prop_assert_eq!(got_e.is_some(), want.is_some());
            if let (Some(w), Some(a), Some(b)) = (want, got_p, got_e) {
                prop_assert!(w.0 == a.0 && w.1 == a.1 && a.0 == b.0 && a.1 == b.1);
            }

            // The knee of raw points is a non-dominated point.
            if let Ok(k) = knee(&p) {
                prop_assert!(front.iter().any(|e| e.f == k.point.f && e.n == k.point.n));
            } else {
                prop_assert!(finite.is_empty());
            }
        }
    }

    #[test]
    fn dominance_definition() {
        assert!(dominates((1.0, 1.0), (2.0, 2.0)));
        assert!(dominates((1.0, 1.0), (1.0, 2.0)));
        assert!(dominates((1.0, 1.0), (2.0, 1.0)));
        assert!(!dominates((1.0, 1.0), (1.0, 1.0)));
        assert!(!dominates((1.0, 2.0), (2.0, 1.0)));
        assert!(!dominates((f64::NAN, 0.0), (1.0, 1.0)));
        assert!(!dominates((0.0, 0.0), (f64::NAN, 1.0)));
    }

    #[test]
    fn duplicates_share_one_entry_and_non_finite_are_separate() {
        let p = vec![
            Point {
                id: 7,
                f: 1.0,
                n: 3.0,
            },
            Point {
                id: 2,
                f: 1.0,
                n: 3.0,
            },
            Point {
                id: 5,
                f: 2.0,
                n: 1.0,
            },
            Point {
                id: 9,
                f: f64::NAN,
                n: 0.0,
            },
            Point {
                id: 4,
                f: 3.0,
                n: 3.0,
            },
            Point {
                id: 3,
                f: 0.0,
                n: f64::INFINITY,
            },
            Point {
                id: 1,
                f: -0.0,
                n: 3.0,
            },
            Point {
                id: 8,
                f: 0.0,
                n: 3.0,
            },
        ];
        let got = non_dominated_sort(&p, 2);
        assert_eq!(got.non_finite, vec![9, 3]);
        assert_eq!(
            got.fronts[0],
            vec![
                FrontEntry {
                    f: 0.0,
                    n: 3.0,
                    ids: vec![1, 8]
                },
                FrontEntry {
                    f: 2.0,
                    n: 1.0,
                    ids: vec![5]
                },
            ]
        );
        assert!(got.fronts[0][0].f.is_sign_positive());
        assert_eq!(
            got.fronts[1],
            vec![FrontEntry {
                f: 1.0,
                n: 3.0,
                ids: vec![2, 7]
            }]
        );
        assert_eq!(got.unranked, 1);
        assert_eq!(non_dominated_sort(&p, usize::MAX).fronts.len(), 3);
    }

    #[test]
    fn single_and_empty_inputs() {
        let got = non_dominated_sort(
            &[Point {
                id: 3,
                f: 1.0,
                n: 2.0,
            }],
            5,
        );
        assert_eq!(
            got.fronts,
            vec![vec![FrontEntry {
                f: 1.0,
                n: 2.0,
                ids: vec![3]
            }]]
        );
        let got = non_dominated_sort(&[], 5);
        assert!(got.fronts.is_empty() && got.non_finite.is_empty() && got.unranked == 0);
        let got = non_dominated_sort(
            &[Point {
                id: 3,
                f: 1.0,
                n: 2.0,
            }],
            0,
        );
        assert!(got.fronts.is_empty());
        assert_eq!(got.unranked, 1);
    }

    #[test]
    fn hypervolume_known_values() {
        let front = non_dominated_sort(&pts(&[(1.0, 3.0), (2.0, 2.0), (3.0, 1.0)]), 1)
            .fronts
            .remove(0);
        // Staircase against (4, 4): 3·1 + 2·1 + 1·1 = 6.
        assert_eq!(hypervolume(&front, (4.0, 4.0)), 6.0);
        // Reference on a point's coordinate: (3, 1) is not strictly better in f.
        assert_eq!(hypervolume(&front, (3.0, 4.0)), 2.0 * 1.0 + 1.0 * 1.0);
        assert_eq!(hypervolume(&front, (0.5, 4.0)), 0.0);
        assert_eq!(hypervolume(&front, (f64::NAN, 4.0)), 0.0);
        assert_eq!(hypervolume(&front, (f64::INFINITY, 4.0)), f64::INFINITY);
        assert_eq!(hypervolume(&[], (1.0, 1.0)), 0.0);
    }

    #[test]
    fn table_rules_pick_and_report_infeasible() {
        // A thesis-like window: slip rises, F rises, N falls.
        let p = pts(&[
            (1.00, 0.10),
            (1.01, 0.06),
            (1.02, 0.039),
            (1.05, 0.03),
            (1.02, 0.05),
        ]);
        assert_eq!(min_f_subject_to_n(&p, 0.04).map(|q| q.id), Ok(2));
        assert_eq!(min_f_subject_to_n(&p, 0.10).map(|q| q.id), Ok(0));
        assert_eq!(
            min_f_subject_to_n(&p, 0.02),
            Err(Infeasible::NoPointWithNAtMost {
                n_max: 0.02,
                least_n: 0.03
            })
        );
        assert_eq!(min_n_subject_to_f(&p, 1.02).map(|q| q.id), Ok(2));
        assert_eq!(min_n_subject_to_f(&p, 1.0).map(|q| q.id), Ok(0));
        assert_eq!(
            min_n_subject_to_f(&p, 0.9),
            Err(Infeasible::NoPointWithFAtMost {
                f_max: 0.9,
                least_f: 1.0
            })
        );
        assert_eq!(min_n_subject_to_f(&p, f64::NAN), Err(Infeasible::NanLimit));
        assert_eq!(min_f_subject_to_n(&p, f64::NAN), Err(Infeasible::NanLimit));
        let empty: [Point; 0] = [];
        assert_eq!(
            min_f_subject_to_n(&empty, 1.0),
            Err(Infeasible::NoFinitePoints)
        );
        let nan_only = pts(&[(f64::NAN, 0.0)]);
        assert_eq!(
            min_n_subject_to_f(&nan_only, 1.0),
            Err(Infeasible::NoFinitePoints)
        );
        assert!(knee(&nan_only).is_err());
        // Same answers on the front.
        let front = non_dominated_sort(&p, 1).fronts.remove(0);
        assert_eq!(
            min_f_subject_to_n(&front, 0.04).map(|e| e.ids.clone()),
            Ok(vec![2])
        );
        // Duplicates: the rule returns the entry, which carries every id.
        let d = pts(&[(1.0, 1.0), (1.0, 1.0)]);
        let front = non_dominated_sort(&d, 1).fronts.remove(0);
        assert_eq!(
            min_f_subject_to_n(&front, 1.0).map(|e| e.ids.clone()),
            Ok(vec![0, 1])
        );
    }

    #[test]
    fn knee_cases() {
        // Convex front: (0,1), (0.2,0.2), (1,0) → knee (0.2, 0.2), d = 0.6/√2.
        let p = pts(&[(0.0, 1.0), (0.2, 0.2), (1.0, 0.0), (0.5, 0.5)]);
        let k = knee(&p).unwrap();
        assert_eq!(k.point.id, 1);
        assert!((k.distance - 0.6 / std::f64::consts::SQRT_2).abs() < 1e-15);
        // Scale invariance: normalisation removes units.
        let q = pts(&[(0.0, 100.0), (2.0, 20.0), (10.0, 0.0)]);
        assert_eq!(knee(&q).unwrap().point.id, 1);
        // One point (and its duplicates): itself.
        let one = pts(&[(3.0, 4.0), (3.0, 4.0)]);
        let k = knee(&one).unwrap();
        assert_eq!((k.point.id, k.distance), (0, 0.0));
        // Two points: the least-F extreme.
        let two = non_dominated_sort(&pts(&[(5.0, 1.0), (1.0, 5.0)]), 1)
            .fronts
            .remove(0);
        let k = knee(&two).unwrap();
        assert_eq!((k.point.ids.clone(), k.distance), (vec![1], 0.0));
        // Straight or concave fronts: the least-F extreme.
        let line = pts(&[(0.0, 2.0), (1.0, 1.0), (2.0, 0.0)]);
        assert_eq!(knee(&line).unwrap().point.id, 0);
        let concave = pts(&[(0.0, 1.0), (0.8, 0.8), (1.0, 0.0)]);
        assert_eq!(knee(&concave).unwrap().point.id, 0);
        // Exact tie between two interior points: the earlier (smaller F on a front).
        let tie = pts(&[(0.0, 1.0), (0.25, 0.5), (0.5, 0.25), (1.0, 0.0)]);
        assert_eq!(knee(&tie).unwrap().point.id, 1);
    }
}
