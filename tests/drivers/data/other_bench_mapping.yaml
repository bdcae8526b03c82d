# Example mapping: the host's domain values onto tests/drivers/data/other_bench.dbc, a bench
# whose command is split over two frames (INV_CMD, DCL_CMD), with no tick, no echo, no receipt
# and no ESTOP frame (docs/design/reception.md says what the host then checks).
dbc: other_bench.dbc
command:
  speed_ref: INV_CMD.SpeedSetpoint
  drive_enable: INV_CMD.Run
  ftc_enable: INV_CMD.FaultTolerant
  tl: DCL_CMD.TorqueSetpoint
  load_enable: DCL_CMD.Enable
constants:
  INV_CMD.Mode: 2          # the firmware's "speed control" mode
drive:
  speed: INV_STATUS.Speed
  torque: INV_STATUS.Torque
  state: INV_STATUS.Status
load:
  i_a: DCL_STATUS.Current
  torque: DCL_STATUS.Torque
states:                    # the firmware's names (OFF, RUN, TRIP) in the host's words
  INV_STATUS.Status: {0: INIT, 1: READY, 2: RUNNING, 3: FAULT}
