"""Two controllers on the twin from Python, and their buckles in one figure (docs/controllers.md,
"From Python").

    .venv/bin/python docs/examples/two_controllers.py [OUT.png]

Runs the paper scenario on the twin with the paper's controller and with creep-robust (each
about 3 s), prints their verdicts and plots delta against time for both.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import twin


def main(figure: Path) -> None:
    runs = {kind: twin.run("paper", plant="mujoco", overrides={"controller.kind": kind})
            for kind in ("paper", "creep-robust")}  # fmt: skip
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    for kind, done in runs.items():
        failed = [v.name for v in done.summary.requirements if not v.passed]
        print(
            f"{kind}: x {done.summary.final_error.x_m * 1e6:+.2f} um, "
            f"{'meets every requirement' if done.passed else 'fails ' + ', '.join(failed)}"
        )
        tr = done.trajectory
        ax.plot(tr.time_s, tr.p[:, 3] * 1e6, label=kind)
    ax.axhline(5.0, color="k", ls=":", lw=0.8, label="reference")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("delta [um]")
    ax.set_title("The paper scenario on the twin: the buckle under two controllers")
    ax.legend()
    fig.tight_layout()
    fig.savefig(figure, dpi=110)
    print(f"wrote {figure}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("two_controllers.png"))
