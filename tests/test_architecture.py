"""The layout of the package (docs/ARCHITECTURE.md): every import, also inside functions,
goes down the layers, and no module imports itself back through a cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent / "edgesched"

# layer of each top-level part; a module may import its own part and the parts of lower layers.
LAYERS = {
    "core": 0,                                              # config, types, rng, contracts
    "model": 1, "learning": 1,                              # the system model; buffer, checkpoints
    "io": 2,                                                # schemas, traces, messages, bus, generator
    "trajectory": 3, "resources": 3, "offload": 3, "macro": 3,   # the four stages of a slot
    "records": 4,
    "pipeline": 5, "viz": 5,
    "apps": 6,                                              # replay, playback, daemon, record, train
    "eval": 7,
    "cli": 8, "__main__": 9,
}
# imports across the stage packages (same layer) that are allowed, and why
ALLOWED_SIDEWAYS = {
    ("resources", "offload"): "the DDPG learner scores its baseline action with the offloading LP",
}


def modules() -> dict[str, Path]:
    out = {}
    for p in sorted(ROOT.rglob("*.py")):
        rel = p.relative_to(ROOT.parent).with_suffix("")
        name = ".".join(rel.parts)
        if name.endswith(".__init__"):
            name = name[: -len(".__init__")]
        out[name] = p
    return out


def imports_of(path: Path, name: str) -> set[str]:
    """Every edgesched module imported anywhere in the file (top level or inside functions)."""
    tree = ast.parse(path.read_text(), str(path))
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("edgesched")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("edgesched"):
                # ``from pkg import sub`` depends on the submodule; ``from mod import name`` on mod
                found |= {f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod for a in node.names}
    return found


MODULES = modules()


def graph() -> dict[str, set[str]]:
    mods = MODULES
    g = {}
    for name, path in mods.items():
        deps = set()
        for imp in imports_of(path, name):
            while imp and imp not in mods:
                imp = imp.rsplit(".", 1)[0] if "." in imp else ""
            if imp and imp != name:
                deps.add(imp)
        g[name] = deps
    return g


def part(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_every_import_goes_down_the_layers():
    bad = []
    for mod, deps in graph().items():
        a = part(mod)
        if a == "__init__":
            continue
        for d in deps:
            b = part(d)
            if b in ("__init__", a):
                continue
            if (a, b) in ALLOWED_SIDEWAYS:
                continue
            if LAYERS[b] >= LAYERS[a]:
                bad.append(f"{mod} imports {d} ({a} is layer {LAYERS[a]}, {b} is layer {LAYERS[b]})")
    assert not bad, "\n".join(sorted(bad))


def test_no_import_cycle():
    g = graph()
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for d in sorted(g.get(n, ())):
            if state.get(d) == 1:
                cycles.append(" -> ".join(stack[stack.index(d):] + [d]))
            elif d not in state:
                visit(d)
        stack.pop()
        state[n] = 2

    for n in sorted(g):
        if n not in state:
            visit(n)
    assert not cycles, "\n".join(cycles)


def test_every_part_has_a_layer():
    assert {part(m) for m in modules()} - {"__init__"} <= set(LAYERS)


@pytest.mark.parametrize("lower", ["core", "model", "io"])
def test_bottom_layers_import_no_stage_and_no_app(lower):
    for mod, deps in graph().items():
        if part(mod) == lower:
            assert not {part(d) for d in deps} & {"trajectory", "resources", "offload", "macro", "apps", "cli",
                                                  "pipeline", "eval"}, mod
