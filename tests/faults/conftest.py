"""Fault tests: the fault matrix, the babbling node, fuzzing, numeric guards, soak, recording
integrity, access. The matrix and the soak are modules of the lab (hil.lab.fault_matrix,
hil.lab.soak), imported as such; only the babbler is still a script in tools/, put on the path
for test_babble.py until it moves into the lab too."""

import sys
from pathlib import Path

TOOLS = Path(__file__).resolve().parents[2] / "tools"
if str(TOOLS) not in sys.path:
    sys.path.insert(0, str(TOOLS))
