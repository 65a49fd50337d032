"""The plant found from records: records, modes identified from a free response (matrix
pencil, nonlinear fit, order and resolution), refined with the input known, the modes'
state from sensors, an external log's clock found from the data."""

__all__: list[str] = []
