"""Studies, benchmarks and self-checks; not the runtime; each module runs as
``python -m hil.lab.<name>``."""
