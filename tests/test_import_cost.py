"""Every command line of the project starts without the libraries it does not need yet.

``msic``, ``msic-codegen``, ``msic-drive`` and ``msic-hil`` (``--help``, and every
command's option parsing) import neither scipy, matplotlib nor canopen: those are
imported inside the functions that use them.  ``msic-codegen`` writing a header imports
none of the ``msic`` commands (:mod:`msic.cli`).  Checked on the modules imported in a
fresh interpreter (``python -X importtime``), never on wall-clock time; a failure names
the chain of our modules that pulled the import in.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path

import pytest

HEAVY = ("scipy", "matplotlib", "canopen")
OURS = ("msic", "msic_codegen", "msic_hil")
SCRIPTS = ("msic", "msic-codegen", "msic-drive", "msic-hil")


@dataclass
class Node:
    """One line of ``-X importtime``: a module and the imports made while it loaded."""

    name: str
    children: list[Node] = field(default_factory=list)


def import_tree(stderr: str) -> list[Node]:
    """The import tree ``-X importtime`` printed, its roots in the order they started.

    The lines come children first, a child indented two spaces more than its parent.
    """
    stack: list[tuple[int, Node]] = []
    for line in stderr.splitlines():
        if not line.startswith("import time:") or line.count("|") < 2:
            continue
        text = line.split("|", 2)[2]
        name = text.strip()
        if name == "imported package":
            continue
        depth = (len(text) - len(text.lstrip()) - 1) // 2
        node = Node(name)
        while stack and stack[-1][0] > depth:
            node.children.insert(0, stack.pop()[1])
        stack.append((depth, node))
    return [n for _, n in stack]


def first_import(roots: list[Node], wanted: tuple[str, ...]) -> list[str] | None:
    """The path from a root to the first module imported whose name starts one of ``wanted``
    (a package name, or ``package.``), None if none was."""

    def hit(name: str) -> bool:
        return any(name == w or name.startswith(w + ".") for w in wanted)

    def walk(node: Node, path: list[str]) -> list[str] | None:
        path = [*path, node.name]
        if hit(node.name):
            return path
        for child in node.children:
            found = walk(child, path)
            if found:
                return found
        return None

    for root in roots:
        found = walk(root, [])
        if found:
            return found
    return None


def who_imported(path: list[str]) -> str:
    """``path`` (root to the heavy module) told as the chain of our modules that pulled it."""
    ours = [m for m in path[:-1] if m.split(".")[0] in OURS]
    if not ours:
        return f"{path[-1]} imported at run time (by a function, not a module's top level)"
    return f"{path[-1]} imported by {ours[-1]} (chain: {' -> '.join([*ours, path[-1]])})"


def run_traced(code: str, cwd: Path | None = None) -> tuple[subprocess.CompletedProcess[str],
                                                            list[Node]]:
    """``code`` run in a fresh ``python -X importtime``, and the tree of what it imported."""
    res = subprocess.run([sys.executable, "-X", "importtime", "-c", code], cwd=cwd,
                         capture_output=True, text=True, timeout=300)
    return res, import_tree(res.stderr)


def script_code(script: str, args: list[str]) -> str:
    """Python that runs the installed console script ``script`` with ``args``, as its
    wrapper would (the entry point loaded, then called)."""
    (ep,) = entry_points(group="console_scripts", name=script)
    return (f"import sys\nsys.argv = {[script, *args]!r}\n"
            f"from {ep.module} import {ep.attr} as main\nmain()\n")


def heavy_message(what: str, roots: list[Node], wanted: tuple[str, ...]) -> str | None:
    path = first_import(roots, wanted)
    return None if path is None else f"{what}: {who_imported(path)}"


def test_the_tree_names_the_importer() -> None:
    # the walk is not vacuous: json's own imports are found under it, in order
    res, roots = run_traced("import json")
    assert res.returncode == 0, res.stderr[-2000:]
    path = first_import(roots, ("json.decoder",))
    assert path is not None and path[0] == "json" and path[-1] == "json.decoder", path
    assert who_imported(["msic_hil.cli.x", "msic_hil.protocol.y", "canopen.sdo", "canopen"]) \
        .startswith("canopen imported by msic_hil.protocol.y")


@pytest.mark.parametrize("statement", ["import msic.cli", "import msic",
                                       "from msic.cli.main import main"])
def test_cli_import_pulls_nothing_heavy(statement: str) -> None:
    res, roots = run_traced(statement)
    assert res.returncode == 0, res.stderr[-2000:]
    assert first_import(roots, ("msic",))             # the parse saw the import at all
    msg = heavy_message(statement, roots, HEAVY)
    assert msg is None, msg


@pytest.mark.parametrize("script", SCRIPTS)
def test_help_pulls_nothing_heavy(script: str) -> None:
    res, roots = run_traced(script_code(script, ["--help"]))
    assert res.returncode == 0, res.stderr[-2000:]
    assert f"Usage: {script}" in res.stdout, res.stdout[-500:]
    msg = heavy_message(f"{script} --help", roots, HEAVY)
    assert msg is None, msg


HELP_SCRIPT = """
import sys
from msic.cli.main import main
for args in ([], ["design"], ["simulate"], ["sweep"], ["identify"], ["compare"]):
    try:
        main([*args, "--help"], prog_name="msic")
    except SystemExit:
        pass
"""


def test_every_msic_command_help_pulls_nothing_heavy() -> None:
    res, roots = run_traced(HELP_SCRIPT)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "Usage: msic compare" in res.stdout
    msg = heavy_message("msic <command> --help", roots, HEAVY)
    assert msg is None, msg


def test_codegen_writes_a_header_without_the_msic_commands(tmp_path: Path) -> None:
    res, roots = run_traced(script_code("msic-codegen", ["--rate", "1000", "-o", "t.h"]),
                            cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert (tmp_path / "t.h").is_file()
    msg = heavy_message("msic-codegen --rate 1000 -o t.h", roots, ("msic.cli",))
    assert msg is None, msg
