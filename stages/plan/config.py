"""Configuration of ``fgs plan`` (the ``plan`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class PlanConfig:
    """Multilevel stochastic hill climbing (docs/CONVENTIONS.md §6, paper Alg. 1)."""

    method: str = param("multilevel", "search method", choices=("multilevel", "flat", "random"))
    runs: int = param(100, "independent runs, each with its own generator derived from (seed, run)", ge=1, le=100_000)
    maxiter: int = param(100, "stochastic hill-climbing steps per level (paper: 100)", ge=0, le=100_000)
    beta: float = param(0.4, "weight of the reachability residual in Theta = Q - beta R (paper: 0.4)", ge=0, le=1e6)
    # true: 30 runs per Fig. 6 row, mean stable over the paper's 9 rows 95.9 -> 97.8 %, plane r1
    # 83 -> 100 %, fewer rounds on 8 of 10 rows (docs/plan.md)
    closure_first: bool = param(True, "Theta ranks every grasp without force closure below every grasp with it (1 is subtracted from its Theta): such a grasp fails the final check for certain; not on depth scans (estimated normals); false = the paper's Theta")
    q_signed: bool = param(True, "Theta uses the signed epsilon (negative: distance of the origin beyond the hull's most violated facet) so the climb has a slope outside force closure; false = the paper's Q = max(epsilon, 0)")
    temperature: float = param(0.01, "T of the acceptance probability 1/(1+exp((Theta-Theta')/T))", gt=0, le=1e6)
    final_check: str = param("fit", "how the final check poses the hand: fit (the kinematic fit of the hand onto the contacts, fgs.hand.fit; checks Q, the fit errors and collision of that posture) or code (the paper's: the nearest reach sample aligned rigidly; checks Q, R and collision)", choices=("fit", "code"))
    residual_max: float = param(0.15, "final check (b) with final_check code: a hypothesis with R above this is rejected", gt=0)
    assignments: str = param("all", "finger assignments a round whose hypotheses all fail the final check tries on the same contacts: swap = F1 and F2 exchanged (the two spread fingers are mirror images; the thumb keeps its contact), all = then the thumb on either other contact too, search = only the search's assignment (the paper)", choices=("search", "swap", "all"))
    thumb_candidates: int = param(1, "with assignments all: how many of a failing round's candidates, in their order (the level-0 result first), also try the thumb on either other contact (the swap tries every candidate); fewer fit fewer hypotheses per failing round (docs/fit.md, 'Other finger assignments')", ge=1, le=64)
    round_candidates: int = param(8, "hypotheses of one round given to the final check: the round's level-0 result (1: the paper) and the next best distinct grasps its level-0 climb visited; the first that passes ends the run; checked in stages that double (4, 4, then 8, 16: fgs.plan.rounds.stages), each only for the runs still failing (16: fewer rounds, a few more unstable grasps; docs/fit.md)", ge=1, le=64)
    round_neighbours: bool = param(True, "the places of round_candidates the climb leaves free, among the first eight, go to the round's result with one contact moved to a neighbouring unit (force closure only, best Theta first)")
    sparse_closure: float = param(0.01, "on a multilevel space where fewer than this share of the admissible level-0 triples have force closure (estimated on closure_probe of them), a run whose climbs ended without force closure in sparse_rounds rounds in a row draws its next rounds' hypotheses from the space's closing triples, as enumerate_max does (a single view's units close in 0-0.2 % of their triples, the mesh rows of Fig. 6 in 4 % or more; docs/plan.md, 'Sparse closure'); 0 = always climb", ge=0, le=1)
    closure_budget: int = param(40_000, "on a sparse space, Q is evaluated on at most this many of the drawn triples that may close (chosen at random; the generated disc's and plate's pools took 8.9-9.8 s at a slow moment of the machine, the disc's ~6 s of it Q): a thin plate's faces oppose, so most of its triples pass the normals' pre-test", ge=1000, le=100_000_000)
    sparse_rounds: int = param(3, "rounds in a row without force closure after which a run on a sparse space (sparse_closure) draws from its closing triples", ge=1, le=10_000)
    closure_probe: int = param(4096, "triples drawn to estimate a space's closure share (sparse_closure); all of them on a space with no more unordered triples", ge=16, le=10_000_000)
    closure_sample: int = param(2_000_000, "on a sparse space with more unordered triples than this, the closing triples are those among this many drawn (a fixed draw of the plan, shared by its runs)", ge=1000, le=100_000_000)
    enumerate_max: int = param(0, "a multilevel round on a space of at most this many ordered level-0 triples (n(n-1)(n-2) of n units: 40 000 is 35 units) draws its round_candidates hypotheses from every admissible triple with force closure, each with probability proportional to exp(Theta / temperature), instead of climbing (found once per plan: 0.08 s on the spoon's 29 units); 0 = always climb (the paper, the default: on the spoon it takes 1.00 round instead of the climb's 3-15 but its grasps hold worse in the dynamic test; docs/plan.md, 'Small spaces')", ge=0, le=10_000_000)
    start_samples: int = param(64, "a round starts its climb from one of this many random triples on the start level, chosen by start_reach (1: one random triple, the paper; 64 find a reachable start in all but ~0.6 % of the plane r1's rounds, whose top-level draws are admissible and reachable in 8 % of cases)", ge=1, le=4096)
    start_reach: float = param(0.7, "with start_samples > 1: the start is the first of them the hand can take, its complete-code residual below this (fgs.reach.query.ReachIndex.complete_residual; passing hypotheses have a median 0.44, failed fits 0.87: docs/fit.md), else the first admissible; 0 = the best of them by Theta (docs/plan.md, 'Reachable starts')", ge=0, le=10)
    lockstep: int = param(100, "runs advanced together, round by round, in one vectorised batch (fgs.plan.search); a run's result does not depend on it, only the time per round (numpy's per-call cost is shared by the batch) and the memory of the round traces", ge=1, le=100_000)
    max_rounds: int = param(100, "rounds per run before the run is recorded as failed (a bound that should rarely bind: the paper counts rounds until a hypothesis passes)", ge=1, le=10_000)
    collision_links: str = param("all", "final check (c) tests every link, the distal ones resting on the object (all), every link but the distal ones (non_fingertip), the palm and knuckles (palm), or nothing (none)", choices=("all", "non_fingertip", "palm", "none"))
    link_clearance: float = param(0.001, "final check (c): a checked link other than a distal one closer than this (m) to a cloud point collides (the simulator counts a link within its contact distance as touching)", ge=-0.01, le=0.05)
    clearance_surface: bool = param(True, "final check (c): the links other than the distal ones keep link_clearance from the surface the cloud samples, each point standing for its tangent disc with the radius of the cloud's median point spacing, not from the points alone (between the points of a flat face a parallel link is nearer the face than any point)")
    pad_penetration: float = param(0.0005, "final check (c): a cloud point deeper than this (m) inside a distal link collides (the pads rest on the surface; 0.5 mm = fit_standoff: a pad dips nowhere deeper than its contact point lies outside, else the simulator finds it in the object, opens the finger and closes it somewhere else)", ge=0, le=0.05)
    touch_distance: float = param(0.0006, "final check (d): cloud points this close (m) to a distal link are where it touches (the fit rests the pads at fit_standoff)", gt=0, le=0.05)
    touch_normal_max_deg: float = param(60.0, "final check (d): every cloud point a distal link touches must have its normal within this (deg) of the finger's contact normal (with the cloud's normals; points whose normal faces away from the contact, the far side of a thin part, do not count); 180 = off", gt=0, le=180)
    touch_quality: bool = param(True, "final check (d): the grasp must also be in force closure at the cloud points where the distal links will touch (per finger the cloud point nearest the link, with its normal), which the simulator takes as the contacts; false = only at the fitted contacts")
    q_min: float = param(0.001, "final checks (a) and (d): Q at the fitted contacts, and at the cloud points the distal links will touch, must be at least this, not only > 0 (a grasp barely in force closure realizes with Q = 0: bunny r2 at seed 9 planned one at 0.0006, realized unstable in every run; no grasp of the seed-7 Fig. 6 was chosen below 0.00125; docs/plan.md, 'A margin of force closure'); also the margin of the ridge fallback's test (extract.strip_ridge)", ge=0, le=1)
    fit_seeds: int = param(16, "fit: the nearest reach samples (by code) the fit starts from; the best fit is kept", ge=1, le=64)
    fit_pool: int = param(4, "fit: the seeds are chosen among fit_pool x fit_seeds nearest samples, spread over approach directions (1: the nearest)", ge=1, le=64)
    fit_keep: int = param(3, "fit: after a quarter of the iterations only this many best seeds per hypothesis are iterated further", ge=1, le=64)
    fit_iterations: int = param(40, "fit: Levenberg-Marquardt iterations", ge=1, le=1000)
    fit_hold: str = param("none", "fit: variables at a bound that the descent direction pushes out of it are held there for the step (an active set) instead of clipping a step solved as if they could move: none, joints (spread, proximal, extra) or all (also the surface point's s and w). all makes 4x as many seeds feasible and the fit 20 % faster but its grasps realize worse (Fig. 6 bunny r1 99 -> 96, plane r2 98 -> 92 % stable); joints moved no row by more than a run (docs/fit.md, 'The active set')", choices=("none", "joints", "all"))
    fit_damping: str = param("marquardt", "fit: how the Levenberg-Marquardt damping follows a step: marquardt (x0.3 after an accepted step, x10 after a refused one) or nielsen (after an accepted step by the ratio of the actual to the predicted decrease, after a refused one by a factor that doubles). nielsen accepts 0.9 of the steps against 0.6 and converges further, and with fit_iterations 30 the fit is ~10 % faster, but its grasps realize worse (Fig. 6 at seeds 7-9: mean stable 99.3 -> 97.8 %, plane r2 at seed 9 100 -> 84 %; docs/fit.md, 'Nielsen's damping')", choices=("marquardt", "nielsen"))
    fit_min_gain: float = param(1e-6, "fit: a seed stops iterating once an accepted step lowers its cost by less than this fraction of it", gt=0, lt=1)
    fit_normal_weight: float = param(0.0057, "fit: metres of position error one radian of normal error costs (0.0057: 10 deg ~ 1 mm)", gt=0, le=1)
    fit_standoff: float = param(0.0005, "fit: the finger surface is placed this far (m) outside the object along its normal, within the simulator's contact distance", ge=0, le=0.01)
    fit_across_max: float = param(0.00575, "fit: how far (m) across the 23 mm face, from its centre line, a contact may lie", ge=0, le=0.0115)
    fit_position_max: float = param(0.002, "final check (b): every fitted finger point within this (m) of its contact", gt=0, le=0.1)
    fit_normal_max_deg: float = param(20.0, "final check (b): every fitted finger normal within this (deg) of the inward object normal", gt=0, le=180)
    unseen_space: bool = param(True, "final check (c) on a scan whose views are known (fgs eval noisy/partial): a posture with a point of an unseen_links link behind the observed surface along a camera ray (in every view, by more than unseen_margin) is rejected as 'unseen'; no effect on complete clouds")
    unseen_links: str = param("non_fingertip", "links the unseen-space test covers: every link but the distal ones (non_fingertip), the palm and knuckles (palm), or none; the distal links reach round the silhouette and are never tested", choices=("non_fingertip", "palm", "none"))
    unseen_margin: float = param(0.005, "unseen-space test: a point counts as unseen when it is this much (m) farther from the camera than the measured depth of its pixel", ge=0, le=0.1)
    observed_distance: float = param(0.003, "plans.h5 records a contact as on observed surface when the fitted finger's touching point is within this (m) of a cloud point", gt=0, le=0.05)
    min_contact_distance: float = param(0.023, "contacts closer than this (m, one pad width) are inadmissible: two pads cannot touch there", ge=0)
    access: bool = param(True, "leave out of the search the units no fingertip can get to: cloud points in the column in front of the disc (our extension, fgs.plan.access)")
    access_radius: float = param(0.0115, "access: radius (m) of the column in front of a unit (half the pad width)", gt=0, le=0.1)
    access_height_min: float = param(0.004, "access: the column starts this far (m) in front of the disc (clear of its own surface, curvature and noise)", ge=0, le=0.1)
    access_height_max: float = param(0.02, "access: and ends this far (m): the room a distal link needs", gt=0, le=0.5)
    children_cap: int = param(512, "children combinations evaluated per level; larger products are sampled", ge=1, le=1_000_000)
