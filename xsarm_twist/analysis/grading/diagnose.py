"""Name a node's pitfalls: every hypothesis evaluated on the recorded inputs, the decision rule applied.

For each of the node's two outputs the grader evaluates every compatible set of pitfalls
(:data:`GT_PITFALLS`, :data:`JACOBIAN_PITFALLS`; all subsets, 48 for the ground truth and 288 for
the Jacobian twist) as one explicit model (:mod:`xsarm_twist.analysis.grading.models`) on the same
recorded inputs, and measures how far the node's series is from it:

    r(S) = √(½ (r_ω² + r_v²)),   r_ω = RMS_k |ω_k − ω̂_k(S)| / RMS_k |ω_exact|,  likewise r_v,

over the node's messages k (its values, ω̂ the model's, ω_exact the arm's exact twist at the aligned
instant). An unstamped Twist does not say which samples the node had, so at each message the model
takes the candidate that fits best among the few a node could have used: for the TF pose, the
newest sample received before the message and those received up to :data:`AMBIGUITY_S` earlier;
for the previous pose, the one of the previous message or the newest one's predecessor; likewise
for the joint state and the command. Nuisance choices that are not pitfalls (the formula of the
difference, the measured velocity or the position secant) are fitted the same way, once per series.

The decision rule (:func:`decide`): take the set with the smallest residual; drop any member
whose removal does not raise the residual at least :data:`FACTOR` times; report the remaining
members if the residual is at most :data:`FLOOR`. Otherwise (or on top) the residual left is
reported as unexplained, never forced into a pitfall.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from xsarm_twist.analysis.grading import models
from xsarm_twist.analysis.grading.inputs import GradeInputs
from xsarm_twist.analysis.grading.reference import JointTruth
from xsarm_twist.core.lie import ANG, LIN, adjoint
from xsarm_twist.core.model import RobotModel, px100_model

__all__ = ["GT_PITFALLS", "JACOBIAN_PITFALLS", "FACTOR", "FLOOR", "AMBIGUITY_S", "SeriesFit", "Diagnosis",
           "diagnose_output", "decide", "fit_ground_truth", "fit_jacobian"]

GT_PITFALLS = ("quaternion_order", "fixed_dt", "first_sample", "body_twist", "point_velocity", "rows_swapped")
"""The pitfalls that can shape ``/end_eff_vel``."""
JACOBIAN_PITFALLS = ("joint_state_mapping", "commanded_qdot", "shoulder_height", "units_mm", "previous_joint_only",
                     "body_twist", "point_velocity", "rows_swapped")
"""The pitfalls that can shape the Jacobian twist ``/end_eff_vel − /vel_err``."""
#: Sets that describe the same computation or exclude each other: the body twist's linear part is
#: already the point's velocity (in ee coordinates).
INCOMPATIBLE = (frozenset({"body_twist", "point_velocity"}),)
#: Sets in which a pitfall leaves no trace, so that no recording can show it: a body twist or the
#: gripper point's velocity is the same for the course's lower shoulder (the axes above it and the
#: gripper move down together).
MASKED = (frozenset({"shoulder_height", "body_twist"}), frozenset({"shoulder_height", "point_velocity"}))
#: A pitfall is kept only if leaving it out raises the residual at least this many times.
FACTOR = 5.0
#: A set of pitfalls explains a series when its residual is at most this (relative to the RMS twist).
FLOOR = 0.05
#: Samples received this shortly before a message are candidates too [s]: the recorder and the node
#: receive the same message at slightly different moments, and a busy node handles its callbacks late.
AMBIGUITY_S = 0.04
#: The same for joint states [s] (at 100 Hz: up to five candidates).
JOINT_AMBIGUITY_S = 0.04
#: How many index tuples (joint states read by position) are evaluated in every combination.
INDEX_CANDIDATES = 3


def _compatible(S) -> bool:
    return not any(bad <= set(S) for bad in INCOMPATIBLE + MASKED)


def _subsets(names):
    for r in range(len(names) + 1):
        for combo in itertools.combinations(names, r):
            if _compatible(combo):
                yield frozenset(combo)


@dataclass
class SeriesFit:
    """The best model for each pitfall set of one output.

    Attributes:
        output: ``ground_truth`` or ``jacobian``.
        residual: r(S) for every evaluated set S.
        detail: per set, the fitted nuisance and pitfall parameters (form, index tuple, factors).
        choice: per set, the index of the chosen candidate at each message, shape (K,).
        pred: per set, the model's values at each message, shape (K, 6).
        valid: Messages evaluated (finite values, a candidate available), shape (K,).
        scale: (RMS |ω_exact|, RMS |v_exact|) over the evaluated messages.
        exact_candidates: The arm's exact twist at each candidate's instant, shape (K, C, 6).
        aligned_candidates: Each candidate's instant [ns] (stamp clock), shape (K, C): the middle
            of the two poses' stamps, or the joint state's stamp.
        candidates: The ground truth's candidate pose pairs.
    """

    output: str
    residual: dict = field(default_factory=dict)
    detail: dict = field(default_factory=dict)
    choice: dict = field(default_factory=dict)
    pred: dict = field(default_factory=dict)
    valid: np.ndarray | None = None
    scale: tuple[float, float] = (1.0, 1.0)
    exact_candidates: np.ndarray | None = None
    aligned_candidates: np.ndarray | None = None
    candidates: object = None


def _weighted(diff: np.ndarray, scale) -> np.ndarray:
    sw, sv = scale
    return np.sum(diff[..., ANG] ** 2, axis=-1) / sw ** 2 + np.sum(diff[..., LIN] ** 2, axis=-1) / sv ** 2


def _residual_parts(student: np.ndarray, pred: np.ndarray, valid: np.ndarray, scale) -> tuple[float, float]:
    d = (student - pred)[valid]
    if d.shape[0] == 0:
        return float("nan"), float("nan")
    rw = float(np.sqrt(np.mean(np.sum(d[:, ANG] ** 2, axis=1)))) / scale[0]
    rv = float(np.sqrt(np.mean(np.sum(d[:, LIN] ** 2, axis=1)))) / scale[1]
    return rw, rv


def combined(rw: float, rv: float) -> float:
    """r = √(½ (r_ω² + r_v²))."""
    return float(np.sqrt(0.5 * (rw * rw + rv * rv)))


def _best_candidate(student: np.ndarray, cand_pred: np.ndarray, cand_ok: np.ndarray, scale):
    """Per message, the candidate whose prediction is nearest the node's value.

    Args:
        student: (K, 6); cand_pred: (K, C, 6); cand_ok: (K, C) bool.

    Returns:
        (choice (K,), pred (K, 6), ok (K,)).
    """
    err = _weighted(student[:, None, :] - cand_pred, scale)
    err = np.where(cand_ok & np.all(np.isfinite(cand_pred), axis=-1), err, np.inf)
    choice = np.argmin(err, axis=1)
    K = student.shape[0]
    pred = cand_pred[np.arange(K), choice]
    ok = np.isfinite(err[np.arange(K), choice])
    return choice, pred, ok


def _candidates(log_ns: np.ndarray, at_ns: np.ndarray, window_ns: int, cap: int) -> np.ndarray:
    """Per instant, the samples received at or before it: the newest, and those received within
    ``window_ns`` before it (newest first), at most ``cap``; −1 pads. Shape (K, cap)."""
    hi = np.searchsorted(log_ns, at_ns, side="right") - 1  # newest received at or before
    lo_edge = np.searchsorted(log_ns, at_ns - window_ns, side="right") - 1  # newest before the window
    out = np.full((at_ns.shape[0], cap), -1, dtype=np.int64)
    for c in range(cap):
        idx = hi - c
        ok = (idx >= 0) & (idx >= lo_edge)
        out[:, c] = np.where(ok, idx, -1)
    return out


# ------------------------------------------------------------------------------------ ground truth
@dataclass
class _GtCandidates:
    new: np.ndarray  # (K, C) pose index of the newest pose
    old: np.ndarray  # (K, C) pose index of the previous pose (−2: identity, the first sample)
    ok: np.ndarray  # (K, C)


def _gt_candidates(inp: GradeInputs, window_ns: int) -> _GtCandidates:
    logs = inp.poses.log_ns
    r = inp.outputs.gt_log_ns
    K = r.shape[0]
    N = _candidates(logs, r, window_ns, 3)  # (K, 3)
    pairs_new, pairs_old = [], []
    for k in range(K):
        news = [int(i) for i in N[k] if i >= 0]
        # the previous pose: the one of the previous message, or the newest one's predecessor; before
        # the first message the node may have had ticks it did not publish (no pose yet, or skipped)
        olds_prev = [int(i) for i in N[k - 1] if i >= 0] if k > 0 else []
        cand = []
        for i in news:
            extra = [i - 2, i - 3] if k == 0 else []
            for o in dict.fromkeys([*olds_prev, i - 1, *extra, i]):
                if 0 <= o <= i:
                    cand.append((i, o))
        pairs_new.append([c[0] for c in cand])
        pairs_old.append([c[1] for c in cand])
    C = max((len(p) for p in pairs_new), default=0) or 1
    new = np.full((K, C), -1, dtype=np.int64)
    old = np.full((K, C), -1, dtype=np.int64)
    for k in range(K):
        new[k, :len(pairs_new[k])] = pairs_new[k]
        old[k, :len(pairs_old[k])] = pairs_old[k]
    return _GtCandidates(new, old, new >= 0)


def fit_ground_truth(inp: GradeInputs, truth: JointTruth, model: RobotModel | None = None) -> SeriesFit:
    """Evaluate every ground-truth pitfall set (see the module docstring)."""
    model = model or px100_model()
    out = inp.outputs
    student = out.gt
    K = student.shape[0]
    cands = _gt_candidates(inp, int(AMBIGUITY_S * 1e9))
    T_all = {False: inp.poses.T_world_ee, True: models.quaternion_order_poses(inp.poses.T_world_ee)}
    st = inp.poses.stamp_ns
    safe_new = np.where(cands.ok, cands.new, 0)
    safe_old = np.where(cands.ok, cands.old, 0)
    dt_stamp = (st[safe_new] - st[safe_old]) * 1e-9
    aligned = np.where(cands.ok, (st[safe_new] + st[safe_old]) // 2, st[safe_new])
    # the arm's exact twist at each candidate's aligned instant: scale and (later) the error figures
    aligned = np.concatenate([aligned, aligned[:, :1]], axis=1)  # the zero candidate (see below)
    exact = truth.twist(aligned)
    finite = np.all(np.isfinite(student), axis=1)
    fit = SeriesFit("ground_truth")
    V0 = exact[:, 0, :]
    valid_scale = finite & cands.ok[:, 0]
    sw = float(np.sqrt(np.mean(np.sum(V0[valid_scale][:, ANG] ** 2, axis=1)))) if valid_scale.any() else 0.0
    sv = float(np.sqrt(np.mean(np.sum(V0[valid_scale][:, LIN] ** 2, axis=1)))) if valid_scale.any() else 0.0
    fit.scale = (max(sw, 1e-9), max(sv, 1e-9))
    fit.exact_candidates = exact
    fit.aligned_candidates = aligned
    fit.candidates = cands
    eye = np.eye(4)

    # model values for each (quaternion_order, fixed_dt, body, point, form), then swap/first cheap
    base: dict = {}
    for quat, fixed, (body, point), form in itertools.product((False, True), (False, True),
                                                              ((False, False), (True, False), (False, True)),
                                                              models.GT_FORMS):
        T = T_all[quat]
        Tn, To = T[safe_new], T[safe_old]
        dt = np.full(dt_stamp.shape, models.FIXED_DT_S) if fixed else dt_stamp
        V = models.gt_twists(To, Tn, dt, form, body=body, point=point)
        same = cands.new == cands.old
        if fixed:
            V = np.where(same[..., None], 0.0, V)  # (P − P)/0.1 = 0 between two ticks that saw one pose
        ok = cands.ok & (fixed | ~same)
        # the first message against the identity, dt fitted: its value at dt = 1 s
        first = models.gt_twists(eye[None], T[safe_new[0]], np.ones(safe_new.shape[1]), form, body=body, point=point)
        base[(quat, fixed, body, point, form)] = (V, ok, first)

    valid_any = np.zeros(K, dtype=bool)
    for S in _subsets(GT_PITFALLS):
        quat, fixed = "quaternion_order" in S, "fixed_dt" in S
        body, point = "body_twist" in S, "point_velocity" in S
        swapped, first_s = "rows_swapped" in S, "first_sample" in S
        best = None
        for form in models.GT_FORMS:
            V, ok, first = base[(quat, fixed, body, point, form)]
            if swapped:
                V, first = models.swap_rows(V), models.swap_rows(first)
            detail = {"form": form}
            # the first message may come before the node had two poses: a correct node then has
            # nothing to difference, and the arm has not moved yet (an extra candidate, zero)
            V = np.concatenate([V, np.zeros((K, 1, 6))], axis=1)
            ok = np.concatenate([ok, np.zeros((K, 1), dtype=bool)], axis=1)
            ok[0, -1] = not first_s
            if first_s:
                V = V.copy()
                ok = ok.copy()
                if fixed:
                    fv = first / models.FIXED_DT_S
                    detail["first_dt_s"] = models.FIXED_DT_S
                else:
                    # least squares in the weighted norm: the 1/dt that makes the identity step fit
                    w = np.concatenate([np.full(3, 1 / fit.scale[0] ** 2), np.full(3, 1 / fit.scale[1] ** 2)])
                    fc = first[0] if np.all(np.isfinite(first[0])) else np.zeros(6)
                    den = float(np.sum(w * fc * fc))
                    alpha = float(np.sum(w * fc * student[0])) / den if den > 0 and finite[0] else 0.0
                    fv = first * alpha
                    detail["first_dt_s"] = (1.0 / alpha) if alpha != 0 else float("inf")
                V[0, :-1, :] = fv
                ok[0, :] = False
                ok[0, 0] = True
            choice, pred, okk = _best_candidate(np.where(finite[:, None], student, 0.0), V, ok, fit.scale)
            valid = okk & finite
            rw, rv = _residual_parts(student, pred, valid, fit.scale)
            r = combined(rw, rv)
            if best is None or r < best[0]:
                best = (r, detail, choice, pred, valid, rw, rv)
        r, detail, choice, pred, valid, rw, rv = best
        detail.update({"r_angular": rw, "r_linear": rv})
        fit.residual[S] = r
        fit.detail[S] = detail
        fit.choice[S] = choice
        fit.pred[S] = pred
        valid_any |= valid
    fit.valid = valid_any
    return fit


# ------------------------------------------------------------------------------------ Jacobian
def _index_tuples(m: int, n: int, by_name: tuple[int, ...]) -> list[tuple[int, ...]]:
    return [c for c in itertools.combinations(range(m), n) if c != tuple(by_name)]


def _interp_columns(t_ns: np.ndarray, values: np.ndarray, at_ns: np.ndarray) -> np.ndarray:
    """Every column of ``values`` (N, m) linearly interpolated at ``at_ns`` (K,), shape (K, m)."""
    t = (t_ns - t_ns[0]) * 1e-9
    a = (at_ns - t_ns[0]) * 1e-9
    return np.stack([np.interp(a, t, values[:, j]) for j in range(values.shape[1])], axis=-1)


def fit_jacobian(inp: GradeInputs, truth: JointTruth, model: RobotModel | None = None,
                 pose_interval_ns: tuple[np.ndarray, np.ndarray] | None = None) -> SeriesFit:
    """Evaluate every Jacobian-twist pitfall set (see the module docstring).

    Args:
        inp: The session's inputs.
        truth: The arm's joint truth.
        model: The arm's model.
        pose_interval_ns: Per message, the stamps (t_o, t_n) of the two poses its ground truth
            differenced (from :func:`fit_ground_truth`): a node may take q and q̇ at that interval
            (q interpolated at its middle, q̇ over it) instead of from its newest joint state, which
            is one more candidate.
    """
    model = model or px100_model()
    out = inp.outputs
    student = out.jacobian
    K = student.shape[0]
    n = model.n
    js = inp.joints
    window = int(AMBIGUITY_S * 1e9)
    at = out.err_log_ns
    Jc = _candidates(js.log_ns, at, int(JOINT_AMBIGUITY_S * 1e9), 5)  # (K, Cj)
    if len(inp.commands):
        Dc = _candidates(inp.commands.log_ns, at, window, 2)
    else:
        Dc = np.full((K, 1), -1, dtype=np.int64)
    Cd = Dc.shape[1]
    j_ok = Jc >= 0
    jsafe = np.where(j_ok, Jc, 0)
    by_name = tuple(js.columns(model.joint_names))
    m = len(js.names)
    finite = np.all(np.isfinite(student), axis=1)

    # per candidate: the positions (all columns), the reported velocities, the position secant, the instant
    pos, vel = js.position, js.velocity
    prev = np.maximum(jsafe - 1, 0)
    dts = (js.stamp_ns[jsafe] - js.stamp_ns[prev]) * 1e-9
    P = pos[jsafe]  # (K, Cj, m)
    VR = vel[jsafe] if vel is not None else None
    SEC = (pos[jsafe] - pos[prev]) / np.where(dts > 0, dts, np.nan)[..., None]
    INST = js.stamp_ns[jsafe]
    OK = j_ok
    if pose_interval_ns is not None and len(js) >= 2:
        t_o, t_n = (np.asarray(x, dtype=np.int64) for x in pose_interval_ns)
        span_ok = (t_n > t_o) & (t_o >= js.stamp_ns[0]) & (t_n <= js.stamp_ns[-1])
        mid = (t_o + t_n) // 2
        good = np.all(np.isfinite(pos), axis=1)
        st, ps = js.stamp_ns[good], pos[good]
        q_mid = _interp_columns(st, ps, mid)
        sec_mid = (_interp_columns(st, ps, t_n) - _interp_columns(st, ps, t_o)) / \
            np.where(span_ok, (t_n - t_o) * 1e-9, np.nan)[:, None]
        P = np.concatenate([P, q_mid[:, None, :]], axis=1)
        SEC = np.concatenate([SEC, sec_mid[:, None, :]], axis=1)
        if VR is not None:
            vg = np.all(np.isfinite(vel), axis=1)
            v_mid = _interp_columns(js.stamp_ns[vg], vel[vg], mid) if vg.sum() >= 2 else np.full((K, m), np.nan)
            VR = np.concatenate([VR, v_mid[:, None, :]], axis=1)
        INST = np.concatenate([INST, mid[:, None]], axis=1)
        OK = np.concatenate([OK, span_ok[:, None]], axis=1)
    Cj = P.shape[1]
    dts_ok = np.isfinite(SEC).all(axis=-1)

    # the exact twist at each candidate's instant (scale and error figures)
    exact = truth.twist(INST)
    fit = SeriesFit("jacobian")
    ok0 = finite & OK[:, 0]
    V0 = exact[:, 0, :]
    sw = float(np.sqrt(np.mean(np.sum(V0[ok0][:, ANG] ** 2, axis=1)))) if ok0.any() else 0.0
    sv = float(np.sqrt(np.mean(np.sum(V0[ok0][:, LIN] ** 2, axis=1)))) if ok0.any() else 0.0
    fit.scale = (max(sw, 1e-9), max(sv, 1e-9))
    fit.exact_candidates = exact
    fit.aligned_candidates = INST
    fit.candidates = Jc
    Ad_wb = adjoint(inp.T_world_base)
    j_ok = OK
    cmd_ok = Dc >= 0
    cmds = np.where(cmd_ok[..., None], inp.commands.cmd[np.where(cmd_ok, Dc, 0)] if len(inp.commands)
                    else np.zeros((K, Cd, n)), 0.0)  # (K, Cd, n): no command yet = 0

    def qdots(cols, stuck: bool):
        """{name: (qdot (K, Cj, Cd, n), ok (K, Cj, Cd))} of the non-pitfall sources, and the commanded one."""
        res = {}
        if stuck:
            res["measured"] = (np.zeros((K, Cj, Cd, n)), np.broadcast_to(j_ok[:, :, None], (K, Cj, Cd)))
        else:
            if VR is not None:
                v = VR[:, :, list(cols)]
                res["measured"] = (np.broadcast_to(v[:, :, None, :], (K, Cj, Cd, n)),
                                   np.broadcast_to((j_ok & np.all(np.isfinite(v), axis=-1))[:, :, None], (K, Cj, Cd)))
            sec = SEC[:, :, list(cols)]
            res["secant"] = (np.broadcast_to(np.where(np.isfinite(sec), sec, 0.0)[:, :, None, :], (K, Cj, Cd, n)),
                             np.broadcast_to((j_ok & dts_ok)[:, :, None], (K, Cj, Cd)))
        commanded = (np.broadcast_to(cmds[:, None, :, :], (K, Cj, Cd, n)),
                     np.broadcast_to(j_ok[:, :, None], (K, Cj, Cd)))
        return res, commanded

    geometry = {}
    for sh, mm, prevj in itertools.product((False, True), repeat=3):
        S_, M_ = models.screw_axes(model, shoulder_height=sh, units_mm=mm)
        geometry[(sh, mm, prevj)] = (S_, M_)
    stu = np.where(finite[:, None], student, 0.0)
    best: dict = {}
    outputs_all = [(b, p, sw_) for b, p in ((False, False), (True, False), (False, True)) for sw_ in (False, True)]

    def evaluate(kind, cols, geoms, outs, qd_names=None, rank=None):
        if kind == "stuck":
            q = np.zeros((K, Cj, n))
        else:
            q = P[:, :, list(cols)]
        q_ok = np.all(np.isfinite(q), axis=-1)
        qn = np.where(q_ok[..., None], q, 0.0)
        sources, commanded = qdots(cols, kind == "stuck")
        for gkey in geoms:
            S_, M_ = geometry[gkey]
            T_be, J = models.jacobians(S_, M_, qn, previous_only=gkey[2])  # (K, Cj, 4, 4), (K, Cj, 6, n)
            T_we = T_be if gkey[1] else inp.T_world_base @ T_be  # in mm: the node's own FK, not placed
            for qd_name, (qd, qd_ok) in [*sources.items(), ("commanded", commanded)]:
                if qd_names is not None and qd_name not in qd_names:
                    continue
                V = np.swapaxes(J @ np.swapaxes(qd, -1, -2), -1, -2) @ Ad_wb.T  # (K, Cj, Cd, 6)
                ok = (qd_ok & q_ok[:, :, None]).reshape(K, Cj * Cd)
                for body, point, swapped in outs:
                    Vo = models.output_transform(V, T_we[:, :, None, :, :], body, point, swapped).reshape(K, Cj * Cd, 6)
                    if rank is not None:  # scale-free misfit per row block, for choosing index tuples
                        choice, pred, okk = _best_candidate(stu, Vo, ok, fit.scale)
                        v = okk & finite
                        mis = 0.0
                        for blk in (ANG, LIN):
                            a, b = stu[v][:, blk].ravel(), pred[v][:, blk].ravel()
                            den = float(a @ a)
                            bb = float(b @ b)
                            mis += (1.0 - (float(a @ b) ** 2) / (den * bb)) if den > 0 and bb > 0 else 1.0
                        rank[tuple(cols)] = min(rank.get(tuple(cols), np.inf), mis)
                        continue
                    S = set()
                    if kind != "name":
                        S.add("joint_state_mapping")
                    if qd_name == "commanded":
                        S.add("commanded_qdot")
                    for flag, nm in zip(gkey, ("shoulder_height", "units_mm", "previous_joint_only")):
                        if flag:
                            S.add(nm)
                    for flag, nm in ((body, "body_twist"), (point, "point_velocity"), (swapped, "rows_swapped")):
                        if flag:
                            S.add(nm)
                    S = frozenset(S)
                    if not _compatible(S):
                        continue
                    choice, pred, okk = _best_candidate(stu, Vo, ok, fit.scale)
                    valid = okk & finite
                    rw, rv = _residual_parts(student, pred, valid, fit.scale)
                    r = combined(rw, rv)
                    if S not in best or r < best[S][0]:
                        detail = {"q": kind if kind != "index" else f"position{list(cols)}", "qdot": qd_name,
                                  "r_angular": rw, "r_linear": rv}
                        if kind == "index":
                            detail["columns"] = [js.names[c] for c in cols]
                        best[S] = (r, detail, choice // Cd, pred, valid)

    for kind, cols in (("name", by_name), ("stuck", None)):
        evaluate(kind, cols, list(geometry), outputs_all)
    # Joint states read by index: only when what was tried leaves more than FLOOR / FACTOR (then
    # no other reading of q could be the FACTOR× better fit the rule asks for). The columns tried are
    # the few that fit best, scale-free, of every 4-subset of the message's joints.
    if min(r for r, *_ in best.values()) > FLOOR / FACTOR:
        rank: dict = {}
        for cols in _index_tuples(m, n, by_name):
            evaluate("index", cols, [(False, False, False), (False, False, True)],
                     [(False, False, False), (False, False, True)], rank=rank)
        for cols in sorted(rank, key=rank.get)[:INDEX_CANDIDATES]:
            evaluate("index", cols, list(geometry), outputs_all)
    valid_any = np.zeros(K, dtype=bool)
    for S, (r, detail, choice, pred, valid) in best.items():
        fit.residual[S] = r
        fit.detail[S] = detail
        fit.choice[S] = choice
        fit.pred[S] = pred
        valid_any |= valid
    fit.valid = valid_any
    return fit


# ------------------------------------------------------------------------------------ decision
@dataclass
class Diagnosis:
    """The decision for one output.

    Attributes:
        output: ``ground_truth`` or ``jacobian``.
        found: The pitfalls reported, in table order.
        residual_correct: r(∅), the correct model's residual.
        residual_found: r(found).
        best_set: The set with the smallest residual (before pruning).
        best_residual: Its residual.
        without: For each found pitfall h, r(found ∖ {h}).
        explained: r(found) ≤ FLOOR.
        detail: The fitted parameters of the found set's model.
    """

    output: str
    found: tuple[str, ...]
    residual_correct: float
    residual_found: float
    best_set: tuple[str, ...]
    best_residual: float
    without: dict[str, float]
    explained: bool
    detail: dict


def decide(fit: SeriesFit, order=None) -> Diagnosis:
    """Apply the decision rule of the module docstring to one output's fits."""
    order = order or (GT_PITFALLS if fit.output == "ground_truth" else JACOBIAN_PITFALLS)
    res = {S: r for S, r in fit.residual.items() if np.isfinite(r)}
    empty = frozenset()
    if not res:
        return Diagnosis(fit.output, (), float("nan"), float("nan"), (), float("nan"), {}, False, {})
    r0 = res.get(empty, float("nan"))
    # smallest residual; among sets within 2 % of it the smallest set
    r_min = min(res.values())
    S_best = min((S for S, r in res.items() if r <= r_min * 1.02 + 1e-12), key=lambda S: (len(S), res[S]))
    S = set(S_best)
    while S:
        r_S = res[frozenset(S)]
        weakest = None
        for h in S:
            r_wo = res.get(frozenset(S - {h}), float("inf"))
            ratio = r_wo / r_S if r_S > 0 else float("inf")
            if ratio < FACTOR and (weakest is None or ratio < weakest[1]):
                weakest = (h, ratio)
        if weakest is None:
            break
        S.discard(weakest[0])
    r_S = res[frozenset(S)]
    explained = r_S <= FLOOR
    found = tuple(h for h in order if h in S) if explained else ()
    without = {h: res.get(frozenset(S - {h}), float("nan")) for h in found}
    key = frozenset(found) if explained else empty
    return Diagnosis(fit.output, found, r0, res[key], tuple(h for h in order if h in S_best), res[S_best], without,
                     explained and r_S <= FLOOR, dict(fit.detail.get(key, {})))


def pose_intervals(fit: SeriesFit, d: Diagnosis, inp: GradeInputs) -> tuple[np.ndarray, np.ndarray]:
    """Per message, the stamps (t_o, t_n) [ns] of the two poses the ground truth's decided model
    differenced (equal stamps where it had none: the first message, or an unexplained series)."""
    key = frozenset(d.found) if d.explained else frozenset()
    choice = fit.choice[key]
    c = fit.candidates
    K, C = c.new.shape
    cc = np.minimum(choice, C - 1)
    new, old = c.new[np.arange(K), cc], c.old[np.arange(K), cc]
    usable = (choice < C) & (new >= 0) & (old >= 0)
    st = inp.poses.stamp_ns
    t_n = st[np.where(usable, new, 0)]
    t_o = np.where(usable, st[np.where(usable, old, 0)], t_n)
    return t_o, t_n


def diagnose_output(fit: SeriesFit) -> Diagnosis:
    """:func:`decide` with the table order of the output's pitfalls."""
    return decide(fit)
