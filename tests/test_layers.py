"""The layers of docs/architecture.md: every import of every module (lazy ones included)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = {"msic": ROOT / "msic", "msic_codegen": ROOT / "codegen", "msic_hil": ROOT / "hil"}
BASE = {"msic.errors", "msic.types"}
ALLOWED = {
    "msic.errors": set(),
    "msic.types": set(),
    "msic.core": BASE,
    "msic.baselines": BASE | {"msic.core"},
    "msic.plant": BASE | {"msic.core"},
    "msic.grid": BASE | {"msic.core", "msic.baselines"},
    "msic.io": BASE | {"msic.core"},
    "msic.studies": BASE | {"msic.core", "msic.baselines", "msic.plant", "msic.grid", "msic.io"},
    "msic.cli": BASE | {"msic.core", "msic.baselines", "msic.plant", "msic.grid", "msic.io",
                        "msic.studies"},
    "msic": BASE | {"msic.core", "msic.baselines"},
}
# codegen/ and hil/ by idea: each sub-package imports only the ones below it (and msic)
_MSIC = ALLOWED["msic.cli"] | {"msic.cli"}
_CG = ("encoding", "planner", "spec", "header", "design", "verify", "cli")
"""msic_codegen, lowest first: count encoding and CRC; the run-time planner's integer
stages and schedule tables; the table and its spec; the header written and read; the
design service and regeneration; validation, compile and targets; the CLI."""
for _i, _sub in enumerate(_CG):
    ALLOWED[f"msic_codegen.{_sub}"] = _MSIC | {f"msic_codegen.{s}" for s in _CG[:_i]} | \
        {"msic_codegen"}
ALLOWED["msic_codegen"] = _MSIC | {"msic_codegen.spec"}      # its version
_CODEGEN = {f"msic_codegen.{s}" for s in _CG if s != "cli"} | {"msic_codegen"}
_HIL = {"protocol": set(), "sim": {"protocol"}, "drive": {"protocol", "sim"},
        "master": {"protocol", "sim"}, "calibrate": {"protocol", "sim", "master"},
        "run": {"protocol", "sim", "drive", "master", "calibrate"},
        "cli": {"protocol", "sim", "drive", "master", "calibrate", "run"}}
"""msic_hil: CANopen itself (dictionary, CiA 402, bus); the crane simulated; the virtual
drive and the master beside each other (neither imports the other: they meet on the bus);
the calibration session on the master; in-process rigs and the probe that run both; the
CLIs."""
for _sub, _below in _HIL.items():
    ALLOWED[f"msic_hil.{_sub}"] = _MSIC | _CODEGEN | {f"msic_hil.{s}" for s in _below} | \
        {"msic_hil"}
ALLOWED["msic_hil"] = set()


def layer(module: str) -> str:
    parts = module.split(".")
    if parts[0] in ("msic_codegen", "msic_hil"):
        if len(parts) == 1 or parts[1] == "__init__":
            return parts[0]
        if parts[1] == "__main__":
            return f"{parts[0]}.cli"
        return f"{parts[0]}.{parts[1]}"
    if parts[0] != "msic":
        return ""
    if len(parts) == 1 or parts[1] == "__init__":
        return "msic"
    return "msic." + parts[1]


def modules() -> list[tuple[str, Path]]:
    out = []
    for prefix, folder in SOURCES.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("").parts
            out.append((".".join((prefix, *rel)), path))
    return out


def imports(module: str, path: Path) -> set[str]:
    package = module.rsplit(".", 1)[0] if not module.endswith("__init__") else module[:-9]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                found.add(".".join(base + ([node.module] if node.module else [])))
            elif node.module:
                found.add(node.module)
    return {m for m in found if layer(m)}


@pytest.mark.parametrize("module,path", modules(), ids=[m for m, _ in modules()])
def test_a_module_imports_only_its_own_and_lower_layers(module: str, path: Path) -> None:
    own = layer(module)
    assert own in ALLOWED, f"{module}: a layer docs/architecture.md does not name"
    bad = sorted(m for m in imports(module, path)
                 if layer(m) != own and layer(m) not in ALLOWED[own])
    assert not bad, f"{module} ({own}) imports {bad}"


def test_the_checker_sees_a_violation() -> None:
    # the rule is not vacuous: core importing the CLI would be caught
    assert "msic.cli" not in ALLOWED["msic.core"]
    assert layer("msic.cli.main") == "msic.cli"
    assert layer("msic_codegen.cli.main") == "msic_codegen.cli"
    assert any("msic.core" in {layer(m) for m in imports(mod, p)}
               for mod, p in modules() if layer(mod) == "msic.grid")


def test_no_module_sits_beside_the_sub_packages() -> None:
    """codegen/ and hil/ hold sub-packages by idea: at their top only the package itself."""
    loose = [m for m, _ in modules() if m.count(".") == 1 and m.split(".")[0] in
             ("msic_codegen", "msic_hil") and m.split(".")[1] not in ("__init__", "__main__")]
    assert not loose, loose


def _graph() -> dict[str, set[str]]:
    names = {m.removesuffix(".__init__") for m, _ in modules()}
    graph = {}
    for m, p in modules():
        own = m.removesuffix(".__init__")
        deps = set()
        for d in imports(m, p):
            # "from pkg import mod": the module if there is one, else the package
            deps.add(d if d in names else d.rsplit(".", 1)[0] if d.rsplit(".", 1)[0] in names
                     else d)
        graph[own] = {d for d in deps if d in names and d != own}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle_lazy_or_type_checking_imports_included() -> None:
    assert not _cycles(_graph()), _cycles(_graph())


def test_the_circle_finder_finds_one() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_module_declares_its_public_names() -> None:
    missing = [m for m, p in modules()
               if not m.endswith("__main__")
               and "__all__" not in {t.id for node in ast.parse(p.read_text(encoding="utf-8")).body
                                     if isinstance(node, (ast.Assign, ast.AnnAssign))
                                     for t in (node.targets if isinstance(node, ast.Assign)
                                               else [node.target]) if isinstance(t, ast.Name)}]
    assert not missing, f"modules without __all__: {missing}"
