"""The process's BLAS thread pools (threadpoolctl), shared by the solvers that pin them.

Both numpy and scipy ship their own OpenBLAS; threadpoolctl finds both.  The
controller costs ~11 ms to build (it scans the loaded libraries), so it is
built once, on first use.
"""

from functools import lru_cache


@lru_cache(maxsize=1)
def threadpools():
    """The process's threadpoolctl ThreadpoolController (built on first use)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def limit_blas(n):
    """Context manager: every BLAS pool limited to ``n`` threads inside it."""
    return threadpools().limit(limits=n, user_api="blas")
