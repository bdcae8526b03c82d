"""A cycle that asks more than the bench protocol carries: the shared input of the tests that
check the host refuses to encode it (tests/host/test_estop_reason.py,
tests/faults/test_numeric_guards.py)."""

# 400 rad/s is 3820 rpm; HOST_CMD.SpeedRef carries ±3000 rpm (drivers/bench.dbc)
BEYOND_RAD_S = 400.0


class BeyondProtocol:
    """``cycle`` until 1 s, then a reference of :data:`BEYOND_RAD_S`."""

    def __init__(self, cycle):
        self._c = cycle

    def reference(self, t):
        return BEYOND_RAD_S if t > 1.0 else self._c.reference(t)

    def __getattr__(self, name):
        return getattr(self._c, name)
