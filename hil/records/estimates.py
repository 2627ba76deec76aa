"""The paper's Fig. 9 for a recording.

What the nominal model estimated beside what was measured (``hil diagnose REC --fig9 OUT.png``).

Model 1 estimates the motor current from the measured position and load, and the housing
temperature from that estimated current; Model 2 the position from the measured current,
and the temperature from it. On a healthy run the two curves lie on each other within the
residuals' nominal spread; after a fault the one the fault acts on leaves its estimate,
which is what the diagnoser's Z-tests see.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hil.online.diagnoser import nominal_model, stand_wiring
from hil.records.offline import NEEDS, recording_context
from reasoning.diagnosis.fit import frames_of
from reasoning.diagnosis.residuals import ResidualGenerator


def estimates_of(path: Path, which: int = 1, nominal: str | None = None) -> dict:
    """The recording's estimated and measured series.

    See :meth:`~reasoning.diagnosis.residuals.ResidualGenerator.estimates`; judged against the
    nominal model of the recorded stand's environment unless ``nominal`` names one.
    """
    blocks, stand, actuator, _ = recording_context(path, NEEDS["diagnose"])
    environment = stand.links.environment
    frames, _ = frames_of(blocks, stand_wiring(stand, actuator))
    est = ResidualGenerator(nominal_model(nominal, environment), which).estimates(frames)
    return {"actuator": actuator, **est}


def write_fig9(path: Path, out: Path, which: int = 1, nominal: str | None = None) -> dict:
    """Fig. 9 of ``path`` to ``out`` (PNG); returns the RMS of each residual plotted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    est = estimates_of(path, which, nominal)
    first = ("current", "motor current, A") if which == 1 else ("position", "position, mm")
    scale = 1.0 if which == 1 else 1e3
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    rms = {}
    for ax, (name, label, k) in zip(axes, ((first[0], first[1], scale),
                                           ("temperature", "housing temperature, °C", 1.0)),
                                    strict=True):
        seen, hat = est[name], est[f"{name}_hat"]
        ax.plot(est["t"], seen * k, lw=0.6, color="#1565c0", label="observed")
        ax.plot(est["t"], hat * k, lw=0.9, color="black", ls="--", label="estimated")
        ax.set_ylabel(label)
        ax.legend(loc="upper right", fontsize=8)
        good = np.isfinite(seen) & np.isfinite(hat)
        rms[name] = float(np.sqrt(np.mean((seen[good] - hat[good]) ** 2))) if good.any() \
            else float("nan")
    axes[-1].set_xlabel("stand time, s")
    fig.suptitle(f"{path.name}: Model {which}, estimated vs observed ({est['actuator']} "
                 "actuator)", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return rms


__all__ = ["estimates_of", "write_fig9"]
