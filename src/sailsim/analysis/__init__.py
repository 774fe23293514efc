"""The paper's experiments and other analyses built on simulation: speed polars, the heading step response."""
