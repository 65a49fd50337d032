"""msic-codegen: MSIC drive tables with sample-exact timing, and their validator.

A drive plays setpoints on its own tick grid.  An MSIC's amplitudes come from
one linear solve (Eq. 6-7) for any step length, so choosing a step length that
is a whole number of ticks and solving again gives a command that is exactly
zero-vibration on that grid (:mod:`msic.grid.quantize`).

- :mod:`msic_codegen.service`: the pure service, ``TableSpec -> (text, summary)``
  and ``(header, ValidateSpec) -> report``; :mod:`msic_codegen.cli` only parses
  options into those specs and writes what comes back;
- :mod:`msic_codegen.choices`: the registries of table formats, units, types and
  quantize modes (the robust variants: :data:`msic.core.robust.ROBUST_VARIANTS`);
- :mod:`msic_codegen.counts` (with :mod:`msic_codegen.count_rounding`): the int32 encoding
  of the steps A_k in drive counts;
- :mod:`msic_codegen.table`: the drive table and its playback; :mod:`msic_codegen.render`
  writes it as a C header, :mod:`msic_codegen.reader` reads one back,
  :mod:`msic_codegen.validate` (with :mod:`msic_codegen.bounds`) checks it,
  :mod:`msic_codegen.compile` builds it with the C compiler.
"""

from msic_codegen.version import __version__

__all__ = ["__version__"]
