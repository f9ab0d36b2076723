"""The paper's findings of §V (and issue 22's targets), checked automatically on an evaluation's
results: pass/fail, the numbers, and why.

Every label names exactly the loads its check tests (``fmt_loads`` of the loads it looped
over), and every "why" sentence is made from measured facts of the run (``eval.cells.Diagnostics``:
where the load went, which branch was late, what a full node dropped …) and from the config the
cells ran with (``compute.overflow`` as recorded in each row, ``socp.sensing``, ``socp.objective``),
so that no sentence can contradict either (``tests/test_eval_report.py``)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from edgesched.core.contracts import StageChoice
from edgesched.eval.methods import fmt_load
from edgesched.eval.results import _mean, _overall, aggregate

SHIPPED = ("proposed", "drl-resource")    # the shipped pipeline, with and without the LLM (issue 22)
OURS = ("heuristic-macro",)               # our own variants of the shipped pipeline: not baselines
SERVED_LOAD, SERVED_TARGET = 50.0, 0.78   # issue 22: served-bit share at 50 Mb ≥ 0.78


def fmt_loads(loads: Any) -> str:
    """The loads a check tests, as its label says them: "50 Mb", "45 and 50 Mb", "30, 40, 50 and 60 Mb"."""
    xs = [fmt_load(float(x)) for x in loads]
    if not xs:
        return "no load"
    return (xs[0] if len(xs) == 1 else ", ".join(xs[:-1]) + " and " + xs[-1]) + " Mb"


def _rows_overflow(rows: list[dict[str, Any]], methods: Any, default: str | None) -> str | None:
    """The ``compute.overflow`` the cells of ``methods`` ran with (recorded per row; else ``default``)."""
    seen = {r.get("overflow") for r in rows if r["method"] in methods and r.get("overflow")}
    return seen.pop() if len(seen) == 1 else default


def offload_why(agg: dict, a: str, b: str, load: float, overflow: str | None) -> str:
    """Why LP (``a``) and MADDPG (``b``) offloading differ at ``load``: measured facts only, and
    the overflow rule the cells ran with."""
    keys = ("local_share", "bs_share", "bs_over_capacity_mb", "failed_late_local", "mean_t_local_s", "mean_t_bs_s",
            "mean_delay_s", "success_rate")
    if not all(_mean(agg, m, load, k) is not None for m in (a, b) for k in keys):
        return ""
    va = {k: _mean(agg, a, load, k) for k in keys + ("failed_dropped", "dropped_bs_mb", "dropped_uav_mb")}
    vb = {k: _mean(agg, b, load, k) for k in keys + ("failed_dropped", "dropped_bs_mb", "dropped_uav_mb")}
    L = fmt_load(load)

    def share(v: float | None) -> str:
        return "–" if v is None else f"{v:.1%}"

    def mb(v: float | None) -> str:
        return "–" if v is None else f"{v:.2f}"

    text = (f"At {L} Mb the LP ({a}) puts {va['bs_share']:.1%} of the load on the BS "
            f"({va['bs_over_capacity_mb']:.2f} Mb/slot above f_I Δt / c) and {va['local_share']:.1%} on the vehicles; "
            f"MADDPG ({b}) puts {vb['bs_share']:.1%} on the BS ({vb['bs_over_capacity_mb']:.2f} Mb/slot above) and "
            f"{vb['local_share']:.1%} on the vehicles.  ")
    if overflow == "drop":
        text += (f"With compute.overflow = drop a node takes at most f Δt / c bits per slot and drops the parts beyond "
                 f"(the task fails, counted T_max + Δt): dropped per slot {mb(va['dropped_bs_mb'])} Mb at the BS and "
                 f"{mb(va['dropped_uav_mb'])} Mb at the UAVs (LP), {mb(vb['dropped_bs_mb'])} and "
                 f"{mb(vb['dropped_uav_mb'])} Mb (MADDPG); of the failed tasks {share(va['failed_dropped'])} (LP) and "
                 f"{share(vb['failed_dropped'])} (MADDPG) lost a part that way.  ")
    elif overflow == "queue":
        text += ("With compute.overflow = queue no node drops anything: parts above a node's f Δt / c wait in its "
                 "FIFO queue.  ")
    text += (f"Of the failed tasks {va['failed_late_local']:.1%} (LP) and {vb['failed_late_local']:.1%} (MADDPG) have "
             f"a late local part.  Parts that finish: local after {va['mean_t_local_s']:.2f} s vs "
             f"{vb['mean_t_local_s']:.2f} s, BS after {va['mean_t_bs_s']:.2f} s vs {vb['mean_t_bs_s']:.2f} s; mean "
             f"T_m {va['mean_delay_s']:.3f} s vs {vb['mean_delay_s']:.3f} s, success {va['success_rate']:.3f} vs "
             f"{vb['success_rate']:.3f}.")
    return text


def _method_with_trajectory(methods: dict[str, StageChoice], traj: str) -> str | None:
    return next((m for m, ch in methods.items() if ch.trajectory == traj), None)


def break_even_omega_h(per_slot: list[dict[str, Any]], a: str, b: str, cfg_omega_e: float) -> float | None:
    """ω_h at which methods ``a`` and ``b`` (policies fixed) have the same mean R_t:
    R_t = covered − ω_h Σh − ω_e E_flight, so ω_h* = (Δcovered − ω_e ΔE) / ΔΣh (None if ΔΣh = 0)."""
    def means(m: str) -> tuple[float, float, float] | None:
        ps = [p for p in per_slot if p["method"] == m]
        if not ps:
            return None
        return tuple(float(np.mean([float(p[k]) for p in ps])) for k in ("covered_vehicles", "altitude_sum_m", "e_flight_j"))
    ma, mb = means(a), means(b)
    if ma is None or mb is None or abs(ma[1] - mb[1]) < 1e-9:
        return None
    return (ma[0] - mb[0] - cfg_omega_e * (ma[2] - mb[2])) / (ma[1] - mb[1])


def paper_checks(rows: list[dict[str, Any]], methods: dict[str, StageChoice], loads: list[float],
                 per_slot: list[dict[str, Any]] | None = None, omega_e: float = 0.0,
                 views: list[dict[str, Any]] | None = None,
                 sensing: tuple[float, float] | None = None, cfg: Any = None) -> list[dict[str, Any]]:
    """The paper's qualitative findings (§V) and issue 22's targets as checks: {name, status
    (pass/fail/n/a), detail, why}.  ``cfg``: the config of the run (overflow rule, SOCP sensing
    and objective for the "why" sentences; the rows' own ``overflow`` wins)."""
    agg = aggregate(rows)
    checks: list[dict[str, Any]] = []
    lo, hi = min(loads), max(loads)

    # 1. success falls with load for every method
    if len(loads) >= 2:
        parts, ok = [], True
        for m in methods:
            a, b = _mean(agg, m, lo, "success_rate"), _mean(agg, m, hi, "success_rate")
            seq = [_mean(agg, m, L, "success_rate") for L in loads]
            ups = sum(1 for x, y in zip(seq, seq[1:]) if y > x + 1e-12)
            ok &= b < a
            parts.append(f"{m}: {a:.3f} → {b:.3f} ({ups} rise(s) between neighbouring loads)")
        checks.append({"name": f"success rate falls with load ({fmt_load(lo)} → {fmt_load(hi)} Mb) for every method",
                       "status": "pass" if ok else "fail", "detail": "; ".join(parts)})

    # 2. LP offloading beats MADDPG offloading in delay and success
    pairs = [(a, b) for b, cb in methods.items() if cb.offload == "maddpg"
             for a, ca in methods.items() if ca == dataclasses.replace(cb, offload="lp")]
    if pairs:
        parts, ok = [], True
        for a, b in pairs:
            for L in loads:
                da, db = _mean(agg, a, L, "mean_delay_s"), _mean(agg, b, L, "mean_delay_s")
                sa, sb = _mean(agg, a, L, "success_rate"), _mean(agg, b, L, "success_rate")
                ok &= (da < db) and (sa > sb)
                parts.append(f"{fmt_load(L)} Mb {a} vs {b}: delay {da:.3f} vs {db:.3f} s, success {sa:.3f} vs {sb:.3f}")
        a, b = pairs[0]
        overflow = _rows_overflow(rows, (a, b), cfg.compute.overflow if cfg is not None else None)
        why = offload_why(agg, a, b, hi, overflow)
        checks.append({"name": f"LP offloading beats MADDPG offloading in delay and success at {fmt_loads(loads)}",
                       "status": "pass" if ok else "fail", "detail": "; ".join(parts), "why": why})
        if len(loads) >= 2:
            parts, ok = [], True
            for a, b in pairs:
                da = _mean(agg, a, lo, "success_rate") - _mean(agg, a, hi, "success_rate")
                db = _mean(agg, b, lo, "success_rate") - _mean(agg, b, hi, "success_rate")
                ok &= db > da
                parts.append(f"{b} falls by {db:.3f}, {a} by {da:.3f}")
            checks.append({"name": f"MADDPG's success rate falls faster with load than LP's ({fmt_load(lo)} → "
                                   f"{fmt_load(hi)} Mb)", "status": "pass" if ok else "fail", "detail": "; ".join(parts)})
    else:
        checks.append({"name": "LP offloading beats MADDPG offloading in delay and success", "status": "n/a",
                       "detail": "needs a maddpg method and the same stages with lp (drl-resource & maddpg-task, "
                                 "madqn-traj & full-madrl)"})

    # 3. socp beats madqn on R_t; the gap narrows at fixed altitude
    ms, mq = _method_with_trajectory(methods, "socp"), _method_with_trajectory(methods, "madqn")
    if ms and mq:
        rs, rq = _overall(rows, ms, "coverage_metric"), _overall(rows, mq, "coverage_metric")
        gap = rs - rq
        detail = f"mean R_t socp {rs:.3f} vs madqn {rq:.3f} (gap {gap:+.3f})"
        if per_slot:
            cs = {m: [p for p in per_slot if p["method"] == m] for m in (ms, mq)}
            cov = {m: float(np.mean([float(p["covered_vehicles"]) for p in v])) for m, v in cs.items()}
            alt = {m: float(np.mean([float(p["altitude_sum_m"]) for p in v])) for m, v in cs.items()}
            detail += (f"; covered vehicles {cov[ms]:.1f} vs {cov[mq]:.1f}, Σ altitude {alt[ms]:.0f} vs {alt[mq]:.0f} m")
            be = break_even_omega_h(per_slot, mq, ms, omega_e)
            if be is not None:
                detail += f"; the two R_t are equal at ω_h = {be:.4f} /m (policies fixed)"
        why = ""
        if per_slot:
            obj = getattr(getattr(cfg, "socp", None), "objective", None)
            why = (f"Mean over the slots: MADQN keeps the fleet at Σh = {alt[mq]:.0f} m and covers {cov[mq]:.1f} "
                   f"vehicles, the SOCP {alt[ms]:.0f} m and {cov[ms]:.1f}.  R_t = covered − ω_h Σh − ω_e E_flight; the "
                   f"SOCP optimises its own objective (eq. local_opt{f', socp.objective = {obj}' if obj else ''}), "
                   f"not R_t.")
            if be is not None:
                why += f"  With the policies fixed, the two R_t would be equal at ω_h = {be:.4f} /m."
            local = getattr(getattr(cfg, "socp", None), "sensing", "local") == "local"
            if sensing is not None and local:
                s_r, theta = sensing
                z_see = s_r / np.tan(np.radians(theta))
                why += (f"  With socp.sensing = local its problem holds only the vehicles within s_r = {s_r:g} m, so "
                        f"above z = s_r / tan θ_max = {z_see:.1f} m its disc outgrows what it senses.")
        checks.append({"name": f"SOCP beats MADQN on R_t (mean over {fmt_loads(loads)})",
                       "status": "pass" if gap > 0 else "fail", "detail": detail, "why": why})
        fs, fq = _method_with_trajectory(methods, "socp-fixed-alt"), _method_with_trajectory(methods, "madqn-fixed-alt")
        if fs and fq:
            rfs, rfq = _overall(rows, fs, "coverage_metric"), _overall(rows, fq, "coverage_metric")
            gf = rfs - rfq
            checks.append({"name": f"the SOCP–MADQN R_t gap narrows at fixed altitude (mean over {fmt_loads(loads)})",
                           "status": "pass" if abs(gf) < abs(gap) else "fail",
                           "detail": f"fixed altitude: socp {rfs:.3f} vs madqn {rfq:.3f} (gap {gf:+.3f}) "
                                     f"vs variable altitude gap {gap:+.3f} (|gap| compared)"})
        else:
            checks.append({"name": "the SOCP–MADQN R_t gap narrows at fixed altitude", "status": "n/a",
                           "detail": "needs socp-fixed-alt and madqn-fixed-alt"})
    else:
        checks.append({"name": "SOCP beats MADQN on R_t", "status": "n/a", "detail": "needs a socp and a madqn method"})

    # 4. Proposed has the highest success rate at 45–50 Mb
    high = [L for L in loads if L >= 45.0]
    if "proposed" in methods and len(methods) > 1 and high:
        parts, ok = [], True
        for L in high:
            p = _mean(agg, "proposed", L, "success_rate")
            best_other = max((_mean(agg, m, L, "success_rate"), m) for m in methods if m != "proposed")
            ok &= p >= best_other[0]
            parts.append(f"{fmt_load(L)} Mb: proposed {p:.4f}, best other {best_other[1]} {best_other[0]:.4f}")
        calls = sum(float(r.get("macro_calls", 0)) for r in rows if r["method"] == "proposed")
        kept = sum(float(r.get("macro_kept", 0)) for r in rows if r["method"] == "proposed")
        slots_run = sum(float(r.get("slots", 0)) for r in rows if r["method"] == "proposed")
        why = (f"The LLM was called in {calls:.0f} of {slots_run:.0f} slots and its adjusted allocation was kept "
               f"(lower executed objective than without it) in {kept:.0f}.")
        if "drl-resource" in methods:
            diffs = [(_mean(agg, "proposed", L, "success_rate") or 0) - (_mean(agg, "drl-resource", L, "success_rate") or 0)
                     for L in loads]
            why += f"  Proposed − DRL-Resource success: {', '.join(f'{d:+.4f}' for d in diffs)} over the loads."
        checks.append({"name": f"Proposed has the highest success rate at {fmt_loads(high)}",
                       "status": "pass" if ok else "fail", "detail": "; ".join(parts), "why": why})
    else:
        checks.append({"name": "Proposed has the highest success rate at the loads ≥ 45 Mb", "status": "n/a",
                       "detail": "needs proposed, another method and a load >= 45 Mb"})

    # 4b. the LLM earns its place: llm ≥ heuristic ≥ none on objective (lower is better) at every
    #     load, and llm − none ≥ +0.5 points of success at 50 Mb (issue 14)
    trio = ("proposed", "heuristic-macro", "drl-resource")
    if all(m in methods for m in trio):
        parts, ok, tested = [], True, []
        for L in loads:
            o = [_mean(agg, m, L, "objective") for m in trio]
            if None in o:
                continue
            tested.append(L)
            ok &= o[0] <= o[1] + 1e-9 and o[1] <= o[2] + 1e-9
            parts.append(f"{fmt_load(L)} Mb: {o[0]:.3f} / {o[1]:.3f} / {o[2]:.3f}")
        checks.append({"name": f"LLM ≥ heuristic ≥ no macro-adjustment on objective at {fmt_loads(tested)}",
                       "status": "pass" if ok and parts else "n/a" if not parts else "fail",
                       "detail": "objective proposed / heuristic-macro / drl-resource: " + "; ".join(parts)})
        if 50.0 in [float(x) for x in loads]:
            d = (_mean(agg, "proposed", 50.0, "success_rate") or 0) - (_mean(agg, "drl-resource", 50.0, "success_rate") or 0)
            checks.append({"name": "LLM − no macro-adjustment ≥ +0.5 points of success at 50 Mb",
                           "status": "pass" if d >= 0.005 else "fail", "detail": f"50 Mb: {100 * d:+.2f} points"})

    # 6. issue 22: the shipped pipeline is best in its own box; learned resources earn their place;
    #    served-bit share; and the upper bound is above every cell
    shipped = [m for m in SHIPPED if m in methods]
    others = [m for m in methods if m not in SHIPPED and m not in OURS]
    if shipped and others:
        parts, ok, tested = [], True, []
        for L in loads:
            so = [(_mean(agg, m, L, "success_rate"), _mean(agg, m, L, "objective"), m) for m in others]
            so = [x for x in so if x[0] is not None and x[1] is not None]
            if not so:
                continue
            tested.append(L)
            best_s, best_o = max(so, key=lambda x: x[0]), min(so, key=lambda x: x[1])
            for m in shipped:
                sm, om = _mean(agg, m, L, "success_rate"), _mean(agg, m, L, "objective")
                if sm is None or om is None:
                    continue
                good = sm >= best_s[0] and om <= best_o[1]
                ok &= good
                parts.append(f"{'' if good else 'NOT MET: '}{fmt_load(L)} Mb {m}: success {sm:.4f} (best other {best_s[2]} {best_s[0]:.4f}), "
                             f"objective {om:.3f} (best other {best_o[2]} {best_o[1]:.3f})")
        checks.append({"name": f"{' and '.join(shipped)}: highest success and lowest objective at {fmt_loads(tested)} "
                               f"against every baseline run (every other method but {', '.join(OURS)}, our own variant)",
                       "status": "pass" if ok and parts else "n/a" if not parts else "fail",
                       "detail": "; ".join(parts) or "no load with both", "others": others})
    pairs_u = [(a, b) for a, ca in methods.items() if ca.resources == "ddpg"
               for b, cb in methods.items() if cb == dataclasses.replace(ca, resources="uniform")]
    if pairs_u:
        parts, ok, tested = [], True, []
        for L in loads:
            for a, b in pairs_u:
                v = [_mean(agg, m, L, k) for m in (a, b) for k in ("success_rate", "objective")]
                if None in v:
                    continue
                if L not in tested:
                    tested.append(L)
                ok &= v[0] >= v[2] and v[1] <= v[3]
                parts.append(f"{fmt_load(L)} Mb {a} vs {b}: success {v[0]:.4f} vs {v[2]:.4f}, objective {v[1]:.3f} "
                             f"vs {v[3]:.3f}")
        checks.append({"name": f"DDPG ≥ uniform resources on success and objective at {fmt_loads(tested)}",
                       "status": "pass" if ok and parts else "n/a" if not parts else "fail",
                       "detail": "; ".join(parts)})
    if SERVED_LOAD in [float(x) for x in loads]:
        m = next((x for x in SHIPPED if x in methods), None)
        v = _mean(agg, m, SERVED_LOAD, "served_bit_share") if m else None
        if v is not None:
            checks.append({"name": f"served-bit share of {m} at {fmt_load(SERVED_LOAD)} Mb ≥ {SERVED_TARGET:g}",
                           "status": "pass" if v >= SERVED_TARGET else "fail",
                           "detail": f"{fmt_load(SERVED_LOAD)} Mb: {v:.4f}"})
    with_bound = [r for r in rows if r.get("bound_success_rate") is not None]
    if with_bound:
        def below(r: dict[str, Any]) -> bool:
            gs, gb = r.get("guided_success_rate"), r.get("guided_served_bit_share")
            return (r["bound_success_rate"] < max(r["success_rate"], gs if gs is not None else 0.0) - 1e-12
                    or r["bound_served_bit_share"] < max(r["served_bit_share"], gb if gb is not None else 0.0) - 1e-12)
        bad = [r for r in with_bound if below(r)]
        tested = sorted({float(r["load_mb"]) for r in with_bound})
        checks.append({"name": f"the upper bound is at or above every cell (method × seed) and its bound-guided "
                               f"schedule at {fmt_loads(tested)}",
                       "status": "fail" if bad else "pass",
                       "detail": (f"{len(with_bound)} cells; below in " + ", ".join(
                           f"{r['method']} {fmt_load(float(r['load_mb']))} Mb seed {r['seed']}" for r in bad[:5]))
                       if bad else f"{len(with_bound)} cells, success and served-bit share"})

    # 5. single-slot views (Figs. AoIOver / DistOver): delay emphasis fills the BS, energy
    #    emphasis moves load from the BS to the UAVs
    if views and len(views) >= 2:
        lo_w, hi_w = min(views, key=lambda v: v["omega2"]), max(views, key=lambda v: v["omega2"])
        bs_lo, bs_hi = lo_w["load_bs_mb"], hi_w["load_bs_mb"]
        u_lo, u_hi = sum(lo_w["load_uav_mb"]), sum(hi_w["load_uav_mb"])
        ok = bs_hi < bs_lo and u_hi > u_lo
        checks.append({"name": f"energy emphasis (ω2 = {hi_w['omega2']:g}) moves load from the BS to the UAVs "
                               f"(vs ω2 = {lo_w['omega2']:g}, one slot at {lo_w['load_mb']:g} Mb)",
                       "status": "pass" if ok else "fail",
                       "detail": f"BS {bs_lo:.2f} → {bs_hi:.2f} Mb (capacity {lo_w['cap_bs_mb']:g}), UAVs {u_lo:.2f} → "
                                 f"{u_hi:.2f} Mb, local {lo_w['load_local_mb']:.2f} → {hi_w['load_local_mb']:.2f} Mb"})
    return checks

