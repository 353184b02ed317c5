"""roughgen: CasADi models -> deterministic, allocation-free C, builds, and the CLI."""

__version__ = "0.1.0"
