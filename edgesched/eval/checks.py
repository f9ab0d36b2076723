"""The paper's findings of §V, checked automatically on an evaluation's results (pass/fail,
the numbers, and why)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from edgesched.core.contracts import StageChoice
from edgesched.eval.methods import fmt_load
from edgesched.eval.results import _mean, _overall, aggregate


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
                 sensing: tuple[float, float] | None = None) -> list[dict[str, Any]]:
    """The paper's qualitative findings (§V) as checks: {name, status (pass/fail/n/a), detail}."""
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
        why = ""
        a, b = pairs[0]
        keys = ("local_share", "bs_share", "bs_over_capacity_mb", "failed_late_local", "mean_t_local_s", "mean_t_bs_s")
        if all(_mean(agg, a, hi, k) is not None for k in keys):
            va = {k: _mean(agg, a, hi, k) for k in keys}
            vb = {k: _mean(agg, b, hi, k) for k in keys}
            why = (f"At {fmt_load(hi)} Mb the LP ({a}) keeps the BS within its capacity (eqs. 25–26; "
                   f"{va['bs_share']:.1%} of the load, {va['bs_over_capacity_mb']:.2f} Mb/slot over) and leaves "
                   f"{va['local_share']:.1%} to the 0.5 GHz vehicle CPUs: local parts finish after "
                   f"{va['mean_t_local_s']:.2f} s on average, BS parts after {va['mean_t_bs_s']:.2f} s.  MADDPG ({b}) "
                   f"ignores the capacities as in the paper ({vb['bs_share']:.1%} at the BS, "
                   f"{vb['bs_over_capacity_mb']:.2f} Mb/slot over), but in the FIFO execution the excess is only "
                   f"queued, not lost: BS parts finish after {vb['mean_t_bs_s']:.2f} s, local parts after "
                   f"{vb['mean_t_local_s']:.2f} s ({vb['local_share']:.1%} local), so T_m = max of the branches is "
                   f"shorter.  Late local parts cause {va['failed_late_local']:.1%} (LP) and "
                   f"{vb['failed_late_local']:.1%} (MADDPG) of the failures.")
        checks.append({"name": "LP offloading beats MADDPG offloading in delay and success (every load)",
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
            why = (f"MADQN is trained on R_t itself and keeps the fleet at Σh = {alt[mq]:.0f} m (SOCP {alt[ms]:.0f} m): "
                   f"with ω_h the altitude costs little against the disc area it buys (R = z tan θ_max).  The SOCP "
                   f"minimises its own objective (eq. local_opt: load-weighted coverage of the vehicles sensed within "
                   f"s_r, altitude and energy terms), not R_t.")
            if sensing is not None:
                s_r, theta = sensing
                z_see = s_r / np.tan(np.radians(theta))
                why += (f"  Its problem holds only the vehicles within s_r = {s_r:g} m, so above z = s_r / tan θ_max = "
                        f"{z_see:.1f} m its disc outgrows what it senses and climbing gains nothing in its objective "
                        f"(benchmarks/trajectory_pipeline.py --set uav.sensing_range_m=… measures the effect).")
        checks.append({"name": "SOCP beats MADQN on R_t", "status": "pass" if gap > 0 else "fail", "detail": detail,
                       "why": why})
        fs, fq = _method_with_trajectory(methods, "socp-fixed-alt"), _method_with_trajectory(methods, "madqn-fixed-alt")
        if fs and fq:
            rfs, rfq = _overall(rows, fs, "coverage_metric"), _overall(rows, fq, "coverage_metric")
            gf = rfs - rfq
            checks.append({"name": "the SOCP–MADQN R_t gap narrows at fixed altitude",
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
        checks.append({"name": "Proposed has the highest success rate at 45–50 Mb", "status": "pass" if ok else "fail",
                       "detail": "; ".join(parts), "why": why})
    else:
        checks.append({"name": "Proposed has the highest success rate at 45–50 Mb", "status": "n/a",
                       "detail": "needs proposed, another method and a load >= 45 Mb"})

    # 4b. the LLM earns its place: llm ≥ heuristic ≥ none on objective (lower is better) at every
    #     load, and llm − none ≥ +0.5 points of success at 50 Mb (issue 14)
    trio = ("proposed", "heuristic-macro", "drl-resource")
    if all(m in methods for m in trio):
        parts, ok = [], True
        for L in loads:
            o = [_mean(agg, m, L, "objective") for m in trio]
            if None in o:
                continue
            ok &= o[0] <= o[1] + 1e-9 and o[1] <= o[2] + 1e-9
            parts.append(f"{fmt_load(L)} Mb: {o[0]:.3f} / {o[1]:.3f} / {o[2]:.3f}")
        checks.append({"name": "LLM ≥ heuristic ≥ no macro-adjustment on objective at every load",
                       "status": "pass" if ok and parts else "n/a" if not parts else "fail",
                       "detail": "objective proposed / heuristic-macro / drl-resource: " + "; ".join(parts)})
        if 50.0 in [float(x) for x in loads]:
            d = (_mean(agg, "proposed", 50.0, "success_rate") or 0) - (_mean(agg, "drl-resource", 50.0, "success_rate") or 0)
            checks.append({"name": "LLM − no macro-adjustment ≥ +0.5 points of success at 50 Mb",
                           "status": "pass" if d >= 0.005 else "fail", "detail": f"{100 * d:+.2f} points"})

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

