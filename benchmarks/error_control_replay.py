"""Offline replay of the error-control search over tabulated meshes (tuning aid for ``rotortfe.adaptive``).

The search of :mod:`rotortfe.adaptive` sees a trial only through its estimate
(and, for periodic, the fitted decay sigma), and accepts a trial on the
estimate alone.  Tabulating, per problem, the estimate and the true error of
every mesh the search can ask for therefore lets a changed search -- other
parameters, another candidate rule -- be replayed in milliseconds instead of
re-solving.  The replay calls the module's own ``_search`` with a fake solve,
so it runs the code that ships, not a copy of it.

    python benchmarks/error_control_replay.py                 # replay the shipped parameters, all sets
    python benchmarks/error_control_replay.py --sets new -v   # one set, every case printed

The tables are cached in ``.benchmarks/error_control_tables.pkl`` (gitignored), keyed
on a hash of the package's sources (a change to the solvers rebuilds them);
``--rebuild`` discards them.  The replay's summary must equal that of
``benchmarks/error_control.py`` for the shipped parameters (a check, printed).

It also prints how many of the cases above 2x an *oracle* search would keep above 2x: the
same pilot, then the cheapest mesh whose estimate meets tol (:func:`oracle_cost`).  At
b8e7bb8 that was 1 of 70: the estimator accepts a mesh within the budget in all but one case,
and the misses are the prediction's from the pilot.
"""

import argparse
import pickle
import sys
import time
from pathlib import Path

import numpy as np

import rotortfe as rt
from rotortfe import adaptive
from rotortfe.estimate import exponent_errors, exponent_roundoff, resonance_amplification, transition_correction
from rotortfe.floquet import FloquetResult, floquet_decomposition
from rotortfe.periodic import RCOND_MIN, periodic_linear
from rotortfe.reference import exponent_error, periodic_error, transition_matrix_ivp

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import error_control  # noqa: E402  (the problem sets and the cost grid)

CACHE = HERE.parent / ".benchmarks" / "error_control_tables.pkl"


class Table:
    """Lazily filled estimate and true error of every (kind, NT, NS) of one problem."""

    def __init__(self, label, system):
        self.label, self.system, self.nd = label, system, system.nd
        self.entries = {}  # (kind, nt, ns) -> dict(est=..., sigma=..., floor=..., true=...)
        self.cycles = adaptive._cycles(system)
        self._ref = None

    def references(self):
        if self._ref is None:
            Phi = transition_matrix_ivp(self.system)
            self._ref = (error_control.periodic_reference(self.system), np.log(np.linalg.eigvals(Phi).astype(complex)) / self.system.period)
        return self._ref

    def entry(self, kind, nt, ns):
        key = (kind, nt, ns)
        if key not in self.entries:
            ref, eta = self.references()
            try:
                if kind == "periodic":
                    r = periodic_linear(self.system, nt, ns, None, "auto", RCOND_MIN)
                    est, sigma = adaptive.periodic_estimate(self.system, r)
                    self.entries[key] = {"est": est, "sigma": sigma, "true": periodic_error(r, ref), "rcond": r.rcond}
                else:
                    tc = transition_correction(self.system, nt, ns, None)
                    lam, ex, vec = floquet_decomposition(tc.transition_matrix, self.system.period)
                    r = FloquetResult(tc.transition_matrix, lam, ex, vec, self.system.period, nt, ns, tc.nq)
                    self.entries[key] = {"disc": float(np.max(exponent_errors(r, tc, roundoff=False))),
                                         "floor": float(np.max(exponent_roundoff(r))),
                                         "true": exponent_error(r.exponents, eta)}
            except rt.errors.RotorTFEError:
                self.entries[key] = None
        return self.entries[key]

    def amplification(self, nt, ns):
        """resonance_amplification of the mesh (tabulated: asked only near resonance)."""
        key = ("amplification", nt, ns)
        if key not in self.entries:
            self.entries[key] = resonance_amplification(self.system, nt, ns)
        return self.entries[key]

    def true(self, kind, nt, ns):
        e = self.entry(kind, nt, ns)
        return np.inf if e is None else e["true"]


def _fingerprint():
    """A hash of the package's sources: a cache made by other code is not reused."""
    import hashlib

    digest = hashlib.sha256()
    for path in sorted(Path(rt.__file__).parent.rglob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()


def load_tables(rebuild=False, sets=error_control.SETS):
    """{(set, label): Table} of every problem of ``sets``, filled from the cache where it has them.

    The cache is used only if it was made by the same package sources (:func:`_fingerprint`).
    """
    stored = {} if rebuild else _stored()
    tables = {}
    for name in sets:
        for label, system in error_control.problem_set(name):
            tables[(name, label)] = table = Table(label, system)
            table.entries.update(stored.get((name, label), {}))
    return tables


def _stored():
    """The cached tables made by the same package sources ({} if none)."""
    if CACHE.exists():
        cached = pickle.loads(CACHE.read_bytes())
        if cached.get("fingerprint") == _fingerprint():
            return cached["tables"]
    return {}


def save_tables(tables):
    """Cache ``tables``, keeping the cached tables of the sets not loaded (same sources only)."""
    CACHE.parent.mkdir(exist_ok=True)
    merged = {**_stored(), **{key: t.entries for key, t in tables.items()}}
    CACHE.write_bytes(pickle.dumps({"fingerprint": _fingerprint(), "tables": merged}))


class _Trial:
    def __init__(self, nt, ns):
        self.nt, self.ns = nt, ns


def replay_one(table, kind, tol, periodic_search=None, floquet_search=None):
    """(cost, true error of the accepted mesh, trials) of one search, on the table; cost inf on failure."""
    params = dict(periodic_search or adaptive.PERIODIC_SEARCH) if kind == "periodic" else dict(
        floquet_search or adaptive.FLOQUET_SEARCH)
    system = table.system

    if kind == "periodic":
        estimated = []

        def estimate(r):
            e = table.entry(kind, r.nt, r.ns)
            if e is None:
                raise rt.errors.ConvergenceError("unsolvable mesh", residual=np.inf)
            est = adaptive._near_resonance(e["est"], tol, e["rcond"], lambda: table.amplification(r.nt, r.ns),
                                           pilot=not estimated)
            estimated.append(est)
            if est == 0.0:
                return 0.0, None, 0.0
            return est, (np.log(est), e["sigma"], r.nt, r.ns, 1.0), np.log(tol)
    else:
        a, b, lo, hi = params["decay_prior"]
        prior = float(np.clip(a - b * table.cycles, lo, hi))

        def estimate(r):
            e = table.entry(kind, r.nt, r.ns)
            if e is None:
                raise rt.errors.ConvergenceError("unsolvable mesh", residual=np.inf)
            factor = adaptive._S_FLOQUET_NT1 if r.nt == 1 else adaptive._S_FLOQUET
            disc, floor = factor * e["disc"], factor * e["floor"]
            if disc <= tol < floor:
                raise rt.errors.ConvergenceError("roundoff", residual=floor)
            est = max(disc, floor)
            if est == 0.0:
                return est, None, 0.0
            return est, (np.log(est) if np.isfinite(est) else 0.0, -prior, r.nt, r.ns, 1.0), np.log(tol)

    try:
        r, est, cost, trials = adaptive._search(_Trial, estimate, tol, 4096, system, kind, params,
                                                cycles=lambda: table.cycles)
    except rt.errors.RotorTFEError:
        return np.inf, np.inf, ()
    return cost, table.true(kind, r.nt, r.ns), tuple(t[:2] for t in trials)


def accepted_estimate(table, kind, nt, ns):
    """The estimate that the search compares with tol on (NT, NS) (inf for an unsolvable mesh)."""
    e = table.entry(kind, nt, ns)
    if e is None:
        return np.inf
    if kind == "periodic":
        return e["est"]
    factor = adaptive._S_FLOQUET_NT1 if nt == 1 else adaptive._S_FLOQUET
    return factor * max(e["disc"], e["floor"])


def oracle_cost(table, kind, tol, pilot):
    """Cost of a search that knows every mesh's estimate: the pilot, then the cheapest mesh whose
    estimate meets tol (NS >= the search's least).  A lower bound of what a better prediction from
    the same pilot and estimator could reach; it leaves out the resolution guard, the resonance
    term and the data check of the shipped search.  None if no mesh of the grid qualifies."""
    pnt, pns = pilot
    pilot_cost = pnt * pns * table.nd
    if accepted_estimate(table, kind, pnt, pns) <= tol:
        return pilot_cost
    for nt, ns in error_control.GRID:
        if ns >= adaptive._NS_MIN and nt * ns * table.nd > pilot_cost and accepted_estimate(table, kind, nt, ns) <= tol:
            return pilot_cost + nt * ns * table.nd
    return None


def cheapest(table, kind, tol):
    for nt, ns in error_control.GRID:
        if table.true(kind, nt, ns) <= tol:
            return nt * ns * table.nd
    return None


def replay(tables, sets=error_control.SETS, tols=error_control.TOLS, periodic_search=None, floquet_search=None,
           kinds=("periodic", "floquet")):
    cases = []
    for (name, label), table in tables.items():
        if name not in sets:
            continue
        for tol in tols:
            for kind in kinds:
                cost, true, trials = replay_one(table, kind, tol, periodic_search, floquet_search)
                best = cheapest(table, kind, tol)
                oracle = oracle_cost(table, kind, tol, trials[0]) if trials and best else None
                cases.append({"set": name, "problem": label, "kind": kind, "tol": tol, "true_error": true,
                              "cost": cost, "cheapest": best, "ratio": cost / best if best else np.inf,
                              "oracle_ratio": oracle / best if oracle else np.inf, "trials": trials,
                              "refused": not trials})
    return cases


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sets", default=",".join(error_control.SETS),
                    help=f"comma-separated, from {', '.join(error_control.SETS + error_control.OTHER_SETS)}")
    ap.add_argument("--rebuild", action="store_true", help="discard the cached tables")
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    tables = load_tables(args.rebuild, args.sets.split(","))
    cases = replay(tables, sets=args.sets.split(","))
    save_tables(tables)
    for c in cases:
        if args.verbose or c["ratio"] > 2 or c["true_error"] > c["tol"]:
            print(f"  {c['problem']:<26} {c['kind']:<8} tol {c['tol']:.0e}  true {c['true_error']:.1e}  "
                  f"cost/cheapest {c['ratio']:.2f}  trials {list(c['trials'])}")
    print(error_control.summary(cases))
    over = [c for c in cases if c["ratio"] > 2]
    print(f"of the {len(over)} cases above 2x, {sum(c['oracle_ratio'] > 2 for c in over)} stay above 2x with the "
          "oracle search (pilot + the cheapest mesh whose estimate meets tol): the rest are the prediction's, "
          "not the estimator's")
    print(f"[{time.perf_counter() - t0:.1f} s]", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
