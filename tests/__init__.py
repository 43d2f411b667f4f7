"""Tests of nipstwin.

The tests run numpy without its AVX-512 kernels (`NPY_DISABLE_CPU_FEATURES`, set here, before
any test imports numpy, and inherited by every process a test starts), so that a run's bits are
the same on every x86-64 machine. numpy picks its SIMD kernels for sin, cos and exp by the CPU it
finds; on a CPU with AVX-512 they round differently in the last bit from the AVX2 ones, and the
closed loop carries that on: measured on an AMD EPYC with AVX-512 against the golden summaries
(tests/golden, made on a CPU without it), the settling time of creep-robust's buckle moved by
1e-8 relative, and paper-sensed (an observer on noisy sensors) differed in 37 fields, by up to
1e-3 relative. With AVX-512 off the twelve summaries are equal again to the bit. What numpy
dispatches is asked of numpy in a child process (its names change between numpy versions),
once a test session; a variable set already is left as it is.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys


def _without_avx512() -> None:
    if "NPY_DISABLE_CPU_FEATURES" in os.environ or platform.machine() not in ("x86_64", "AMD64"):
        return
    code = "import numpy._core._multiarray_umath as m; print(' '.join(m.__cpu_dispatch__))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False)  # fmt: skip
    wide = [f for f in done.stdout.split() if "AVX512" in f or f == "X86_V4"]
    # Set even when empty: the child processes of a session then skip the question.
    os.environ["NPY_DISABLE_CPU_FEATURES"] = " ".join(wide)


if "numpy" not in sys.modules:
    _without_avx512()
