"""How many CPU threads a training run's kernels use."""

from __future__ import annotations

import numba
import torch


def use_cpu_threads(n: int) -> None:
    """Run torch and numba's parallel kernels (episode draws) on ``n`` threads.

    Both use the OpenMP runtime, and a numba parallel launch sets OpenMP's thread count to
    numba's own (every core by default). That silently undid ``torch.set_num_threads(1)`` at the
    first episode draw: two one-thread trainings on the 2-core VM then ran 7x slower, their
    OpenMP threads spinning against each other."""
    torch.set_num_threads(n)
    # numba.config sets its options through globals(), which its typed package does not show
    numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
