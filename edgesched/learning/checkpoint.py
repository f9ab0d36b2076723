"""Checkpoint files of the learned agents (DDPG, MADQN, MADDPG): one format for all.

A checkpoint is a ``torch.save`` dict with a ``format`` tag, a ``version``, the state/action
``layout`` and the ``network`` spec it was trained with, the weights and free ``info``.
Reading checks each of these and raises a one-line ``StageError`` naming the file and what
does not fit, so a daemon never starts with the wrong network.
"""

from __future__ import annotations

import copy
import hashlib
import io
from pathlib import Path
from typing import Any

import torch
from torch import nn

from edgesched.core.config import resolve_path
from edgesched.core.contracts import StageError


def write(ck: dict[str, Any], path: str | Path) -> str:
    """Write ``ck``; returns the sha256 of the bytes.  Same weights → same bytes."""
    buf = io.BytesIO()
    torch.save(ck, buf)
    data = buf.getvalue()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return hashlib.sha256(data).hexdigest()


def diff(name: str, got: dict, want: dict) -> list[str]:
    """One line per key of ``got`` / ``want`` whose values differ."""
    return [f"{name}.{k}: checkpoint {got.get(k, '<missing>')!r} != config {want.get(k, '<missing>')!r}"
            for k in sorted(set(got) | set(want)) if got.get(k) != want.get(k)]


def read(path: str | Path, kind: str, fmt: str, version: int, layout: dict, spec: dict,
         missing_hint: str) -> tuple[Path, dict[str, Any]]:
    """(resolved path, checkpoint dict) of ``kind`` (e.g. "DDPG"), checked against the
    expected format tag, version, layout and network spec."""
    p = resolve_path(str(path))
    if not p.is_file():
        raise StageError(f"{kind} checkpoint {path} not found (looked at {p}); {missing_hint}")
    try:
        ck = torch.load(io.BytesIO(p.read_bytes()), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds for a file that is not a checkpoint
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise StageError(f"{p} is not a {kind} checkpoint: {type(exc).__name__}: {first}") from exc
    if not isinstance(ck, dict) or ck.get("format") != fmt:
        tag = ck.get("format") if isinstance(ck, dict) else type(ck).__name__
        raise StageError(f"{p} is not a {kind} checkpoint (format tag {tag!r}, expected {fmt!r})")
    if ck.get("version") != version:
        raise StageError(f"{p}: checkpoint version {ck.get('version')!r}, this edgesched reads version {version}")
    problems = diff("layout", ck.get("layout") or {}, layout) + diff("network", ck.get("network") or {}, spec)
    if problems:
        raise StageError(f"{p} does not match the configuration: " + "; ".join(problems))
    return p, ck


def snapshot(modules: dict[str, nn.Module]) -> dict[str, Any]:
    """Deep copies of the modules' weights, by name (training keeps the best validated ones)."""
    return {k: copy.deepcopy(m.state_dict()) for k, m in modules.items()}


def restore(modules: dict[str, nn.Module], snap: dict[str, Any]) -> None:
    for k, m in modules.items():
        m.load_state_dict(snap[k])


def parameter_counts(modules: dict[str, nn.Module]) -> dict[str, int]:
    return {k: sum(p.numel() for p in m.parameters()) for k, m in modules.items()}


def soft_update(pairs: list[tuple[nn.Module, nn.Module]], tau: float) -> None:
    """θ' ← τ θ + (1 − τ) θ' for every (online, target) pair (soft target update)."""
    with torch.no_grad():
        for net, tgt in pairs:
            for p, pt in zip(net.parameters(), tgt.parameters()):
                pt.mul_(1.0 - tau).add_(p, alpha=tau)


def load_weights(path: Any, ck: dict[str, Any], **modules: nn.Module) -> None:
    """Load ``ck[name]`` into each module given as ``name=module``; weights that do not fit
    (missing key, other shapes) raise a one-line ``StageError`` naming the file."""
    try:
        for name, module in modules.items():
            module.load_state_dict(ck[name])
    except (RuntimeError, KeyError, TypeError) as exc:
        raise StageError(f"{path}: network weights do not fit: {str(exc).splitlines()[0]}") from exc
