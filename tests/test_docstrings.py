"""Every public function documents every parameter (numpydoc), in the spirit of python-control.

For each module under msic/, codegen/ and hil/, each function named in ``__all__`` and
defined in that module (re-exports and click commands are skipped, and so are classes
and their methods) must have a ``Parameters`` section naming each of its parameters
(``self``, ``cls``, ``*args`` and ``**kwargs`` aside; ``w, z : FloatArray`` documents
both), and a ``Returns`` or ``Yields`` section unless it is annotated ``-> None``.
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import click

ROOT = Path(__file__).resolve().parent.parent
SOURCES = {"msic": ROOT / "msic", "msic_codegen": ROOT / "codegen", "msic_hil": ROOT / "hil"}
SKIPPED_PARAMETERS = {"self", "cls"}
_NAME = re.compile(r"\*{0,2}[A-Za-z_][A-Za-z0-9_]*")


def module_names() -> list[str]:
    """Import names of every module, found by walking the folders (``__main__`` skipped)."""
    out = []
    for prefix, folder in SOURCES.items():
        for path in sorted(folder.rglob("*.py")):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__main__":
                continue  # importing it would run the command line
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out.append(".".join((prefix, *parts)))
    return out


def sections(doc: str) -> dict[str, list[str]]:
    """The numpydoc sections of a cleaned docstring: header -> its body lines."""
    lines = doc.splitlines()
    found: dict[str, list[str]] = {}
    current: list[str] | None = None
    i = 0
    while i < len(lines):
        line = lines[i]
        underline = lines[i + 1].strip() if i + 1 < len(lines) else ""
        if line.strip() and underline and set(underline) == {"-"} \
                and len(underline) >= len(line.strip()):
            current = found.setdefault(line.strip(), [])
            i += 2
            continue
        if current is not None:
            current.append(line)
        i += 1
    return found


def documented_names(body: list[str]) -> set[str]:
    """Parameter names a ``Parameters`` section documents (its least-indented lines)."""
    entries = [line for line in body if line.strip()]
    if not entries:
        return set()
    indent = min(len(line) - len(line.lstrip()) for line in entries)
    names: set[str] = set()
    for line in entries:
        if len(line) - len(line.lstrip()) != indent:
            continue
        head = line.split(" : ", 1)[0].strip().rstrip(":")
        for part in head.split(","):
            if match := _NAME.fullmatch(part.strip()):
                names.add(match.group(0).lstrip("*"))
    return names


def public_functions() -> list[tuple[str, object]]:
    """``(module.function, function)`` for each function checked."""
    out = []
    for name in module_names():
        module = importlib.import_module(name)
        for attr in getattr(module, "__all__", []):
            obj = getattr(module, attr)
            if isinstance(obj, click.Command) or inspect.isclass(obj):
                continue
            if not inspect.isfunction(inspect.unwrap(obj)):
                continue
            if getattr(obj, "__module__", None) != name:
                continue  # a re-export; checked where it is defined
            out.append((f"{name}.{attr}", obj))
    return out


def problems(obj: object) -> list[str]:
    """What the docstring of ``obj`` lacks (empty when complete)."""
    signature = inspect.signature(obj)
    wanted = [p.name for p in signature.parameters.values()
              if p.name not in SKIPPED_PARAMETERS
              and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    found = sections(inspect.getdoc(obj) or "")
    out = []
    if wanted:
        if "Parameters" not in found:
            out.append("no Parameters section")
        else:
            missing = [n for n in wanted if n not in documented_names(found["Parameters"])]
            if missing:
                out.append("missing " + ", ".join(missing))
    if signature.return_annotation not in (None, "None") \
            and "Returns" not in found and "Yields" not in found:
        out.append("no Returns section")
    return out


def test_every_public_function_documents_its_parameters() -> None:
    checked = public_functions()
    assert len(checked) > 50, "the walk found too few functions to be checking anything"
    failures = [f"{name}: {'; '.join(p)}" for name, obj in checked if (p := problems(obj))]
    assert not failures, (f"{len(failures)} of {len(checked)} public functions lack "
                          "numpydoc sections:\n" + "\n".join(failures))


def test_the_checker_reads_numpydoc() -> None:
    def sample(w: float, z: float, n: int) -> float:
        """Sample.

        Parameters
        ----------
        w, z : float
            Frequency (rad/s) and damping.

        Returns
        -------
        float
            Nothing much.
        """
        return w

    assert problems(sample) == ["missing n"]

    def bare(x: float) -> None:
        """No sections."""

    assert problems(bare) == ["no Parameters section"]
