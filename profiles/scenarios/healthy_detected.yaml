# The healthy reference run with the drive's open-phase detection on (hil.machines.open_phase):
# no fault, so the detection must never trip; the healthy side of the faulty-cycle reports
# (docs/studies/faulty-cycle.md) and the no-false-trip run over the whole cycle.
description: healthy drive, open-phase detection on, no faults
reconfiguration: detected
events: []
