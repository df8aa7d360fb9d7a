"""Reproduce: Kalman track diverges when a crossing obstacle comes close to the robot.

Runs crossings of a straight path (robot avoids with the 'priority_predictive' method) and
prints, for each case, the largest distance between the true obstacle centre and the nearest
track centre while the obstacle is within 1.5 m of the robot (centre to centre).
"""
import sys
import numpy as np
import dataclasses
from mecanav.scenario.families import Crossing, crossing_scenario, straight_base
from mecanav.reproduce import with_method
from mecanav.perception import PerceptionConfig
from mecanav.scenario.build import build_batch
from mecanav.sim.simulator import run

method = sys.argv[1] if len(sys.argv) > 1 else "kalman"
cases = [Crossing(v, side, 4.0, lead, 1) for v in (0.1, 0.15, 0.2, 0.25) for side in (1, -1) for lead in (-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0)]
base = dataclasses.replace(with_method(straight_base(), "priority_predictive"), perception=PerceptionConfig(method=method))
scs = [crossing_scenario(base, c) for c in cases]
rec = run(build_batch(scs), scs[0].simulation)
errs = []
for i, c in enumerate(cases):
    w = rec.world(i)
    obs = w.channels["obstacles"][:, 0, 0]; xy = w.channels["state"][:, 0, :2]
    ids = w.channels["track_id"][:, 0]; tp = w.channels["track_pos"][:, 0]
    near = np.linalg.norm(obs - xy, axis=1) < 1.5
    d = np.linalg.norm(tp - obs[:, None, :], axis=2); d = np.where(ids >= 0, d, np.inf).min(axis=1)
    e = float(np.nanmax(np.where(near, np.minimum(d, 5.0), np.nan))) if near.any() else float("nan")
    hit = bool((np.linalg.norm(obs - xy, axis=1) < 0.4).any())
    errs.append(e)
    print(f"v={c.speed_m_s:.2f} side={c.side:+d} lead={c.lead_s:+.1f}  worst track error near robot {e:5.2f} m  contact={hit}")
print("median worst error", np.median(errs), "contacts", sum(1 for i in range(len(cases)) if (np.linalg.norm(rec.world(i).channels['obstacles'][:,0,0]-rec.world(i).channels['state'][:,0,:2],axis=1)<0.4).any()))
