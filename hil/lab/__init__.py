"""The lab: studies, benchmarks and self-checks of the runtime — the fault matrix, the soak and
their kin, each an importable module with a ``python -m hil.lab.NAME`` entry point that prints
its table or figures. Nothing in the runtime (``hil run``, ``hil sil``, ``hil bench``,
``hil replay``) imports from here; the lab imports the runtime and drives it from outside, the
way a test bench would."""
