"""Build backends: one folder per target with its configuration and templates."""
