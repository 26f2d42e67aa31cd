"""Benchmarks of ``fgs reach``: sampling rate, default build time, coverage vs K, query rate.

- accepted samples per second while building (target >= 2e4/s);
- build time of the default manifold (``reach.samples`` of pipeline.yaml, target <= 30 s);
- coverage: the median residual R of fresh reachable contact sets (a second, independent set
  of accepted samples) against the first K samples of one large set, for growing K — the curve
  that justifies the default K;
- batched query rate on fresh reachable codes (target >= 1e5/s) and on codes far from the
  manifold (perturbed by N(0, 0.3) per code entry, as random unit triples often are);
- R of canonical small-object contact sets (spheres, box pinches) with contacts at the pad
  centres (docs/CONVENTIONS.md) and with ``reach.contact_region = pad_and_tip``;
- peak traced memory (``tracemalloc``, numpy included) of building the default manifold.

The machine is shared: timings are the best of a few repeats and still noisy.
"""

from __future__ import annotations

import tracemalloc
from dataclasses import replace

import numpy as np

from fgs.bench import best_of
from fgs.config import load_config
from fgs.hand import load_hand
from fgs.reach.core import ReachSet, build_reach_set
from fgs.reach.query import ReachIndex

RATE_TARGET = 2e4
BUILD_TARGET_S = 30.0
QUERY_TARGET = 1e5


def _subset(rs: ReachSet, k: int) -> ReachSet:
    return replace(rs, joints=rs.joints[:k], pad_centres=rs.pad_centres[:k],
                   pad_normals=rs.pad_normals[:k], codes=rs.codes[:k])




def probe_sets() -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Canonical contact sets ``(label, positions (B,3,3), outward normals (B,3,3))``: three
    contacts 120 deg apart on spheres (latitudes 0 ... 60 deg; the best one counts) and a box
    pinch (F1, F2 50 mm apart on one face, F3 on the opposite face) of several widths."""
    out = []
    phi = np.radians([210.0, 330.0, 90.0])
    for r in (0.03, 0.05, 0.08):
        lat = np.radians([0.0, 20.0, 40.0, 60.0])[:, None]
        n = np.stack([np.cos(lat) * np.cos(phi), np.cos(lat) * np.sin(phi),
                      np.broadcast_to(np.sin(lat), (4, 3))], -1)
        out.append((f"sphere d = {2 * r * 100:.0f} cm", r * n, n))
    for w in (0.01, 0.03, 0.07, 0.12):
        p = np.array([[[-0.025, 0, 0], [0.025, 0, 0], [0, w, 0]]])
        n = np.array([[[0, -1.0, 0], [0, -1.0, 0], [0, 1.0, 0]]])
        out.append((f"box pinch, width {w * 100:.0f} cm", p, n))
    return out


def run(quick: bool = False) -> list[dict]:
    cfg = load_config()
    rc = cfg.reach
    hand = load_hand(rc.hand)
    rows: list[dict] = []

    # Sampling rate (the draws alone) and the default build (draws + tip-pinch samples).
    k_default = 20_000 if quick else rc.samples
    cfg_default = replace(rc, samples=k_default)
    draws = replace(cfg_default, pinch_rounds=0)
    t_draw, _ = best_of(lambda: build_reach_set(hand, draws, np.random.default_rng(1)),
                        1 if quick else 2)
    rate = k_default / t_draw
    rows.append({"name": "accepted samples per second (rejection sampling)", "value": round(rate),
                 "unit": "1/s", "target": f">= {RATE_TARGET:.0e}", "ok": rate >= RATE_TARGET})
    t_build, default = best_of(lambda: build_reach_set(hand, cfg_default,
                                                      np.random.default_rng(1)), 1 if quick else 2)
    rows.append({"name": f"build time, K = {k_default}" + ("" if quick else " (default)")
                 + f", with {default.fitted} tip-pinch samples",
                 "value": round(t_build, 2), "unit": "s", "target": f"<= {BUILD_TARGET_S:g}",
                 "ok": t_build <= BUILD_TARGET_S})
    rows.append({"name": "of which the tip-pinch fits (fgs.reach.pinch)",
                 "value": round(max(t_build - t_draw, 0.0), 2), "unit": "s"})
    rows.append({"name": "acceptance rate", "value": round(default.acceptance_rate, 4),
                 "unit": "", "note": ", ".join(f"{k} {v}" for k, v in default.rejected.items())})
    t_tree, index = best_of(lambda: ReachIndex(default), 3)
    rows.append({"name": f"kd-tree rebuild, K = {k_default}", "value": round(t_tree, 3),
                 "unit": "s"})

    # Coverage: fresh samples against the first K of one large set.
    ks = [10_000, 30_000, 100_000] if quick else [10_000, 30_000, 100_000, 300_000, 1_000_000]
    # (of the drawn samples: the few fitted tip pinches would not change these figures)
    big = build_reach_set(hand, replace(rc, samples=ks[-1], pinch_rounds=0),
                          np.random.default_rng(2))
    fresh = build_reach_set(hand, replace(rc, samples=5_000 if quick else 20_000, pinch_rounds=0),
                            np.random.default_rng(3))
    for k in ks:
        r, _ = ReachIndex(_subset(big, k)).query_codes(fresh.codes)
        rows.append({"name": f"coverage: median R of fresh samples, K = {k}",
                     "value": round(float(np.median(r)), 4), "unit": "",
                     "note": f"p90 {np.percentile(r, 90):.4f}, "
                             f"{(r < cfg.plan.residual_max).mean():.3f} below "
                             f"plan.residual_max {cfg.plan.residual_max}"})
    del big

    # Query rates against the default manifold.
    t_near, _ = best_of(lambda: index.query_codes(fresh.codes), 3)
    q_near = len(fresh.codes) / t_near
    rows.append({"name": f"query rate, fresh reachable codes, K = {k_default}",
                 "value": round(q_near), "unit": "1/s", "target": f">= {QUERY_TARGET:.0e}",
                 "ok": q_near >= QUERY_TARGET})
    far = fresh.codes + np.random.default_rng(4).normal(0.0, 0.3, fresh.codes.shape)
    t_far, _ = best_of(lambda: index.query_codes(far), 2)
    rows.append({"name": f"query rate, codes far from the manifold, K = {k_default}",
                 "value": round(len(far) / t_far), "unit": "1/s"})
    t_cap, _ = best_of(lambda: index.query_codes(far, upper_bound=cfg.plan.residual_max), 2)
    rows.append({"name": "query rate, far codes, upper_bound = plan.residual_max",
                 "value": round(len(far) / t_cap), "unit": "1/s"})

    # Small objects: R of canonical contact sets, pad centres (docs/CONVENTIONS.md) vs pad and tip contacts.
    tip_index, centre_index = (
        ReachIndex(build_reach_set(hand, replace(cfg_default, contact_region=region),
                                   np.random.default_rng(1)))
        for region in ("pad_and_tip", "pad_centre"))
    for label, p, n in probe_sets():
        r_c = float(centre_index.query(p, n)[0].min())
        r_t = float(tip_index.query(p, n)[0].min())
        rows.append({"name": f"R of {label}, pad centres", "value": round(r_c, 3), "unit": ""})
        rows.append({"name": f"R of {label}, pad_and_tip", "value": round(r_t, 3), "unit": ""})

    # FK throughput (postures per second, all links + pads).
    q = default.joints[: min(20_000, default.n_samples)]
    t_fk, _ = best_of(lambda: hand.fk(q), 3)
    rows.append({"name": "forward kinematics (all frames + pads)", "value": round(len(q) / t_fk),
                 "unit": "postures/s"})

    # Peak memory of the default build (untimed: tracemalloc slows allocation).
    tracemalloc.start()
    try:
        build_reach_set(hand, cfg_default, np.random.default_rng(1))
        peak = tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()
    rows.append({"name": f"peak traced memory, build K = {k_default}", "value": round(peak, 1),
                 "unit": "MiB"})
    return rows
