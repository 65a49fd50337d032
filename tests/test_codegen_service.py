"""msic_codegen.design.service: specs validate on construction; generate is pure, what the
CLI writes."""

from __future__ import annotations

from pathlib import Path

import click
import pytest

from msic.core.robust import ROBUST_VARIANTS
from msic.errors import InputError
from msic_codegen.cli.main import main
from msic_codegen.design.service import generate
from msic_codegen.spec.choices import QUANTIZE_MODES, TABLE_FORMATS, TABLE_TYPES, UNITS
from msic_codegen.spec.table_spec import PlantModes, TableSpec
from msic_codegen.verify.checking import ValidateSpec, validate_header

GOLDEN = Path(__file__).resolve().parent / "golden"


def test_generate_default_spec_is_the_golden_default_header():
    made = generate(TableSpec())
    assert made.text.encode("utf-8") == (GOLDEN / "default.h").read_bytes()
    assert made.summary["rate"] == 1000 and made.summary["type"] == "float"
    assert "output" not in made.summary and "bytes" not in made.summary
    assert generate(TableSpec()).text == made.text          # same spec, same bytes


@pytest.mark.parametrize(("kwargs", "parameter"), [
    ({"rate": 0}, "rate"),
    ({"prefix": "9abc"}, "prefix"),
    ({"time_limit": 5.0}, "time_limit"),
    ({"j_max": 5.0}, "j_max"),
    ({"dtype": "int32"}, "type"),
    ({"fmt": "bogus"}, "format"),
    ({"a_max": -1.0}, "a_max"),
    ({"units": "counts", "counts_per_m": 1e10}, "counts_per_m"),
])
def test_table_spec_refuses_bad_inputs(kwargs, parameter):
    with pytest.raises(InputError) as exc:
        TableSpec(**kwargs)
    assert exc.value.parameter == parameter


def test_specs_resolve_defaults():
    assert TableSpec(units="counts").dtype == "int32"
    assert TableSpec().dtype == "float"
    with pytest.raises(InputError, match="plant_modes"):
        PlantModes(n_modes=9)
    with pytest.raises(InputError, match="tol"):
        ValidateSpec(tol=0.0)


def test_validate_header_reports_an_unparsable_file(tmp_path):
    bad = tmp_path / "bad.h"
    bad.write_text("garbage\n")
    rep = validate_header(bad, ValidateSpec())
    assert not rep.passed and rep.checks[0].name == "parse"
    assert rep.checks[0].detail.startswith("the file is truncated")


def test_every_choice_option_reads_its_registry():
    params = {p.name: p for p in main.params}
    for name, registry in (("fmt", TABLE_FORMATS), ("units", UNITS), ("dtype", TABLE_TYPES),
                           ("quantize", QUANTIZE_MODES), ("robust", ROBUST_VARIANTS)):
        kind = params[name].type
        assert isinstance(kind, click.Choice)
        assert list(kind.choices) == list(registry), name
