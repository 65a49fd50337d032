"""The generator as a service: a spec in, the header text and summary out; the gain
schedule designed; a header regenerated from its own values (accepted only if the bytes
match)."""

__all__: list[str] = []
