"""One host session, however it runs: its configuration (:mod:`.config`: the profiles and the
objects built from them, rebuildable from a manifest), in real time on a bus
(:mod:`.realtime`, shared by ``hil run`` and ``hil demo``), in lockstep with the emulator without
a bus (:mod:`.lockstep`, ``hil sil``), or as the demo's bus of two (:mod:`.demo`)."""
