"""Conversion between validated message dicts and the slot records of ``edgesched.core.types``.

``*_to_msg`` round every float to ``io.float_decimals`` (1e-6 m, m/s, rad, Mb, s) so that a
message that goes through JSON gives back exactly the same arrays.  ``*_from_msg`` sort by id,
so the order of entries inside a message never changes a result.  Vehicle ids may be integers
or strings (:mod:`edgesched.io.ids` maps them to the stages' internal indices).  :func:`assemble` is the one
place where a slot's parts become a :class:`~edgesched.types.SlotInput`: the in-process replay
and the Zenoh daemon both call it, so they see identical inputs.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any, Mapping, Sequence

import numpy as np

from edgesched.core.config import Config, IoConfig, TaskConfig
from edgesched.core.types import SlotInput, Tasks, Uavs, Vehicles, as_id_array, id_key
from edgesched.io.ids import VehicleIds, rank_ids
from edgesched.io.schemas import InputError

INPUT_TOPICS: tuple[str, ...] = ("vehicles", "tasks", "uavs")

_DECIMALS: int = IoConfig().float_decimals
_DEFAULT_DEADLINE_S: float = TaskConfig().deadline_s


def _r(a: np.ndarray) -> list:
    """Floats rounded to 1e-6 as plain Python floats (-0.0 folded into 0.0)."""
    return (np.round(np.asarray(a, dtype=float), _DECIMALS) + 0.0).tolist()


def _rt(t: float) -> float:
    return float(np.round(float(t), _DECIMALS) + 0.0)


def _sorted_ids(ids: np.ndarray, topic: str, list_key: str, slot: int | None) -> np.ndarray:
    """Permutation sorting integer ``ids`` (UAVs); duplicate ids → ``duplicate_id``."""
    order = np.argsort(ids, kind="stable")
    s = ids[order]
    dup = np.flatnonzero(s[1:] == s[:-1])
    if dup.size:
        bad = int(s[dup[0]])
        second = int(order[dup[0] + 1])
        raise InputError("duplicate_id", f"id {bad} appears more than once", slot=slot,
                         field=f"{list_key}[{second}].{'vehicle_id' if topic == 'tasks' else 'id'}",
                         topic=topic)
    return order


def ext_id(v: Any) -> int | str:
    """An external vehicle id as a dict key: a string as it is, a number as a Python int
    (JSON Schema's "integer" also admits ``3.0``)."""
    return v if isinstance(v, str) else int(v)


def _fmt_id(v: Any) -> str:
    return json.dumps(v) if isinstance(v, str) else str(v)


def _ext_ids(items: list, key: str, topic: str, slot: int | None) -> list:
    """The external ids of a message's entries (``key``); a repeat → ``duplicate_id``
    naming the second occurrence."""
    seen: set = set()
    out = []
    for i, e in enumerate(items):
        v = ext_id(e[key])
        if v in seen:
            raise InputError("duplicate_id", f"id {_fmt_id(v)} appears more than once", slot=slot,
                             field=f"{topic}[{i}].{key}", topic=topic)
        seen.add(v)
        out.append(v)
    return out


def _canonical_order(ext: list) -> list[int]:
    return sorted(range(len(ext)), key=lambda i: id_key(ext[i]))


def _road(v: Any) -> int | str:
    return v if isinstance(v, str) else int(v)


# ------------------------------------------------------------------ vehicles
def vehicles_to_msg(slot: int, t: float, v: Vehicles) -> dict[str, Any]:
    """Entries sorted by external id (:func:`~edgesched.core.types.id_key`)."""
    ext = v.external_ids()
    order = _canonical_order(ext)
    x, y = _r(v.pos[order, 0]), _r(v.pos[order, 1])
    vx, vy = _r(v.vel[order, 0]), _r(v.vel[order, 1])
    hd = _r(v.heading[order])
    road = [_road(r) for r in np.asarray(v.road)[order].tolist()] if order else []
    return {"slot": int(slot), "t": _rt(t), "vehicles": [
        {"id": ext[j], "x": x[i], "y": y[i], "vx": vx[i], "vy": vy[i], "heading": hd[i], "road": road[i]}
        for i, j in enumerate(order)]}


def vehicles_from_msg(d: Mapping[str, Any], ids: VehicleIds | None = None) -> Vehicles:
    """A validated ``vehicles`` message → :class:`Vehicles` sorted by external id.

    With ``ids`` (the stream's :class:`~edgesched.io.ids.VehicleIds`) the internal indices
    come from it (and it learns the slot's vehicles); without, from
    :func:`~edgesched.io.ids.rank_ids` (integer ids stand for themselves)."""
    items = d["vehicles"]
    slot = d.get("slot")
    ext = _ext_ids(items, "id", "vehicles", slot)
    order = _canonical_order(ext)
    items = [items[i] for i in order]
    ext = [ext[i] for i in order]
    n = len(items)
    pos = np.array([[e["x"], e["y"]] for e in items], dtype=float).reshape(n, 2)
    vel = np.array([[e["vx"], e["vy"]] for e in items], dtype=float).reshape(n, 2)
    heading = np.array([e["heading"] for e in items], dtype=float)
    road = as_id_array([_road(e["road"]) for e in items])
    internal = rank_ids(ext) if ids is None else ids.index(ext, int(slot if slot is not None else 0))
    return _with_ids(Vehicles(ids=internal, pos=pos, vel=vel, heading=heading, road=road, ext=tuple(ext)), internal)


def _with_ids(v: Vehicles, internal: np.ndarray) -> Vehicles:
    """``v`` with internal indices ``internal``; ``ext`` kept only where it differs from them."""
    ext = v.external_ids()
    same = all(not isinstance(e, str) for e in ext) and np.array_equal(internal, np.asarray(ext, dtype=np.int64))
    return dataclasses.replace(v, ids=np.asarray(internal, dtype=np.int64), ext=None if same else tuple(ext))


# ------------------------------------------------------------------ tasks
def tasks_to_msg(slot: int, t: float, vehicle_ids: Sequence[Any], tasks: Tasks) -> dict[str, Any]:
    """One entry per vehicle (size 0 = no task), sorted by external vehicle id; ``vehicle_ids``
    are the external ids (``Vehicles.external_ids()``) aligned with ``tasks``."""
    ext = [ext_id(v) for v in (vehicle_ids.tolist() if isinstance(vehicle_ids, np.ndarray) else vehicle_ids)]
    order = _canonical_order(ext)
    size, dl = _r(tasks.size_mb[order]), _r(tasks.deadline_s[order])
    return {"slot": int(slot), "t": _rt(t), "tasks": [
        {"vehicle_id": ext[j], "size_mb": size[i], "deadline_s": dl[i]} for i, j in enumerate(order)]}


def tasks_from_msg(d: Mapping[str, Any], vehicle_ids: Sequence[Any],
                   default_deadline_s: float | None = None) -> Tasks:
    """A validated ``tasks`` message → :class:`Tasks` aligned with ``vehicle_ids`` (external ids).

    Vehicles without an entry get size 0 and ``default_deadline_s`` (``tasks.deadline_s``);
    an entry for a vehicle not in ``vehicle_ids`` → ``unknown_id``; two entries for one
    vehicle → ``duplicate_id``.
    """
    slot = d.get("slot")
    items = d["tasks"]
    vids = [ext_id(v) for v in (vehicle_ids.tolist() if isinstance(vehicle_ids, np.ndarray) else vehicle_ids)]
    dl_default = _DEFAULT_DEADLINE_S if default_deadline_s is None else float(default_deadline_s)
    size = np.zeros(len(vids))
    deadline = np.full(len(vids), dl_default)
    if not items:
        return Tasks(size_mb=size, deadline_s=deadline)
    tids = _ext_ids(items, "vehicle_id", "tasks", slot)
    where = {v: i for i, v in enumerate(vids)}
    idx = []
    for i, v in enumerate(tids):
        k = where.get(v)
        if k is None:
            raise InputError("unknown_id", f"vehicle {_fmt_id(v)} is not among the slot's vehicles",
                             slot=slot, field=f"tasks[{i}].vehicle_id", topic="tasks")
        idx.append(k)
    size[idx] = [e["size_mb"] for e in items]
    deadline[idx] = [e["deadline_s"] for e in items]
    return Tasks(size_mb=size, deadline_s=deadline)


# ------------------------------------------------------------------ UAVs
def uavs_to_msg(slot: int, t: float, u: Uavs) -> dict[str, Any]:
    order = np.argsort(u.ids, kind="stable")
    ids = np.asarray(u.ids)[order].tolist()
    pos = np.asarray(u.pos, dtype=float).reshape(-1, 3)[order]
    x, y, z = _r(pos[:, 0]), _r(pos[:, 1]), _r(pos[:, 2])
    return {"slot": int(slot), "t": _rt(t), "uavs": [
        {"id": int(ids[i]), "x": x[i], "y": y[i], "z": z[i]} for i in range(len(ids))]}


def uavs_from_msg(d: Mapping[str, Any]) -> Uavs:
    items = d["uavs"]
    ids = np.array([e["id"] for e in items], dtype=np.int64)
    order = _sorted_ids(ids, "uavs", "uavs", d.get("slot"))
    pos = np.array([[items[i]["x"], items[i]["y"], items[i]["z"]] for i in order], dtype=float).reshape(-1, 3)
    return Uavs(ids=ids[order], pos=pos)


# ------------------------------------------------------------------ a slot
def assemble(slot: int, parts: Mapping[str, Mapping[str, Any]], cfg: Config | None = None,
             ids: VehicleIds | None = None) -> SlotInput:
    """Validated ``vehicles`` + ``tasks`` + ``uavs`` dicts → the slot's :class:`SlotInput`.

    ``vehicles`` and ``tasks`` must carry ``slot``; ``uavs`` may be an earlier slot's report
    (UAVs report on their own schedule).  Raises :class:`InputError` (``missing``,
    ``wrong_slot``, ``duplicate_id``, ``unknown_id``).  ``t`` is the vehicles message's.
    ``ids``: the stream's id map (see :mod:`edgesched.io.ids`); it learns the slot's
    vehicles only when the whole slot is valid.
    """
    for topic in INPUT_TOPICS:
        if topic not in parts or parts[topic] is None:
            raise InputError("missing", f"no valid {topic} message for the slot", slot=slot,
                             field=topic, topic=topic)
    for topic in ("vehicles", "tasks"):
        if int(parts[topic]["slot"]) != int(slot):
            raise InputError("wrong_slot", f"message is for slot {parts[topic]['slot']}", slot=slot,
                             field="slot", topic=topic)
    if int(parts["uavs"]["slot"]) > int(slot):
        raise InputError("wrong_slot", f"UAV report is for a later slot {parts['uavs']['slot']}",
                         slot=slot, field="slot", topic="uavs")
    vehicles = vehicles_from_msg(parts["vehicles"])
    deadline = None if cfg is None else cfg.tasks.deadline_s
    tasks = tasks_from_msg(parts["tasks"], vehicles.external_ids(), deadline)
    uavs = uavs_from_msg(parts["uavs"])
    if ids is not None:     # every part is valid: now the stream's map learns the vehicles
        vehicles = _with_ids(vehicles, ids.index(vehicles.external_ids(), int(slot)))
    return SlotInput(slot=int(slot), t=float(parts["vehicles"]["t"]), vehicles=vehicles, tasks=tasks, uavs=uavs)


def slot_inputs_equal(a: SlotInput, b: SlotInput) -> bool:
    """Exact equality of two SlotInputs (every array bit-for-bit)."""
    if a.slot != b.slot or a.t != b.t:
        return False
    if a.vehicles.external_ids() != b.vehicles.external_ids():
        return False
    pairs = [(a.vehicles.ids, b.vehicles.ids), (a.vehicles.pos, b.vehicles.pos), (a.vehicles.vel, b.vehicles.vel),
             (a.vehicles.heading, b.vehicles.heading), (a.vehicles.road, b.vehicles.road),
             (a.tasks.size_mb, b.tasks.size_mb), (a.tasks.deadline_s, b.tasks.deadline_s),
             (a.uavs.ids, b.uavs.ids), (a.uavs.pos, b.uavs.pos)]
    return all(x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y) for x, y in pairs)
