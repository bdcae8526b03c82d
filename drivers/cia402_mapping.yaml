# The bench with its DC load as a CiA 402 drive in cyclic synchronous torque mode
# (docs/design/cia402.md): the 5-phase drive stays on the bench DBC, the load is CANopen node 2
# described by dc_load.eds. Node 2 because its COB-IDs collide with none of the bench DBC's
# frames (node 1's TPDO1 would be DRIVE_FB2, its EMCY HOST_RECEIPT: refused at loading).
dbc: bench.dbc

command:            # HOST_CMD for the drive; its load fields go out as zero
  tick: HOST_CMD.Tick
  speed_ref: HOST_CMD.SpeedRef
  tl: HOST_CMD.LoadTorqueRef
  drive_enable: HOST_CMD.DriveEnable
  load_enable: HOST_CMD.LoadEnable
  ftc_enable: HOST_CMD.FtcEnable

drive:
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

load:
  cia402: {eds: dc_load.eds, node: 2}

estop:
  reason: ESTOP.Reason

receipt:
  tick: HOST_RECEIPT.Tick
  drained: HOST_RECEIPT.Drained
  digest: HOST_RECEIPT.LastDigest
