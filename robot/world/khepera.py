"""Physical figures of the Khepera III and of the simulated warehouse floor.

Sources (cited per constant):
  [KT]  K-Team, "Khepera III User Manual", rev. 2.2 (2008): dimensions, mass,
        encoder resolution, sensor layout, speeds.
  [WB]  Cyberbotics Webots "Khepera III" robot model (khepera3.wbt / PROTO):
        wheel radius, axle length, ground-sensor positions.
  [SIM] Choices of this simulator where no published figure exists (stated as such).

Units are in every name (``_M`` metres, ``_MPS`` metres per second, ``_RAD``
radians, ``_S`` seconds, ``_KG`` kilograms).
"""

from __future__ import annotations

import math

# --- body and drive ----------------------------------------------------------
BODY_DIAMETER_M = 0.130          # [KT] "diameter 130 mm"
BODY_RADIUS_M = BODY_DIAMETER_M / 2
BODY_MASS_KG = 0.690             # [KT] "weight 690 g" (without gripper)
WHEEL_DIAMETER_M = 0.0416        # [WB] wheel radius 0.0208 m; [KT] "about 41 mm"
AXLE_LENGTH_M = 0.0885           # [WB] distance between wheels 88.5 mm; [KT] "about 89 mm"
ENCODER_COUNTS_PER_TURN = 2764   # [KT] "2764 pulses per wheel revolution"
ENCODER_M_PER_COUNT = math.pi * WHEEL_DIAMETER_M / ENCODER_COUNTS_PER_TURN
TOP_SPEED_MPS = 0.298            # [KT] 298 mm/s in regulated speed mode (333 mm/s open loop)
WHEEL_ACCEL_MPS2 = 1.0           # [SIM] motor controller acceleration ramp per wheel

# --- ground infrared sensors (line following) ----------------------------------
GROUND_SENSOR_AHEAD_M = 0.060    # [WB]/[KT] ground sensors about 60 mm ahead of the axle
GROUND_SENSOR_SIDE_M = 0.010     # [WB]/[KT] about 10 mm either side of the centre line
GROUND_FOOTPRINT_HALF_M = 0.005  # [SIM] half side of the floor patch one sensor averages over
FLOOR_REFLECTANCE = 0.90         # [SIM] normalised reflectance of the white floor
TAPE_REFLECTANCE = 0.08          # [SIM] normalised reflectance of the black tape

# --- infrared proximity and ultrasonic sensors ----------------------------------
# [KT] 9 IR sensors around the body (the paper counts 8 on the side, plus the back one).
# Angles in the robot frame, 0 = straight ahead, positive = to the left.
IR_ANGLES_RAD = tuple(math.radians(a) for a in (90.0, 60.0, 30.0, 10.0, -10.0, -30.0, -60.0, -90.0, 180.0))
IR_RANGE_M = 0.20                # [KT] IR proximity useful up to about 20-25 cm (from the body surface)
# [KT] 5 ultrasonic sensors: front, front-left/right at 45 deg, left/right at 90 deg.
US_ANGLES_RAD = tuple(math.radians(a) for a in (90.0, 45.0, 0.0, -45.0, -90.0))
US_MIN_RANGE_M = 0.02            # [SIM] echoes closer than this read as this
US_PERIOD_S = 0.05               # [SIM] a sonar reading is refreshed at most every 50 ms (echo time)
US_RANGE_M = 2.0                 # [KT] ultrasonic range 20 cm to 4 m; [SIM] capped at 2 m

# --- gripper -------------------------------------------------------------------
# [SIM] The K-Team gripper's figures are not published with the robot; these keep
# its shape: two fingers in front of the body with an optical barrier between them.
GRIPPER_JAW_NEAR_M = 0.070       # jaw zone begins this far ahead of the axle
GRIPPER_JAW_FAR_M = 0.115        # ... and ends here (a box centre must lie between)
GRIPPER_JAW_HALF_WIDTH_M = 0.020 # lateral half width of the jaw zone
GRIPPER_BEAM_AHEAD_M = 0.090     # optical barrier between the finger tips
GRIPPER_HOLD_AHEAD_M = 0.088     # where a held box's centre sits, ahead of the axle
GRIPPER_ACTION_S = 0.40          # time for the fingers to close or open

# --- cargo and floor marks ------------------------------------------------------
BOX_SIDE_M = 0.040               # [SIM] cargo box: 4 cm cube
BOX_MASS_KG = 0.050              # [SIM]
BOX_FLOOR_FRICTION = 0.6         # [SIM] Coulomb coefficient box/floor (top-down friction joint)
PLACE_BOX_OFFSET_M = 0.125       # [SIM] box centre this far from its node towards the place side
NODE_MARKER_HALF_M = 0.030       # [SIM] node marker: a black square 60 mm across
GRAVITY_MPS2 = 9.81
