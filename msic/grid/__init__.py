"""Commands on the drive's tick grid: playback, tick-exact quantization (:mod:`.quantize`,
:mod:`.tick_timing`), the optimal digital command (:mod:`.optimal` and its rows, LP and search).
"""

__all__: list[str] = []
