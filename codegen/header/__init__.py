"""The header written (jinja2 templates, the planner's part) and read back without a
compiler."""

__all__: list[str] = []
