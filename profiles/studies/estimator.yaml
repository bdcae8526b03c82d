description: >-
  Which dω/dt estimator for eq. 39 (docs/studies/estimator.md): each estimator at 1-5 ticks of
  total loop delay (extra delay 0-4), healthy and with one or two open phases, on the ideal
  torque loops and on the 5-phase electrical model, on maneuver_120s.
base:
  command: sil
  cycle: maneuver_120s
  profiles:
    # above the largest injected delay, so the study measures the estimator, not the watchdog
    host.supervisor.link_timeout_ticks: 7
axes:
  estimator: [model, derivative]
  delay: [0, 1, 2, 3, 4]
  scenario: [healthy, open_phase_1, open_phases_1_3]
  mechanical: [true, false]
