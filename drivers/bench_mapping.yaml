# How the host's domain values map onto the bench DBC (drivers/bench.dbc): the mapping the host
# drivers use by default. A bench whose firmware has its own frames gets a file of this shape
# pointing at its own DBC (see drivers/README.md, "Driving another bench").
dbc: bench.dbc

command:            # HOST_CMD: domain value -> FRAME.Signal (SI values, converted by DBC unit)
  tick: HOST_CMD.Tick
  speed_ref: HOST_CMD.SpeedRef
  tl: HOST_CMD.LoadTorqueRef
  drive_enable: HOST_CMD.DriveEnable
  load_enable: HOST_CMD.LoadEnable
  ftc_enable: HOST_CMD.FtcEnable

drive:              # drive controller feedback
  speed: DRIVE_FB.ShaftSpeed
  torque: DRIVE_FB.MotorTorque
  state: DRIVE_FB.State
  open_phase_mask: DRIVE_FB.OpenPhaseMask
  ftc_active: DRIVE_FB.FtcActive
  tick_echo: DRIVE_FB.TickEcho
  iq_main: DRIVE_FB2.IqMain
  iq_sec: DRIVE_FB2.IqSec
  v_dc: DRIVE_FB2.DcBusVoltage
  winding_temp: DRIVE_FB2.WindingTemp

load:               # DC-load controller feedback
  i_a: LOAD_FB.ArmatureCurrent
  v_a: LOAD_FB.ArmatureVoltage
  torque: LOAD_FB.LoadTorque
  state: LOAD_FB.State
  tick_echo: LOAD_FB.TickEcho

estop:
  reason: ESTOP.Reason

receipt:            # HOST_RECEIPT, after HOST_CMD: which frames the host drained this tick
  tick: HOST_RECEIPT.Tick
  drained: HOST_RECEIPT.Drained
  digest: HOST_RECEIPT.LastDigest
