"""Steps 2 and 3 of realizing a hypothesis (:mod:`fgs.realize.core`): opening the fingers that
penetrate the object at the aligned posture, and closing every finger with the Barrett coupling
until its pad touches. The hand is posed in a duck-typed *world* (``set_state``, ``distances``,
``link_index``), normally :class:`fgs.realize.sim.Simulator`; this module never imports
pybullet. Joints in rad, distances in m, the object frame.
"""

from __future__ import annotations

import numpy as np

#: a link deeper than this in the object (m) collides (below it: round-off of an exact touch)
COLLIDE_EPS = 1e-6
#: the reasons of the two steps (the start of ``fgs.realize.core.REASONS[1]`` and ``[2]``)
OPEN_FAILS = "aligned finger intersects the object"
CLOSE_FAILS = "pad does not reach the object"


def open_fingers(world, spec, palm2obj, q0, rows, cfg
                 ) -> tuple[np.ndarray, np.ndarray, str, bool]:
    """Step 2: proportional opening of penetrating fingers. Returns (joints, opened, reason,
    shallow): ``shallow``, some finger opens only for its pad, which lies no deeper than
    ``cfg.keep_depth`` in the object at the aligned posture (a pad the plan's allowance let
    rest there: `fgs.realize.core.realize_hypothesis` may realize the hand again with it kept)."""
    q = q0.copy()
    opened = np.zeros(len(spec.fingers))
    world.set_state(palm2obj, q)
    d = world.distances(cfg.contact_distance).distance
    pads = [world.link_index(f.pad_link) for f in spec.fingers]

    def collide(d):
        # A pad may rest up to pad_open_depth in the surface (the final judgment allows
        # max_penetration); any other link of the finger opens it at the first micrometre.
        return [bool(any(d[x] < -(cfg.pad_open_depth if x == p else COLLIDE_EPS) for x in r))
                for r, p in zip(rows, pads, strict=True)]

    colliding = collide(d)
    shallow = any(c and d[p] >= -cfg.keep_depth
                  and not any(d[x] < -COLLIDE_EPS for x in r if x != p)
                  for r, p, c in zip(rows, pads, colliding, strict=True))
    for k in range(1, cfg.open_steps + 1):
        if not any(colliding):
            break
        frac = k / cfg.open_steps
        for i, f in enumerate(spec.fingers):
            if colliding[i]:
                p, dj = f.proximal, f.distal
                if cfg.open_mode == "drive":
                    # The motor runs back: the distal follows the proximal at the coupling ratio,
                    # so the breakaway offset is kept and closing retraces the planned posture.
                    dp = frac * (q0[p] - spec.lower[p])
                    q[p] = q0[p] - dp
                    q[dj] = max(q0[dj] - spec.coupling * dp, spec.lower[dj])
                else:
                    for j in (p, dj):
                        q[j] = q0[j] + frac * (spec.lower[j] - q0[j])
                opened[i] = frac
        world.set_state(palm2obj, q)
        d = world.distances(cfg.contact_distance).distance
        colliding = collide(d)
    if any(colliding):
        names = ", ".join(f.name for f, c in zip(spec.fingers, colliding, strict=True) if c)
        return q, opened, f"{OPEN_FAILS}: {names} collide(s) even fully open", shallow
    return q, opened, "", shallow


def _advance(spec, f, q, step, locked):
    q = q.copy()
    if not locked:
        q[f.proximal] = min(q[f.proximal] + step, spec.upper[f.proximal])
        q[f.distal] = min(q[f.distal] + step * spec.coupling, spec.upper[f.distal])
        # The TorqueSwitch only lets the distal lead the coupled value, never lag it.
        q[f.distal] = max(q[f.distal], min(spec.coupling * q[f.proximal], spec.upper[f.distal]))
    else:
        # Breakaway (fgs.hand.coupling.finger_drive): the distal follows the motor at
        # (1 + ratio) x its coupled speed.
        q[f.distal] = min(q[f.distal] + step * (1.0 + spec.coupling), spec.upper[f.distal])
    return q


def close_fingers(world, spec, palm2obj, q0, rows, cfg) -> tuple[np.ndarray, np.ndarray, str]:
    """Step 3: close every finger until its pad touches. Returns (joints, locked, reason)."""
    step = np.deg2rad(cfg.close_step_deg)
    q = q0.copy()
    locked = np.zeros(len(spec.fingers), bool)
    done = np.zeros(len(spec.fingers), bool)
    failed: list[str] = []
    tol = cfg.contact_distance
    for i, f in enumerate(spec.fingers):
        pad_row = world.link_index(f.pad_link)
        other = [r for r in rows[i] if r != pad_row]
        world.set_state(palm2obj, q)
        d = world.distances(tol, rows[i]).distance
        for _ in range(int(np.ceil(2 * np.pi / step)) + 4):
            if d[pad_row] <= tol:
                done[i] = True
                break
            if not locked[i] and (d[other] <= tol).any():
                locked[i] = True
            nq = _advance(spec, f, q, step, locked[i])
            if np.array_equal(nq, q):
                break  # at the limits without touching
            world.set_state(palm2obj, nq)
            d = world.distances(tol, rows[i]).distance
            if (d[rows[i]] < 0).any():
                # Overshot into the object: bisect the step back to a touching, free state.
                lo, hi = 0.0, 1.0
                for _ in range(8):
                    mid = 0.5 * (lo + hi)
                    world.set_state(palm2obj, q + mid * (nq - q))
                    md = world.distances(tol, rows[i]).distance
                    if (md[rows[i]] < 0).any():
                        hi = mid
                    else:
                        lo = mid
                        if (md[rows[i]] <= tol).any():
                            break
                nq = q + lo * (nq - q)
                world.set_state(palm2obj, nq)
                d = world.distances(tol, rows[i]).distance
            q = nq
        if not done[i]:
            failed.append(f.name)
    world.set_state(palm2obj, q)
    if failed:
        return q, locked, f"{CLOSE_FAILS}: {', '.join(failed)} closed to the limits"
    return q, locked, ""
