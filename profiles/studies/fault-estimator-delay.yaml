description: >-
  Scale check of the sweep engine: the time phase 1 opens × the estimator × the extra loop
  delay, 60 points of 3 s of maneuver_120s on the ideal torque loops.
base:
  command: sil
  mechanical: true
  cycle: maneuver_120s
  scenario: open_phase_1
  duration: 3
  profiles:
    host.supervisor.link_timeout_ticks: 8
axes:
  scenario.events[0].t: [0.5, 1.0, 1.5, 2.0, 2.5]
  estimator: [model, derivative]
  delay: [0, 1, 2, 3, 4, 5]
