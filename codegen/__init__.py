"""msic-codegen: MSIC drive tables with sample-exact timing, and their validator.

A drive plays setpoints on its own tick grid.  An MSIC's amplitudes come from
one linear solve (Eq. 6-7) for any step length, so choosing a step length that
is a whole number of ticks and solving again gives a command that is exactly
zero-vibration on that grid (:mod:`msic.grid.quantize`).

- :mod:`msic_codegen.design.service`: the pure service, ``TableSpec -> (text, summary)``
  and ``(header, ValidateSpec) -> report``; :mod:`msic_codegen.cli.main` only parses
  options into those specs and writes what comes back;
- :mod:`msic_codegen.spec.choices`: the registries of table formats, units, types and
  quantize modes (the robust variants: :data:`msic.core.robust.ROBUST_VARIANTS`);
- :mod:`msic_codegen.encoding.counts` (with
  :mod:`msic_codegen.encoding.count_rounding`): the int32 encoding
  of the steps A_k in drive counts;
- :mod:`msic_codegen.spec.table`: the drive table and its playback;
  :mod:`msic_codegen.header.render`
  writes it as a C header, :mod:`msic_codegen.header.reader` reads one back,
  :mod:`msic_codegen.verify.validate` (with :mod:`msic_codegen.spec.bounds`) checks it,
  :mod:`msic_codegen.verify.compile` builds it with the C compiler.
"""

from msic_codegen.spec.version import __version__

__all__ = ["__version__"]
