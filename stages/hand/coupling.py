"""The Barrett finger drive: the proximal/distal coupling and the TorqueSwitch breakaway.

One motor per finger drives both flexion joints. With the motor position written as the
proximal travel it would cause, ``m`` (rad), FACTS §3 (MAN-262, libbarrett hand.cpp):

- before breakaway: ``proximal = m``, ``distal = ratio * m`` (ratio = 1/3);
- once the proximal link is blocked at ``m_b`` the clutch slips, the proximal stays at ``m_b``
  and the distal's *absolute* angle keeps following the motor:
  ``distal = (1 + ratio) * m - m_b``, i.e. 4x its coupled speed;
- every joint stops at its limit.

pybullet ignores URDF ``<mimic>``: whoever simulates the hand (``fgs realize``) must drive the
distal joints with these functions.
"""

from __future__ import annotations

import numpy as np

from fgs.hand.model import HandModel


def coupled_distal(proximal: np.ndarray, ratio: float = 1.0 / 3.0) -> np.ndarray:
    """Distal joint angle (rad) of an unblocked finger at ``proximal`` (rad), any shape."""
    return ratio * np.asarray(proximal, dtype=float)


def finger_drive(
    motor: np.ndarray,
    breakaway: np.ndarray | float | None = None,
    ratio: float = 1.0 / 3.0,
    proximal_limit: float = np.radians(140.0),
    distal_limit: float = np.radians(48.0),
) -> tuple[np.ndarray, np.ndarray]:
    """``(proximal, distal)`` rad of a finger at motor position ``motor`` (rad of proximal travel).

    ``breakaway`` is the motor position where the proximal link got blocked (``None`` or ``inf``:
    never). Shapes broadcast. Joints saturate at their limits (the proximal limit acts as a block:
    at the proximal stop the clutch slips and the distal keeps closing, as on the real hand).
    """
    m = np.asarray(motor, dtype=float)
    mb = np.inf if breakaway is None else np.asarray(breakaway, dtype=float)
    mb = np.minimum(mb, proximal_limit)
    proximal = np.minimum(m, mb)
    distal = np.where(m <= mb, ratio * m, (1.0 + ratio) * m - mb)
    return np.clip(proximal, 0.0, proximal_limit), np.clip(distal, 0.0, distal_limit)


def coupled_joints(hand: HandModel, spread: np.ndarray, proximal: np.ndarray) -> np.ndarray:
    """Joint vectors ``(K, 8)`` of the unblocked hand: ``spread (K,)``, ``proximal (K, 3)`` rad
    (F1, F2, F3); distal = ratio x proximal; both spread joints take ``spread``."""
    spread = np.asarray(spread, dtype=float).reshape(-1)
    proximal = np.asarray(proximal, dtype=float).reshape(-1, 3)
    return joints_from_parts(hand, spread, proximal, coupled_distal(proximal, hand.distal_ratio))


def joints_from_parts(hand: HandModel, spread: np.ndarray, proximal: np.ndarray,
                      distal: np.ndarray) -> np.ndarray:
    """Assemble ``(K, 8)`` joint vectors from ``spread (K,)``, ``proximal (K,3)``, ``distal (K,3)``."""
    k = proximal.shape[0]
    q = np.zeros((k, len(hand.joints)))
    for j in hand.spread_joints:
        q[:, j] = spread
    for f, finger in enumerate(hand.fingers):
        q[:, finger.proximal] = proximal[:, f]
        q[:, finger.distal] = distal[:, f]
    return q


def breakaway_state(hand: HandModel, joints: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """``(K, 3)`` bool: the finger's distal lies beyond its coupled value (the clutch slipped).

    A distal *below* ``ratio x proximal`` is not reachable by the drive (checked by
    :func:`reachable_by_drive`)."""
    q = np.atleast_2d(joints)
    prox = q[:, [f.proximal for f in hand.fingers]]
    dist = q[:, [f.distal for f in hand.fingers]]
    return dist > hand.distal_ratio * prox + tol


def reachable_by_drive(hand: HandModel, joints: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """``(K,)`` bool: limits hold, spread joints agree, and every distal lies in
    ``[ratio x proximal, limit]`` (the set of postures the drive can produce)."""
    q = np.atleast_2d(joints)
    ok = hand.within_limits(q, tol)
    s = q[:, list(hand.spread_joints)]
    ok &= np.all(np.abs(s - s[:, :1]) <= tol, axis=1)
    prox = q[:, [f.proximal for f in hand.fingers]]
    dist = q[:, [f.distal for f in hand.fingers]]
    ok &= np.all(dist >= hand.distal_ratio * prox - tol, axis=1)
    return ok
