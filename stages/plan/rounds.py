"""A round's hypotheses for the final check (docs/plan.md): the candidates a round offers
(its level-0 result, the other grasps with force closure its climb visited, its result with one
or two contacts moved), the
check of them in halves, and the other finger assignments a failing round tries on the same
contacts (docs/fit.md, "Other finger assignments"). Vectorised over the runs of a lockstep
batch; :mod:`fgs.plan.core` runs the rounds.
"""

from __future__ import annotations

import numpy as np

from fgs.plan.checks import REASONS
from fgs.plan.space import Evaluation, SearchSpace


def count(tally: np.ndarray | None, runs, results) -> None:
    """Add verdicts ``results`` [(reason, alignment)] to ``tally (B, len(REASONS))`` in place,
    each on its row of ``runs`` (an int array, one per result; ``tally`` None: nothing). The
    callers pass each (run, triple) of a round once."""
    if tally is None or not len(results):
        return
    col = np.fromiter((REASONS.index(r) for r, _ in results), np.int64, len(results))
    np.add.at(tally, (np.asarray(runs, np.int64), col), 1)


#: the places of a round's candidate list that neighbours of its result may fill (the first
#: two check stages of eight, :func:`stages`)
NEIGHBOUR_PLACES = 8


def round_candidates(space: SearchSpace, batch, k: int, neighbours: bool = False,
                     refused: list | None = None, contacts: int = 1):
    """The hypotheses a round offers the final check: ``(units (B, k, 3) int64, their
    Evaluation over the B·k rows)``. Candidate 0 is the round's level-0 result (the paper's
    hypothesis); with ``k`` > 1 the next are the best other distinct grasps with force closure
    the level-0 climb visited (by Θ; one without closure fails check (a) whatever the hand
    does); with ``neighbours`` the places still free go to the result with one contact moved to
    a neighbouring unit, then, with ``contacts`` 2, two of them (force closure only, by Θ:
    :func:`_moved`); a run with fewer repeats its result. Neighbours fill only the first
    :data:`NEIGHBOUR_PLACES` places: the climb's own grasps are evaluated already, a
    neighbour's Θ is computed for the list, and most runs never reach the later places.
    ``refused``: per run None or a set of ordered triples (tuples of ints) its earlier rounds
    refused, which places 1 ... k − 1 pass over (candidate 0 stays the round's result)."""
    final = batch.units
    b_n = len(final)
    out = np.repeat(final[:, None], k, axis=1)
    if k > 1:
        lvl0 = np.asarray(batch.trace_level) == 0
        for b in range(b_n):
            nodes = batch.trace_nodes[b][lvl0]
            others: list[np.ndarray] = []
            skip = set() if refused is None or refused[b] is None else refused[b]
            if len(nodes):
                uniq, first = np.unique(nodes, axis=0, return_index=True)
                theta = batch.trace_theta[b][lvl0][first]
                closing = batch.trace_q[b][lvl0][first] > 0  # Q > 0 only where admissible
                order = np.flatnonzero(closing)[np.argsort(-theta[closing], kind="stable")]
                # grasps with force closure other than the round's result, best first
                others = [g for g in uniq[order] if not np.array_equal(g, final[b])
                          and tuple(g.tolist()) not in skip][: k - 1]
            free = min(k, NEIGHBOUR_PLACES) - 1 - len(others)
            if neighbours and free > 0:
                others += _moved(space, final[b], others, free, skip, contacts)
            for j, g in enumerate(others):
                out[b, j + 1] = g
    return out, space.evaluate(0, out.reshape(-1, 3))


def _moved(space: SearchSpace, grasp: np.ndarray, taken: list, n: int,
           skip: set = frozenset(), contacts: int = 1) -> list[np.ndarray]:
    """Up to ``n`` grasps that move one contact of ``grasp`` (3,) to a neighbouring level-0
    unit, with force closure and not in ``taken``, best Θ first; with ``contacts`` 2, then
    those that move two contacts at once (best Θ first, after every one-contact move). The
    climb stops on a local optimum of Θ; a fit that fails there often fails for one contact
    just out of reach, and a climb that stops without force closure is often two contacts from
    it: no single move closes, or the climb would have taken it (docs/plan.md, "Two contacts
    moved")."""
    seen = {tuple(int(x) for x in g) for g in taken} | {tuple(int(x) for x in grasp)} | skip
    out: list[np.ndarray] = []
    for moves in range(1, int(contacts) + 1):
        if len(out) < n:
            out += _best_closing(space, _moves(space, grasp, moves), seen, n - len(out))
    return out


#: at most this many two-contact moves of one grasp are evaluated (an even stride through
#: them): 3·m² for m neighbours per contact, 2 352 on the spoon's 29 units (m = 28)
TWO_MOVES_MAX = 4096


def _moves(space: SearchSpace, grasp: np.ndarray, moves: int) -> np.ndarray:
    """``(M, 3)`` the distinct grasps that put ``moves`` (1 or 2) of the contacts of ``grasp``
    on neighbouring level-0 units of theirs, each of the others kept."""
    lv = space.levels[0]
    g0 = np.asarray(grasp, np.int64)
    nb = [lv.neighbours[lv.neighbours_indptr[u]:lv.neighbours_indptr[u + 1]] for u in g0]
    parts = []
    for fingers in ([(0,), (1,), (2,)] if moves == 1 else [(0, 1), (0, 2), (1, 2)]):
        mesh = np.meshgrid(*(nb[i] for i in fingers), indexing="ij")
        g = np.repeat(g0[None], mesh[0].size, axis=0)
        for i, m in zip(fingers, mesh, strict=True):
            g[:, i] = m.ravel()
        parts.append(g)
    out = np.unique(np.concatenate(parts), axis=0)
    if moves == 2 and len(out) > TWO_MOVES_MAX:
        out = out[np.linspace(0, len(out) - 1, TWO_MOVES_MAX).astype(np.int64)]
    return out


def _best_closing(space: SearchSpace, grasps: np.ndarray, seen: set, n: int
                  ) -> list[np.ndarray]:
    """Up to ``n`` of ``grasps (M, 3)`` with force closure and a finite Θ, not in ``seen``
    (ordered triples, updated), best Θ first."""
    if not len(grasps):
        return []
    ev = space.evaluate(0, grasps)
    keep = (ev.q > 0) & np.isfinite(ev.theta)
    out = []
    for j in np.flatnonzero(keep)[np.argsort(-ev.theta[keep], kind="stable")]:
        key = tuple(int(x) for x in grasps[j])
        if key not in seen:
            seen.add(key)
            out.append(grasps[j])
            if len(out) == n:
                break
    return out


#: the candidates of a round's first check stage (:func:`stages`)
FIRST_STAGE = 4


def stages(k: int, last: int | None = None) -> list[tuple[int, int]]:
    """``[(lo, hi)]``: the stages in which a round's ``k`` candidates are checked, each for the
    runs the earlier ones left failing: the first ``min(4, ⌈k/2⌉)``, then stages that double
    (eight: 0–4, 4–8; sixteen: 0–4, 4–8, 8–16; four: 0–2, 2–4). A run that passes early pays
    for few fits, a run that keeps failing reaches the later candidates in few batches.
    ``last``: only the first ``last`` candidates (the thumb-moved assignments)."""
    stop = k if last is None else min(k, last)
    size = max(1, min(FIRST_STAGE, (k + 1) // 2))
    out, lo = [], 0
    while lo < stop:
        hi = min(stop, lo + size if lo == 0 else 2 * lo)
        out.append((lo, hi))
        lo = hi
    return out


def check_staged(check, level0, cands: np.ndarray, ev, tally: np.ndarray | None = None
                  ) -> tuple[list, np.ndarray]:
    """The final check of a round's candidates ``cands (B, k, 3)``: ``(checked (B·k) of
    (reason, alignment) or None where not checked, passed (B, k) bool)``. The candidates are
    checked in the stages of :func:`stages` (eight: the first four, then the other four), each
    only for the runs none of the earlier ones passed; a candidate repeated within a run is
    checked once. A run takes its first passing candidate, so the outcome is that of checking
    all of them; most runs pass on their first ones.
    ``tally (B, len(REASONS))``: each verdict counted on its run's row (:func:`count`)."""
    b_n, k = cands.shape[:2]
    flat = cands.reshape(-1, 3)
    checked: list = [None] * (b_n * k)
    passed = np.zeros(b_n * k, bool)
    todo = np.arange(b_n)
    first: dict[tuple, int] = {}  # (run, triple) -> the row that was checked
    for lo, hi in stages(k):
        if not todo.size:
            continue
        rows = (todo[:, None] * k + np.arange(lo, hi)[None]).ravel().tolist()
        keys = [(row // k, *flat[row].tolist()) for row in rows]
        uniq = [row for row, key in zip(rows, keys, strict=True)
                if first.setdefault(key, row) == row]
        res = check.batch(level0.positions[flat[uniq]], level0.normals[flat[uniq]],
                          ev.q[uniq], ev.r[uniq], ev.sample[uniq])
        for row, r in zip(uniq, res, strict=True):
            checked[row] = r
        count(tally, np.asarray(uniq, np.int64) // k, res)
        # a repeat takes the check of the same triple in its run (this stage or the first)
        for row, key in zip(rows, keys, strict=True):
            checked[row] = checked[first[key]]
            passed[row] = checked[row][0] == ""
        todo = todo[~passed.reshape(b_n, k)[todo].any(1)]
    return checked, passed.reshape(b_n, k)


def _unseen(judged: set, runs: np.ndarray, triples: np.ndarray) -> list[int]:
    """The rows of ``(runs (n,), triples (n, 3))`` whose (run, triple) is not in ``judged``,
    each pair once; they are added to it."""
    out = []
    for i, (run, triple) in enumerate(zip(runs.tolist(), triples.tolist(), strict=True)):
        key = (run, *triple)
        if key not in judged:
            judged.add(key)
            out.append(i)
    return out


#: the finger assignments a failing round tries, in stages (each only for the runs still
#: failing): F1 and F2 exchanged (the thumb keeps its contact), then the thumb on either other
#: contact
ASSIGNMENT_STAGES = {"search": [], "swap": [[[1, 0, 2]]],
                     "all": [[[1, 0, 2]], [[0, 2, 1], [2, 1, 0], [1, 2, 0], [2, 0, 1]]]}


def _stage_candidates(stage: int, k: int, thumb_candidates: int | None) -> int:
    """How many of a round's ``k`` candidates assignment stage ``stage`` tries: the first
    (the F1/F2 swap) all of them, the thumb-moved ones the first ``thumb_candidates`` (None:
    all). One rule for :func:`reassign`, which tries them, and :func:`tried`, which lists them."""
    return k if stage == 0 or thumb_candidates is None else min(k, thumb_candidates)


def tried(cands: np.ndarray, q: np.ndarray, stages, thumb_candidates: int | None = None
          ) -> np.ndarray:
    """``(m, 3)``: the ordered triples a failing run's round checked, its candidates ``cands
    (k, 3)`` (Q ``q (k,)``) and the other assignments :func:`reassign` tried on them (with
    the same ``stages`` and ``thumb_candidates``): the first stage on every candidate with
    Q > 0, the later (thumb-moved) stages on those among the first ``thumb_candidates``."""
    cands = np.asarray(cands, np.int64)
    k = len(cands)
    out = [cands]
    for stage, perms in enumerate(stages):
        last = _stage_candidates(stage, k, thumb_candidates)
        block = cands[:last][np.asarray(q[:last]) > 0]
        out += [block[:, perm] for perm in perms]
    return np.concatenate(out)


def reassign(space: SearchSpace, check, cands: np.ndarray, ev, checked: list,
              passed: np.ndarray, assignment_stages, thumb_candidates: int | None = None,
              tally: np.ndarray | None = None):
    """Other finger assignments of the round's hypotheses, for the runs none of whose ``k``
    candidates ``cands (B, k, 3)`` passed: the same contacts with the fingers exchanged, each
    with its own reach residual and fit (Q is a set function of the contacts, the same). The
    two spread fingers F1 and F2 are mirror images, so their swap comes first. A run takes the
    first that passes in (stage, candidate, assignment) order, recorded with its units in the
    new order; stages after the first (the thumb moved) try only the first ``thumb_candidates``
    candidates (None: all). Returns ``(cands, ev, checked, passed)`` with those candidates
    replaced. ``tally``: as :func:`check_staged`'s, each assignment judged counted, a (run,
    triple) the round had already judged (in ``checked``, or by an earlier assignment) not
    again."""
    k = cands.shape[1]
    lv = space.levels[0]
    # the (run, triple) pairs the round has judged: a repeat is counted once (an assignment
    # can repeat a candidate, or another candidate's assignment)
    judged = {(row // k, *cands.reshape(-1, 3)[row].tolist()) for row, c in enumerate(checked)
              if c is not None} if tally is not None else set()
    cands, passed, checked = cands.copy(), passed.copy(), list(checked)
    cols = {name: getattr(ev, name).copy() for name in ("theta", "q", "r", "sample")}
    for stage, perms in enumerate(assignment_stages):
        p_n = len(perms)
        last = _stage_candidates(stage, k, thumb_candidates)
        # In the candidates' stages, as the search's assignment is checked: a run takes the
        # first that passes in (candidate, assignment) order, so a later stage is only needed
        # for the runs the earlier ones leave failing.
        for lo, hi in stages(k, last):
            retry = np.flatnonzero(~passed.any(1))
            if not retry.size:
                continue
            n_c = hi - lo
            block = cands[retry][:, lo:hi]
            moved = np.stack([block[:, :, perm] for perm in perms], 2)  # (R, n_c, P, 3)
            # Q is the same in every assignment: a candidate without force closure cannot pass.
            closing = np.repeat(cols["q"].reshape(-1, k)[retry][:, lo:hi] > 0, p_n,
                                axis=1).reshape(-1)
            flat = moved.reshape(-1, 3)
            rows = np.flatnonzero(closing)
            if not rows.size:
                continue
            ev_sw = space.evaluate(0, flat[rows])  # indexed like rows
            checked_sw = check.batch(lv.positions[flat[rows]], lv.normals[flat[rows]],
                                     ev_sw.q, ev_sw.r, ev_sw.sample)
            if tally is not None:
                runs = retry[rows // (n_c * p_n)]  # each checked row's run
                new = _unseen(judged, runs, flat[rows])
                count(tally, runs[new], [checked_sw[i] for i in new])
            ok = np.zeros(len(flat), bool)
            ok[rows] = [reason == "" for reason, _ in checked_sw]
            slot = np.full(len(flat), -1)
            slot[rows] = np.arange(rows.size)
            ok = ok.reshape(len(retry), n_c * p_n)
            for j, b in enumerate(retry):
                if not ok[j].any():
                    continue
                first = int(ok[j].argmax())
                c, a = divmod(first, p_n)
                i = slot[(j * n_c + c) * p_n + a]
                cands[b, lo + c], passed[b, lo + c] = moved[j, c, a], True
                checked[b * k + lo + c] = checked_sw[i]
                for name, col in cols.items():
                    col[b * k + lo + c] = getattr(ev_sw, name)[i]
    return cands, Evaluation(**cols), checked, passed
