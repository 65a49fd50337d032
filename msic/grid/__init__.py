"""Commands on the drive's tick grid: playback, tick-exact quantization, the optimal command."""
