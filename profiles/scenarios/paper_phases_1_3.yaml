# The paper's Figs. 26-28 over the danish_seine cycle: phases 1 and 3 open, the drive
# reconfigured to eq. 32 (q = 3 active phases) on its own detection. Reconfigured, the bench
# drive delivers at most 1.92 N·m: the sets (250-550 rpm, up to 1.11 N·m) are within it, the
# 700 rpm transits (1.95 N·m) just beyond it and the 850 rpm steaming (2.99 N·m) far beyond.
# The fault comes after the steam out, at 9,200 s (docs/studies/faulty-cycle.md).
description: phases 1 and 3 open at 9,200 s (after the steam out); reconfiguration on detection
reconfiguration: detected
events:
  - {t: 9200.0, open_phases: [1, 3]}
