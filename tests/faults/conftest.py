"""Fault tests: the fault matrix, the babbling node, fuzzing, numeric guards, soak, recording
integrity, access. The matrix, the babbler and the soak are modules of the lab
(hil.lab.fault_matrix, hil.lab.babble, hil.lab.soak), imported like any module."""
