description: >-
  The same bench emulating a heavier and a lighter ship, across each estimator's analytic
  stability boundary (docs/studies/estimator.md): Jb/(k·Jt) = 0.22 (Jt = 72.0 kg·m²) and
  4.9 (Jt = 3.23 kg·m²), with Jb = 0.0095 kg·m² and k = 6·10⁻⁴; first 30 s of maneuver_120s.
base:
  command: sil
  mechanical: true
  cycle: maneuver_120s
  duration: 30
  profiles:
    host.supervisor.link_timeout_ticks: 7
axes:
  estimator: [model, derivative]
  ship.propulsion.Jt: [71.97, 3.231]
  delay: [0, 1, 2, 3, 4]
