"""Does a table do what was designed: the validator service, the C harness built and run
on the host, in the loop and on emulated Cortex-M targets, the bounds through the crane."""

__all__: list[str] = []
