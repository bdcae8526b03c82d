# The HiL host: tick rate, emulation law (eq. 39) settings, safety limits, recording.
# Speeds in rpm here (an edge); the host converts to rad/s. Bench inertia, scaling factor k and
# the load rating are not repeated here: they come from the bench and ship profiles.

rate_hz: 1000                 # the default (docs/design/realtime.md); 100 Hz - 5 kHz allowed

emulation:
  # dω/dt estimator of eq. 39: 'model' uses the measured motor torque (Jt·dω/dt = T − Qp),
  # 'derivative' a filtered derivative of the measured speed. Default chosen from the loop-delay
  # study (docs/studies/estimator.md).
  estimator: model
  derivative_tau_s: 0.005     # ≈ 5 ticks: filters the 0.1 rpm speed quantisation of DRIVE_FB
  tl_rate_max_Nm_s: 200.0     # slew limit of TL: 0 → the DC machine's 4.6 N·m in 23 ms

supervisor:
  link_timeout_ticks: 3       # docs/design/reception.md: lost after 3 ticks without a good frame
  start_timeout_s: 5.0        # both controllers must be seen healthy within this
  settle_s: 0.1               # both links answering within the timeout this long before arming:
                              # a Python emulator's first ~30 answers came in 4-8 ms bursts here
  arm_s: 0.05                 # enabled at zero speed before the cycle starts
  overspeed_rpm: 1050.0       # 1.17 × the ship's 900 rpm rated speed; under the bench's 1250 rpm
  tl_excess_s: 0.05           # a TL request beyond the DC machine's rating for this long trips
  ramp_rpm_s: 600.0           # STOPPING: speed reference ramp to zero (850 rpm in 1.4 s)
  stopped_rpm: 20.0           # below this the shaft counts as stopped
  stop_timeout_s: 5.0         # STOPPING ends in SAFE after this regardless

record:
  signals_every_ticks: 10     # signals.csv at 100 Hz at the default rate
  flush_interval_s: 0.5       # bound on what a kill -9 can lose from the recording
  checkpoint_every_s: 60      # the host's state beside the trace (replay check --from/--workers)

console:                      # the operator console (hil run --console; docs/console.md)
  throttle_max_rpm: 900.0     # manual throttle: the ship's rated shaft speed at most
  throttle_rate_rpm_s: 200.0  # its reference's rate limit (and back to the cycle's)
  # live parameters, each [low, high]
  sea_margin: [1.0, 1.5]      # factor on the hull resistance Rt
  time_scale: [0.25, 2.0]     # the cycle's clock against the host's
  derivative_tau_s: [0.001, 0.05]   # filter of the derivative dω/dt estimator
