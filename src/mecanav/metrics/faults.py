"""What a recorded run says about its faults: the faults given, and what the controller saw."""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.sim.recording import Recording


def fault_summary(rec: Recording) -> dict[str, Any]:
    """summary.json entries about faults of one world's recording (empty when it had none).

    Keys: ``faults`` (the ``[[faults]]`` tables), ``wheel_faults_detected`` (per wheel the
    controller corrected: its number, the first time [s] and the last believed
    effectiveness), ``wheels_failed`` (wheels believed dead at the end) and
    ``actuation_rank`` (3 while the wheels left span the plane's three degrees of freedom:
    any three Mecanum wheels do, two do not).
    """
    specs = rec.meta.get("faults", [()])
    specs = specs[0] if specs else ()
    health = rec.channels.get("wheel_health")
    detected: list[dict[str, Any]] = []
    failed: list[int] = []
    if health is not None and health.shape[0]:
        h = health[:, 0]
        below = h < 1.0
        for i in np.flatnonzero(below.any(axis=0)):
            first = int(np.argmax(below[:, i]))
            detected.append(
                {
                    "wheel": int(i) + 1,
                    "t_s": float(rec.t[first]),
                    "effectiveness": float(h[-1, i]),
                }
            )
        failed = [int(i) + 1 for i in np.flatnonzero(h[-1] <= 0.0)]
    if not specs and not detected:
        return {}
    return {
        "faults": [f.as_dict() for f in specs],
        "wheel_faults_detected": detected,
        "wheels_failed": failed,
        "actuation_rank": min(3, 4 - len(failed)),
    }
