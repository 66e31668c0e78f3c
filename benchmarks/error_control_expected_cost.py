"""A search rule tried for rotortfe.adaptive and not adopted: the candidate of least expected cost.

The shipped search takes the cheapest candidate predicted to meet tol * safety.  This one takes
the candidate of least cost x (1 + RETRY P(miss)), P(miss) from a normal spread of the
prediction error in log units (SPREAD: after the pilot, as measured on the tuning sets; LATER:
after later trials).  Both run in the offline replay (``error_control_replay.py``) on a set of
35 problems made for this comparison and looked at once (seeds 9701-9730 and five models),
8 tolerances each; the table of ``rotortfe.adaptive``'s docstring ("Measured cost") quotes it.

    python benchmarks/error_control_expected_cost.py      # about a minute (the tables are built first)
"""

import math
import sys
import warnings
from pathlib import Path

import numpy as np

import rotortfe as rt
from rotortfe import adaptive
from rotortfe.models.synthetic import random_system

sys.path.insert(0, str(Path(__file__).resolve().parent))
import error_control_replay as replay  # noqa: E402

SPREAD = {"periodic": 1.4, "floquet": 2.1}  # after the pilot (log units)
LATER = 0.7  # after later trials
RETRY = 1.15  # a missed trial costs about this times its own cost again
P_MIN = 0.3  # candidates less likely than this to meet tol are not taken


def problems():
    flap, chain = rt.models.flapping, rt.models.blade_chain
    return ([(f"random {s}", random_system(s)) for s in range(9701, 9731)]
            + [(f"Eq. 49 mu={m} gamma={g}", flap(mu=m, gamma=g)) for m, g in ((0.12, 5.0), (0.3, 7.5), (0.45, 3.5))]
            + [("chain nd=3 mu=0.2 c=0.4", chain(nd=3, mu=0.2, coupling=0.4)), ("chain nd=5 mu=0.3", chain(nd=5, mu=0.3))])


def expected_cost_rule(kind):
    """(decay, next_discretization) replacing adaptive's, for ``kind``: the rule of the module docstring."""
    stage = {}
    shipped_decay = adaptive._decay

    def decay(model, previous, params):
        fit, safety = shipped_decay(model, previous, params)
        stage.update(pilot=not previous, safety=safety)
        return fit, safety

    def next_discretization(log_target, model, nt_max, tried, last_cost, h_power, nt_step=1, min_nt=None):
        s = SPREAD[kind] if stage["pilot"] else LATER
        log_tol = log_target - math.log(stage["safety"])  # (the search aims at tol * safety)
        best = None
        for ns in range(adaptive._NS_MIN, adaptive.NS_RANGE[1] + 1):
            least = min_nt(ns) if min_nt is not None else 1
            if least is None or least > nt_max:
                continue
            k0 = max(-(-least // nt_step), (last_cost // ns) // nt_step + 1, 1)
            for k in range(k0, k0 + 200):
                nt = k * nt_step
                if nt > nt_max:
                    break
                if (nt, ns) in tried:
                    continue
                p = 0.5 * math.erfc(-(log_tol - adaptive._predict(model, nt, ns, h_power)) / s / math.sqrt(2))
                if p < P_MIN:
                    continue
                key = (nt * ns * (1 + RETRY * (1 - p)), -ns)
                if best is None or key < best[0]:
                    best = (key, (nt, ns))
                if p > 0.9999:
                    break
        return None if best is None else best[1]

    return decay, next_discretization


def main():
    warnings.simplefilter("ignore", rt.errors.AccuracyWarning)
    tables = {("test-once", label): replay.Table(label, system) for label, system in problems()}
    for kind in ("periodic", "floquet"):
        for rule in ("shipped", "expected cost"):
            saved = adaptive._decay, adaptive._next_discretization
            if rule != "shipped":
                adaptive._decay, adaptive._next_discretization = expected_cost_rule(kind)
            try:
                cases = replay.replay(tables, sets=("test-once",), kinds=(kind,))
            finally:
                adaptive._decay, adaptive._next_discretization = saved
            ratios = np.array([c["ratio"] for c in cases])
            bad = sum(c["true_error"] > c["tol"] for c in cases)
            print(f"{kind:<8} {rule:<13} {len(cases)} cases  median {np.median(ratios):.2f}  worst {ratios.max():.2f}  "
                  f"> 2x: {int(np.sum(ratios > 2))}  true > tol: {bad}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
