"""Run summary: the paper's metrics and stage latencies, aggregated over slots.

Keys (an interface other tools read): ``slots, vehicles`` (most in a slot), ``vehicles_min,
vehicles_mean, uavs, success_rate, mean_delay_s,
mean_normalized_delay, energy_j: {flight, compute, comm}, objective, coverage_metric,
latency_ms: {<stage>: {p50, p99}, slot: {p50, p99}}, input_errors`` plus
``input_errors_by_kind, trajectory_fallbacks, checker, stages, seed, config_hash``, and
``min_alloc_share, accepted_by_kind, lp_prediction_error{p50, p99, max, within_1pct, n}``, and
``lp_milp{runs, timeouts, gap_max}`` when the offloading MILP ran.

Rates are over tasks (size > 0) of all slots; energy and objective are means per slot.

Bounded memory: nothing is kept per slot.  Counts and sums are exact (sums compensated,
Neumaier), and each quantile series is a :class:`QuantileSketch` of fixed size: exact
(numpy's linear interpolation) up to ``EXACT_N`` = 1024 values, then a deterministic
log-bucket sketch (DDSketch's mapping) whose p50 / p99 are within ``RELATIVE_ACCURACY`` = 1 %
of a value of the right rank (relative error; min and max stay exact), with at most
``MAX_BUCKETS`` buckets per sign (values below 1e-9 count as 0; a value beyond the range
collapses into the end bucket).  So the summary of a day-long ``serve`` costs the same
memory as that of ten slots.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any, Iterable

import numpy as np

EXACT_N = 1024
RELATIVE_ACCURACY = 0.01
MAX_BUCKETS = 4096
_ZERO = 1e-9


class QuantileSketch:
    """Streaming quantiles of fixed size (see the module docstring); ``add``/``extend``,
    ``quantile(q)``, ``percentiles()`` → ``{"p50", "p99", "n"}``."""

    def __init__(self, exact_n: int = EXACT_N, alpha: float = RELATIVE_ACCURACY) -> None:
        self.exact_n = int(exact_n)
        self.gamma = (1.0 + alpha) / (1.0 - alpha)
        self._lg = math.log(self.gamma)
        self._k_lo = int(math.ceil(math.log(_ZERO) / self._lg))
        self._k_hi = self._k_lo + MAX_BUCKETS - 1
        self.n = 0
        self.lo = math.inf
        self.hi = -math.inf
        self._exact: list[float] | None = []
        self._pos: Counter[int] = Counter()
        self._neg: Counter[int] = Counter()
        self._zeros = 0

    def _key(self, x: float) -> int:
        return min(max(int(math.ceil(math.log(x) / self._lg)), self._k_lo), self._k_hi)

    def _bucket(self, x: float) -> None:
        if abs(x) < _ZERO:
            self._zeros += 1
        elif x > 0:
            self._pos[self._key(x)] += 1
        else:
            self._neg[self._key(-x)] += 1

    def add(self, x: float) -> None:
        x = float(x)
        if not math.isfinite(x):
            return
        self.n += 1
        self.lo, self.hi = min(self.lo, x), max(self.hi, x)
        if self._exact is not None:
            self._exact.append(x)
            if len(self._exact) > self.exact_n:
                for v in self._exact:
                    self._bucket(v)
                self._exact = None
        else:
            self._bucket(x)

    def extend(self, xs: Iterable[float]) -> None:
        for x in xs:
            self.add(x)

    def _value(self, k: int) -> float:
        return 2.0 * self.gamma ** k / (self.gamma + 1.0)

    def quantile(self, q: float) -> float:
        if self.n == 0:
            return 0.0
        if self._exact is not None:
            return float(np.percentile(np.asarray(self._exact, float), 100.0 * q))
        rank = q * (self.n - 1)
        seen = 0
        for k in sorted(self._neg, reverse=True):          # most negative first
            seen += self._neg[k]
            if seen > rank:
                return min(max(-self._value(k), self.lo), self.hi)
        seen += self._zeros
        if seen > rank:
            return 0.0
        for k in sorted(self._pos):
            seen += self._pos[k]
            if seen > rank:
                return min(max(self._value(k), self.lo), self.hi)
        return self.hi

    def percentiles(self) -> dict[str, float]:
        if self.n == 0:
            return {"p50": 0.0, "p99": 0.0, "n": 0}
        return {"p50": self.quantile(0.5), "p99": self.quantile(0.99), "n": int(self.n)}

    def size(self) -> int:
        """Values or buckets held (bounded by max(EXACT_N, 2 MAX_BUCKETS + 1))."""
        return len(self._exact) if self._exact is not None else len(self._pos) + len(self._neg) + 1


class Sum:
    """Neumaier-compensated running sum."""

    __slots__ = ("s", "c")

    def __init__(self) -> None:
        self.s = 0.0
        self.c = 0.0

    def add(self, x: float) -> None:
        x = float(x)
        t = self.s + x
        if abs(self.s) >= abs(x):
            self.c += (self.s - t) + x
        else:
            self.c += (x - t) + self.s
        self.s = t

    @property
    def value(self) -> float:
        return self.s + self.c


def percentiles(xs: Iterable[float]) -> dict[str, float]:
    sk = QuantileSketch()
    sk.extend(xs)
    return sk.percentiles()


_MEANS = ("objective", "objective_without_macro", "coverage_metric", "covered_vehicles", "double_covered")


def task_rates(ms: list[dict[str, Any]]) -> dict[str, Any]:
    """``tasks``, ``success_rate`` (tasks completed by their deadline / tasks, over every task of
    every slot, size > 0) and ``served_bit_share`` (Mb of those tasks / Mb offered) of per-slot
    records with ``tasks``, ``successes``, ``served_mb``, ``offered_mb``: the one definition the
    run summary, ``edgesched eval`` and ``edgesched bound`` share."""
    tasks = sum(m["tasks"] for m in ms)
    offered = sum(m.get("offered_mb", 0.0) for m in ms)
    return {"tasks": tasks, "success_rate": sum(m["successes"] for m in ms) / tasks if tasks else 0.0,
            "served_bit_share": sum(m.get("served_mb", 0.0) for m in ms) / offered if offered else 0.0}


class Summary:
    """Aggregates the slots' metrics as they come (fixed memory; see the module docstring)."""

    def __init__(self) -> None:
        self.errors: Counter[str] = Counter()
        self.error_lines: list[str] = []
        self.vehicles = 0
        self.vehicles_min: int | None = None
        self.vehicles_sum = 0
        self.uavs = 0
        self.extra: dict[str, Any] = {}
        self.slots = 0
        self.tasks = 0
        self.successes = 0
        self._sums: dict[str, Sum] = {k: Sum() for k in ("delay", "norm", "served_mb", "offered_mb", "flight",
                                                           "compute", "comm", *_MEANS)}
        self._counts: Counter[str] = Counter()
        self.decided_by: Counter[str] = Counter()
        self.kept_by: Counter[str] = Counter()
        self.checker_by_reason: Counter[str] = Counter()
        self.accepted_by_kind: Counter[str] = Counter()
        self.lat: dict[str, QuantileSketch] = {}
        self.lp_err = QuantileSketch()
        self.lp_err_max = 0.0
        self.lp_err_within = 0
        self.lp_milp_gap_max: float | None = None

    def _sketch(self, key: str) -> QuantileSketch:
        sk = self.lat.get(key)
        if sk is None:
            sk = self.lat[key] = QuantileSketch()
        return sk

    def add_slot(self, m: dict[str, Any], n_vehicles: int, n_uavs: int) -> None:
        n_vehicles = int(n_vehicles)
        self.slots += 1
        self.vehicles = max(self.vehicles, n_vehicles)
        self.vehicles_min = n_vehicles if self.vehicles_min is None else min(self.vehicles_min, n_vehicles)
        self.vehicles_sum += n_vehicles
        self.uavs = max(self.uavs, n_uavs)
        self.tasks += int(m["tasks"])
        self.successes += int(m["successes"])
        sums = self._sums
        sums["delay"].add(m["mean_delay_s"] * m["tasks"])
        sums["norm"].add(m["normalized_delay"])
        sums["served_mb"].add(m.get("served_mb", 0.0))
        sums["offered_mb"].add(m.get("offered_mb", 0.0))
        for k in ("flight", "compute", "comm"):
            sums[k].add(m["energy_j"][k])
        for k in _MEANS:
            sums[k].add(m[k])
        c = self._counts
        c["trajectory_fallbacks"] += int(m.get("trajectory_fallbacks", 0))
        c["trajectory_masked"] += int(m.get("trajectory_masked", 0))
        c["macro_calls"] += int(bool(m.get("macro_called")))
        c["macro_kept"] += int(bool(m.get("macro_kept")))
        by = str(m.get("macro_decided_by", "none"))
        self.decided_by[by] += 1
        if m.get("macro_kept"):
            self.kept_by[by] += 1
        ch = m.get("checker", {})
        c["checker_accepted"] += ch.get("accepted", 0)
        c["checker_rejected"] += ch.get("rejected", 0)
        self.checker_by_reason.update(ch.get("by_reason", {}))
        for k, v in m["latency_ms"].items():
            if k == "trajectory":
                self._sketch("trajectory_stage").add(v)
            elif k == "lp":
                self._sketch("lp_stage").add(v)
            elif k == "macro" or k.startswith("macro."):
                if m.get("macro_called"):            # the slots where the macro stage decided
                    self._sketch(k).add(v)
            else:
                self._sketch(k).add(v)
        self._sketch("trajectory").extend(m.get("trajectory_solve_ms", []))
        self._sketch("lp").extend(m.get("lp_solve_ms", []))
        c["given_up"] += int(m.get("given_up", 0))
        kept = m.get("resources_kept")
        if kept in ("actor", "uniform"):     # resources.guard compared the actor with the uniform mapping
            c["guard_slots"] += 1
            c["guard_uniform"] += int(kept == "uniform")
        tkept = m.get("trajectory_kept")
        if tkept in ("socp", "up", "down"):     # socp.guard compared the SOCP's plan with its alternative
            c["trajectory_guard_slots"] += 1
            c["trajectory_guard_kept"] += int(tkept != "socp")
        c["trajectory_guard_unsafe"] += int(m.get("trajectory_guard_unsafe", 0))
        if "lp_milp" in m:                  # the offloading stage's MILP (lp.admission = milp | both)
            x = m["lp_milp"]
            c["lp_milp_runs"] += 1
            c["lp_milp_timeouts"] += int(bool(x.get("timeout")))
            if x.get("gap") is not None:
                self.lp_milp_gap_max = max(self.lp_milp_gap_max if self.lp_milp_gap_max is not None else -math.inf,
                                           float(x["gap"]))
        c["links_held"] += int(m.get("links_held", 0))
        c["links_min_alloc"] += int(m.get("links_min_alloc", 0))
        self.accepted_by_kind.update(m.get("accepted_by_kind", {}))
        if "lp_objective_pred" in m:
            err = abs(m["lp_objective_pred"] - m["objective"]) / max(abs(m["objective"]), 1e-9)
            self.lp_err.add(err)
            self.lp_err_max = max(self.lp_err_max, float(err))
            self.lp_err_within += int(err <= 0.01)

    def add_error(self, kind: str, line: str) -> None:
        self.errors[kind] += 1
        if len(self.error_lines) < 1000:
            self.error_lines.append(line)

    def result(self) -> dict[str, Any]:
        n, tasks, sums, c = self.slots, self.tasks, self._sums, self._counts

        def mean(key: str) -> float:
            return sums[key].value / n if n else 0.0

        lat = dict(self.lat)
        lat.setdefault("macro", QuantileSketch())
        if n:
            lat.setdefault("trajectory", QuantileSketch())
            lat.setdefault("lp", QuantileSketch())
        offered = sums["offered_mb"].value
        out = {
            "slots": n,
            "vehicles": self.vehicles,
            "vehicles_min": self.vehicles_min or 0,
            "vehicles_mean": self.vehicles_sum / n if n else 0.0,
            "uavs": self.uavs,
            "tasks": tasks,
            "success_rate": self.successes / tasks if tasks else 0.0,
            "served_bit_share": sums["served_mb"].value / offered if offered else 0.0,
            # tasks given up by the offloading stage (lp.objective = deadline): over the run, and their share of tasks
            "given_up": int(c["given_up"]),
            "given_up_share": c["given_up"] / tasks if tasks else 0.0,
            # resources.guard: slots compared, and those where the uniform mapping was kept over the actor's
            "guard_slots": int(c["guard_slots"]),
            "guard_uniform": int(c["guard_uniform"]),
            # socp.guard: slots where the SOCP's plan was compared with an alternative, those where an
            # alternative (up / down) was kept, and the alternatives that failed the safety check
            "trajectory_guard_slots": int(c["trajectory_guard_slots"]),
            "trajectory_guard_kept": int(c["trajectory_guard_kept"]),
            "trajectory_guard_unsafe": int(c["trajectory_guard_unsafe"]),
            "mean_delay_s": sums["delay"].value / tasks if tasks else 0.0,
            "mean_normalized_delay": sums["norm"].value / tasks if tasks else 0.0,
            "energy_j": {k: mean(k) for k in ("flight", "compute", "comm")},
            "objective": mean("objective"),
            "objective_without_macro": mean("objective_without_macro"),
            "coverage_metric": mean("coverage_metric"),
            "covered_vehicles": mean("covered_vehicles"),
            "double_covered": mean("double_covered"),
            "trajectory_fallbacks": int(c["trajectory_fallbacks"]),
            "trajectory_masked": int(c["trajectory_masked"]),
            "macro_calls": int(c["macro_calls"]),
            "macro_kept": int(c["macro_kept"]),
            # who decided each slot's adjustment, and whose adjustments were kept
            "macro_decided_by": dict(sorted(self.decided_by.items())),
            "macro_kept_by": dict(sorted(self.kept_by.items())),
            "checker": {"accepted": int(c["checker_accepted"]), "rejected": int(c["checker_rejected"]),
                        "by_reason": dict(sorted(self.checker_by_reason.items()))},
            "latency_ms": {k: v.percentiles() for k, v in sorted(lat.items())},
            "input_errors": int(sum(self.errors.values())),
            "input_errors_by_kind": dict(sorted(self.errors.items())),
        }
        held = c["links_held"]
        out["min_alloc_share"] = (c["links_min_alloc"] / held) if held else 0.0
        out["accepted_by_kind"] = dict(sorted(self.accepted_by_kind.items()))
        if self.lp_err.n:
            out["lp_prediction_error"] = {"p50": self.lp_err.quantile(0.5), "p99": self.lp_err.quantile(0.99),
                                          "max": self.lp_err_max, "within_1pct": self.lp_err_within / self.lp_err.n,
                                          "n": int(self.lp_err.n)}
        if c["lp_milp_runs"]:
            out["lp_milp"] = {"runs": int(c["lp_milp_runs"]), "timeouts": int(c["lp_milp_timeouts"]),
                              "gap_max": self.lp_milp_gap_max}
        out.update(self.extra)
        return out


def _tally(xs: Any) -> dict[str, int]:
    out: dict[str, int] = {}
    for x in xs:
        out[str(x)] = out.get(str(x), 0) + 1
    return dict(sorted(out.items()))


def format_table(summary: dict[str, Any]) -> str:
    """The end-of-run table printed by replay and serve."""
    e = summary["energy_j"]
    rows = [
        ("slots", f"{summary['slots']}"),
        ("vehicles / UAVs", f"{summary['vehicles']} / {summary['uavs']}"),
        *([("vehicles / slot min / mean", f"{summary['vehicles_min']} / {summary['vehicles_mean']:.1f}")]
          if summary.get("vehicles_min", summary["vehicles"]) != summary["vehicles"] else []),
        ("tasks", f"{summary['tasks']}"),
        ("success rate", f"{summary['success_rate']:.4f}"),
        ("tasks given up", f"{summary.get('given_up', 0)} ({summary.get('given_up_share', 0.0):.4f} of tasks)"),
        ("served-bit share", f"{summary['served_bit_share']:.4f}"),
        ("mean delay", f"{summary['mean_delay_s']:.4f} s"),
        ("mean normalised delay", f"{summary['mean_normalized_delay']:.4f}"),
        ("energy / slot: flight", f"{e['flight']:.1f} J"),
        ("energy / slot: compute", f"{e['compute']:.1f} J"),
        ("energy / slot: comm", f"{e['comm']:.4f} J"),
        ("objective / slot", f"{summary['objective']:.3f}"),
        ("coverage metric R_t", f"{summary['coverage_metric']:.3f}"),
        ("covered vehicles / slot", f"{summary['covered_vehicles']:.2f}"),
        ("trajectory fallbacks", f"{summary['trajectory_fallbacks']}"),
        ("macro calls / kept", f"{summary['macro_calls']} / {summary['macro_kept']}"),
        ("macro decided by (kept)", ", ".join(f"{k} {v} ({summary.get('macro_kept_by', {}).get(k, 0)})"
                                               for k, v in summary.get("macro_decided_by", {}).items()) or "-"),
        ("checker accepted / rejected", f"{summary['checker']['accepted']} / {summary['checker']['rejected']}"),
        ("input errors", f"{summary['input_errors']}"),
    ]
    llm = summary.get("macro_llm")
    if llm:
        rows.append(("LLM calls: decided / complete", f"{llm['calls']}: {llm.get('decided', 0)} / {llm.get('complete', 0)}"))
        rows.append(("LLM fallbacks by reason", ", ".join(f"{k} {v}" for k, v in llm.get("fallback_reasons", {}).items()) or "none"))
    for k, v in summary["latency_ms"].items():
        if v["n"]:
            rows.append((f"latency {k} p50 / p99", f"{v['p50']:.3f} / {v['p99']:.3f} ms"))
    w = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k:<{w}}  {v}" for k, v in rows)
