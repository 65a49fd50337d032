"""The validator as a pure service: a header (or a split header and its source) and a
:class:`ValidateSpec` in, a :class:`~msic_codegen.verify.report.ValidationReport` out.

Residuals are per mode: amplitude * w_i / v_cruise (0: at rest; 1: an unshaped step).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from msic.errors import InputError, check_positive
from msic_codegen.spec.table_spec import PlantModes

if TYPE_CHECKING:
    from msic_codegen.verify.report import ValidationReport

__all__ = ["ValidateSpec", "validate_header"]


@dataclass(frozen=True)
class ValidateSpec:
    """What to check a header against besides its own design, validated on construction.

    ``freqs``/``zetas``: other plant frequencies (rad/s) and their damping;
    ``band``: fractional band lo, hi for the worst residual; ``tol``: the residual
    tolerance of both; ``plant``: also simulate the crane model; ``compile``: build it
    with the C compiler; ``targets``: play it on these emulated boards (``TARGETS``).

    Raises
    ------
    InputError
        ``tol`` not positive; a target unknown or without its toolchain.
    """

    freqs: tuple[float, ...] | None = None
    zetas: tuple[float, ...] | None = None
    band: tuple[float, float] | None = None
    tol: float = 0.05
    plant: PlantModes | None = None
    compile: bool = False
    targets: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        from msic_codegen.verify.target import check_target

        object.__setattr__(self, "tol", check_positive("tol", self.tol))
        for t in self.targets:
            check_target(t)


def validate_header(path: str | Path, spec: ValidateSpec) -> ValidationReport:
    """Read a header back and run every check of :mod:`msic_codegen.verify.validate` on it.

    Parameters
    ----------
    path : str or Path
        The header.
    spec : ValidateSpec
        The extra checks.

    Returns
    -------
    ValidationReport
        Every check; a header that cannot be parsed gives one failed ``parse`` check.

    Raises
    ------
    InputError
        No compiler (with ``compile``), or the file cannot be read as text.
    DesignError
        The crane model's ratios out of range.
    """
    from msic.errors import TableError
    from msic_codegen.header.reader import header_text, parse_header
    from msic_codegen.verify.report import Check, ValidationReport
    from msic_codegen.verify.validate import validate_table

    p = Path(path)
    if _is_image(p):
        return validate_image(p, spec)
    if spec.compile:
        from msic_codegen.verify.compile import find_compiler

        find_compiler()
    model = spec.plant.model() if spec.plant is not None else None
    try:
        p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("header", str(path), f"a readable text file ({exc})") from None
    try:
        tab, declared, problems = parse_header(header_text(p))
    except TableError as exc:
        rep = ValidationReport(str(p))
        rep.add("parse", False, None, None, exc.hint)
        return rep
    # before anything is compiled: C that msic-codegen did not write is never built
    foreign = _foreign(p)
    build = foreign is None
    from msic_codegen.verify.spill_check import recorded_bound_modes

    rep = validate_table(tab, declared, problems, file=str(p), freqs=spec.freqs,
                         zetas=spec.zetas, band=spec.band, tol=spec.tol,
                         compile_header=p if spec.compile and build else None, plant=model,
                         bound_modes=recorded_bound_modes(header_text(p)))
    skipped = "; not compiled (a header that is not msic-codegen's is never built)" \
        if spec.compile or spec.targets else ""
    rep.checks.insert(0, Check("regenerated", "pass" if build else "fail",
                               "identical" if build else "differs", None,
                               "byte for byte what msic-codegen writes for its values"
                               if build else f"{foreign}{skipped}"))
    if spec.targets and build:
        from msic_codegen.verify.target import report_targets
        report_targets(rep, p, tab, spec.targets)
    return rep


def _foreign(path: Path) -> str | None:
    """Why the header at ``path`` (and its split source) is not what msic-codegen writes.

    Parameters
    ----------
    path : Path
        A header that parses.

    Returns
    -------
    str or None
        None: byte for byte the generator's output for its values.
    """
    from msic_codegen.design.regenerate import regenerated_problem
    from msic_codegen.header.reader import tables_source

    text = path.read_text(encoding="utf-8")
    src = tables_source(path, text)
    body = src.read_text(encoding="utf-8") if src is not None else None
    return regenerated_problem(text, body, header_name=path.name,
                               source_name=src.name if src is not None else None)


def _is_image(p: Path) -> bool:
    from msic_codegen.planner.image import IMAGE_MAGIC

    try:
        with open(p, "rb") as fh:
            head = fh.read(4)
    except OSError as exc:
        raise InputError("header", str(p), f"a readable file ({exc})") from None
    return len(head) == 4 and int.from_bytes(head, "little") == IMAGE_MAGIC


def validate_image(path: str | Path, spec: ValidateSpec) -> ValidationReport:
    """Check a binary table image (``msic-codegen --image``): its layout, CRC and fields
    (:func:`msic_codegen.planner.image.read_image`), then the planner's moves from its
    stages (:func:`msic_codegen.verify.planner_check.planner_checks`: the Python planner's
    plans, limits, targets, residual at the image's design frequencies, shaped stops).

    Parameters
    ----------
    path : str or Path
        The image.
    spec : ValidateSpec
        Only the default checks apply to an image.

    Returns
    -------
    ValidationReport

    Raises
    ------
    InputError
        An option that needs a header (the compiler, a target, the crane, other frequencies).
    """
    from msic.errors import TableError
    from msic_codegen.planner.image import read_image
    from msic_codegen.verify.planner_check import planner_checks
    from msic_codegen.verify.report import ValidationReport

    for name, given in (("compile", spec.compile), ("target", bool(spec.targets)),
                        ("plant", spec.plant is not None), ("freqs", spec.freqs is not None),
                        ("band", spec.band is not None)):
        if given:
            raise InputError(name, f"an image ({path})", "a header (an image is data: it is "
                             "checked by its layout, CRC and the Python planner's moves)")
    p = Path(path)
    rep = ValidationReport(str(p))
    try:
        img = read_image(p.read_bytes(), str(p))
    except TableError as exc:
        rep.add("image", False, str(exc.value), None, str(exc))
        return rep
    st = img.stages
    rep.add("image", True, f"{p.stat().st_size} B", None,
            f"version 1 layout, CRC-32 and every field checked: {len(st.ns)} stages of {st.m} "
            f"steps, {st.dist_min}..{st.dist_max} counts at {img.rate} Hz, prefix hash "
            f"0x{img.prefix_hash:08X}")
    planner_checks(rep, img)  # type: ignore[arg-type]  # the fields the planner checks read
    return rep
