# The paper's vessel: a 25 m Danish-seine fishing boat (Nounou et al. 2018, Table I) with a
# fixed-pitch Wageningen B4-80 screw driven directly by the propulsion motor.
#
# Table I gives length, breadth, mass, Dp, Z, P/D, Ae/A0 and rho; everything else below is
# assumed, and each value says where it comes from. The paper's figures do not fit one another
# exactly (docs/calibration.md), so this set was calibrated on the steady state
# at the top of the navigation cycle, 850 rpm, solved with hil.ship.motion.steady_state:
#
#                      model     paper (read off the figures)
#   ship speed Vs      10.75 kt  ~10-11 kt          (Fig. 12)
#   torque Qp          4.94 kN*m ~4.5-5 kN*m        (Fig. 13)
#   resistance Rt      32.1 kN   ~3e4 N             (Fig. 14)
#   thrust Tp          37.8 kN   ~3e4 N, = Rt       (Fig. 14)  Tp = Rt/(1-t): not met
#   Pe = Rt*Vs         178 kW    ~1.8e5 W           (Fig. 15)
#   Pa = omega*Qp      440 kW    ~4.3e5 W           (Fig. 16)
#   Pe/Pa              0.40      0.4-0.5, "Pa almost twice Pe"
#   Rt at 9 / 10 kt    14.1 / 25.7 kN  ~2.5-3e4 N at 10 kt, steep past 9 kt (Fig. 4)
#
# How: the propeller alone ties Qp to J; Qp <= 5 kN*m at 850 rpm needs J >= ~0.36, i.e.
# Va >= 4.6 m/s. With the ~10.8 kt of Fig. 12 that leaves a wake fraction of ~0.15 (a larger w
# would make the ship slower than 10-11 kt or the torque larger than 5 kN*m). With t = 0 (the
# paper's eq. 8) the same hull settles at 11.4 kt with Pe/Pa = eta0/(1-w) = 0.50; a thrust
# deduction t = 0.15 (0.15-0.2 is typical of such hulls, docs/calibration.md) gives
# eta_H = (1-t)/(1-w) = 1 and Pe/Pa = eta0 = 0.40, Pa ~2.5 Pe. The wave curve is then shaped so
# Rt crosses Tp(1-t) at ~10.75 kt and has Fig. 4's shape.
description: "25 m Danish-seine fishing vessel, 351 t, B4-80 screw (Nounou et al. 2018, Table I)"

propeller:
  D: 0.9          # m, Table I
  Z: 4            # Table I
  pd: 0.9         # Table I
  ae_a0: 0.8      # Table I
  rho: 1025.0     # kg/m^3, Table I
  # Reynolds-number correction of the B-series polynomials (Oosterveld & van Oossanen 1975):
  # off, as the paper (it says nothing of it). Switched on at the blade Rn of the 850 rpm point
  # (c0.75 = 2.073 (Ae/A0) D / Z = 0.373 m, ~30 m/s at 0.75R, nu below: Rn = 9.5e6) it lowers
  # Qp by 2 % (4.83 kN*m, Pa 430 kW, Pe/Pa 0.41) and leaves the speed at 10.76 kt.
  reynolds_correction: false
  reynolds_number: 9.5e+6  # (YAML needs the exponent sign to read a float)
  # Extension past the zero-thrust J (windmilling, shaft stopped with way on): locked-propeller
  # four-quadrant coefficients CT* = T/(0.5 rho Va^2 A0) and CQ* = Q/(0.5 rho Va^2 A0 D).
  # Assumed: drag of ~0.6 A0 of projected blade at a flat-plate Cd ~1.2 gives CT* ~ -0.7; CQ*
  # -0.08 puts the windmilling point (free shaft, KQ = 0) at J = 1.03, 9 % past zero thrust.
  # Only matters with the shaft stopped or turning slower than the ship pushes it.
  ct_locked: -0.7
  cq_locked: -0.08

hull:
  # Length for Rn and Fn: Table I's 25 m taken as the waterline length (Fn = 0.30 at 9 kt).
  length_m: 25.0
  # Wetted surface by Denny-Mumford, S = 1.7 L T + V/T, with V = 351 t / 1025 = 342 m^3 and
  # T = 3.8 m (block coefficient 0.6 with L 25 m, B 6 m): 161 + 90 = 251 m^2.
  wetted_area_m2: 250.0
  rho: 1025.0     # kg/m^3, Table I (must equal propeller.rho)
  # Sea water at 15 degC (ITTC 7.5-02-01-03 fresh/sea water tables: 1.1883e-6 m^2/s).
  nu: 1.1883e-6
  # Wave-resistance coefficient against Froude number, calibrated (not predicted: a
  # Holtrop-Mennen estimate for this hull gives more than Fig. 4's 27 kN at 10 kt).
  # Small below Fn 0.25 (Rt is mostly friction there, ~1.4 kN at 4 kt), rising steeply from
  # Fn 0.28 (8.5 kt) to 0.33 (10 kt), the prismatic hump of a short full hull, then nearly
  # flat to the main hump at Fn ~0.5. Monotone cubic (PCHIP) between points, so Rt(Vs) is
  # smooth; held beyond Fn 0.5 (~14.9 kt).
  cw_curve:
    - [0.00, 0.0000]
    - [0.10, 0.0001]
    - [0.15, 0.0003]
    - [0.20, 0.0007]
    - [0.25, 0.0014]
    - [0.28, 0.0023]
    - [0.30, 0.0033]
    - [0.32, 0.0049]
    - [0.33, 0.0056]
    - [0.34, 0.0060]
    - [0.36, 0.0062]
    - [0.40, 0.0064]
    - [0.45, 0.0067]
    - [0.50, 0.0070]
  # Alternative: a towing-tank table [speed kt, Rt N] replaces cw_curve (give one or the other):
  # towing_tank: [[2, 364], [4, 1393], [6, 3529], [8, 8342], [9, 14109], [10, 25701], [11, 33814]]
  # Aerodynamic resistance: off, as the paper (2-3 % of the total at most, its §II.B.2).
  air_ca: 0.0
  air_area_m2: 0.0

ship:
  mass_kg: 351000.0  # Table I (no surge added mass, as the paper's eq. 8)
  length_m: 25.0     # Table I
  breadth_m: 6.0     # Table I
  w: 0.15            # wake fraction: see the calibration above (single-screw boats 0.1-0.3)
  t: 0.15            # thrust deduction: see the calibration above (docs/calibration.md: 0.15-0.2)

propulsion:
  # Full-scale propulsion motor and shaft line (the reference system of the paper's §IV).
  # Rated 500 kW at 900 rpm: the steady 850 rpm point absorbs 440 kW, and the largest Pa over
  # the Danish-seine cycle (end of the 0 -> 850 rpm ramp, ship still at 10.3 kt) is 448 kW,
  # Qp 5.04 kN*m; the rated torque 5.31 kN*m covers both with 5 % margin, and 900 rpm leaves
  # headroom above the cycle's 850 rpm.
  rated_power_W: 500000.0
  rated_speed_rpm: 900.0
  # Total rotating inertia, estimated part by part:
  #   motor rotor ~20 kg*m^2: 5.3 kN*m at a torque per rotor volume of ~40 kN*m/m^3 gives
  #     0.13 m^3 (D = L = 0.55 m); ~60 % filled steel and magnets, 620 kg, 0.5 m r^2;
  #   propeller ~3.8 kg*m^2: ~90 kg bronze B4 screw of 0.9 m, radius of gyration ~0.18 m,
  #     plus ~25 % for the entrained water;
  #   shaft ~1.3 kg*m^2 (steel, 120 mm x 8 m) and couplings ~0.5.
  Jt: 25.0
  # Viscous friction of the shaft line: ~1 % of rated power lost at rated speed (bearings and
  # stern seal, shaft efficiency ~99 %): 0.01 * 500 kW / (94.2 rad/s)^2.
  f: 0.56
  # Drive torque limit 1.5x rated (usual short-time overload of a PM propulsion drive).
  torque_max_Nm: 8000.0
  # First-order closed torque (current) loop of the drive: a few tens of ms for a drive of
  # this size; far faster than the shaft (Jt*omega/Qp ~ 0.5 s) and the ship (~25 s at 850 rpm).
  torque_time_constant_s: 0.05
