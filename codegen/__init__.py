"""msic-codegen: MSIC drive tables with sample-exact timing, and their validator.

A drive plays setpoints on its own tick grid.  An MSIC's amplitudes come from
one linear solve (Eq. 6-7) for any step length, so choosing a step length that
is a whole number of ticks and solving again gives a command that is exactly
zero-vibration on that grid (:mod:`msic.grid.quantize`).  :mod:`codegen.table`
holds the drive table and its playback, :mod:`codegen.render` writes it as a C
header, :mod:`codegen.reader` reads one back, :mod:`codegen.validate` checks it.
"""

from codegen.version import __version__

__all__ = ["__version__"]
