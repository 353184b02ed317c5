"""CasADi models -> deterministic, allocation-free C: model discovery, the emitter and its templates,
the manifests, the contracts' headers, and the targets that build, deploy, run and fuzz the C."""

__version__ = "0.1.0"
