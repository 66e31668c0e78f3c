"""One scale case in a fresh process: time and the increase of peak RSS.

Usage: python benchmarks/scale_case.py METHOD ND NS NT [PERMC]   (METHOD: structured | splu)
Prints one JSON line: {"method", "nd", "ns", "nt", "unknowns", "seconds", "rss_increase_mb", "q0"}.
The RSS baseline is taken after the imports and after building the system, so
the increase is the memory of the solve itself.
"""

import json
import resource
import sys
import time

import numpy as np

import rotortfe as rt
from rotortfe.models.synthetic import blade_chain

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from baselines import splu_periodic


def main(method, nd, ns, nt, permc="COLAMD"):
    system = blade_chain(nd)
    rt.periodic(system, 2, ns)  # warm caches and lazy imports outside the measurement
    extra = {}
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    if method == "structured":
        r = rt.periodic(system, nt, ns, method="structured")
        q0 = r.q0
    elif method == "splu":
        try:
            x, t_assemble, t_lu = splu_periodic(system, nt, ns, permc)
        except MemoryError as exc:  # SuperLU: "Not enough memory to perform factorization"
            after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            print(json.dumps({"method": method, "nd": nd, "ns": ns, "nt": nt, "unknowns": nd * ns * nt,
                              "failed": f"MemoryError: {exc} (SuperLU)", "failed_after_seconds":
                              time.perf_counter() - t0, "rss_increase_mb": (after - before) / 1024.0,
                              "permc_spec": permc}))
            return
        extra.update(assemble_seconds=t_assemble, factor_solve_seconds=t_lu, permc_spec=permc)
        q0 = x.reshape(nt, ns, nd)[-1, ns - 2]  # end displacement of the last element = q(T) = q(0)
    else:
        raise SystemExit(f"unknown method {method}")
    seconds = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"method": method, "nd": nd, "ns": ns, "nt": nt, "unknowns": nd * ns * nt,
                      "seconds": seconds, "rss_increase_mb": (after - before) / 1024.0,
                      "q0": np.asarray(q0, dtype=float).tolist(), **extra}))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), *sys.argv[5:6])
