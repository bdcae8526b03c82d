# The paper's Figs. 23-25 over the danish_seine cycle: phase 1 open, the drive reconfigured to
# eq. 32 on its own detection (hil.machines.open_phase). The paper runs its faulty cycles "when
# the required power can be provided by the faulty system": reconfigured with phase 1 open the
# bench drive delivers at most 2.17 N·m (eq. 32 at its 6 A current limit), which holds the
# 700 rpm transits (1.95 N·m) but not the 850 rpm steaming (2.99 N·m). The fault therefore comes
# after the steam out, at 9,200 s in the first set (550 rpm); on the steam back (from 33,000 s)
# the drive runs at its torque limit and the shaft stays below its 850 rpm reference
# (docs/studies/faulty-cycle.md).
description: phase 1 opens at 9,200 s (after the steam out); reconfiguration on detection
reconfiguration: detected
events:
  - {t: 9200.0, open_phases: [1]}
