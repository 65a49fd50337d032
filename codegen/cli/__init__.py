"""``msic-codegen``: parses options into a spec, calls the services, writes and prints."""

__all__: list[str] = []
