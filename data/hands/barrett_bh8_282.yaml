# Barrett BH8-282 hand: the project's own description (fgs.hand.load_hand reads this file).
#
# Every number carries its source as a FACTS tag: FACTS.md is the project's Barrett fact sheet
# (reference/barrett/FACTS.md in the shared material; §n = its section). "CAD" = the BH8-280
# SolidWorks export (jhu-lcsr-attic/bhand_model), "JHU" = jhu-lcsr/barrett_model devel.
# Lengths in m, angles in degrees (keys ending in _deg), masses in kg.
#
# Frames (FACTS §1, JHU / Barrett-DH orientation): the palm frame has its origin on the mounting
# face, +z along the palm normal towards the object, F3 (the fixed thumb) on +y, F1 at x < 0 and
# F2 at x > 0. Each link frame is its joint frame (URDF convention). In a finger's flexion frames
# x runs along the link away from the palm, +y is the palmar (closing) side and closing is a
# positive rotation about +z (FACTS §1).
#
# The distal link's frame is parallel to the proximal link at zero distal flexion (CAD
# convention, FACTS §2.1 footnote); its inner face runs at `pad.face_angle_deg` from that x axis
# (the fingertip's fixed bend). Shapes with `frame: face` are written in face coordinates
# (u along the face from the foot of the joint axis, v the palmar normal, z across), FACTS §4.4.

name: barrett_bh8_282
description: >-
  Barrett BH8-282 three-fingered hand (8 joints, 4 motors), dimensions of the BH8-280 CAD
  (the finger geometry is identical, FACTS §4.1), primitive collision shapes.

joints:
  - name: f1_spread
    parent: palm
    child: f1_knuckle
    xyz: [-0.025, 0.0, 0.0415]     # FACTS §2.1 (JHU): Aw = 25 mm, spread axis 41.5 mm above the mounting face
    rpy_deg: [0, 0, -90]           # FACTS §2.1 (JHU): knuckle x points radially out (-y at spread 0)
    axis: [0, 0, -1]               # FACTS §2.1 (JHU): F1 spreads about -z, F2 about +z (mirrored)
    lower_deg: 0                   # FACTS §3: spread 0 ... 180 deg
    upper_deg: 180
  - name: f1_proximal
    parent: f1_knuckle
    child: f1_proximal
    xyz: [0.05, 0.0, 0.0339]       # FACTS §2.1 (JHU): A1 = 50 mm; flexion axis at 41.5 + 33.9 = 75.4 mm
    rpy_deg: [90, 0, 0]            # FACTS §2.1 (JHU)
    axis: [0, 0, 1]
    lower_deg: 0                   # FACTS §3: proximal 0 ... 140 deg (MAN-262, JHU, OR, GI-280)
    upper_deg: 140
  - name: f1_distal
    parent: f1_proximal
    child: f1_distal
    xyz: [0.06994, 0.003, 0.0]     # FACTS §2.1 (CAD): distal axis 69.94 mm along, 3.0 mm palmar (A2 = 70)
    rpy_deg: [0, 0, 0]             # FACTS §2.1 footnote: CAD convention, the bend is in the face angle
    axis: [0, 0, 1]
    lower_deg: 0
    upper_deg: 48                  # FACTS §3: JHU 48 deg (ROB 48.1); must exceed 140/3 = 46.7 deg
  - name: f2_spread
    parent: palm
    child: f2_knuckle
    xyz: [0.025, 0.0, 0.0415]      # FACTS §2.1 (JHU)
    rpy_deg: [0, 0, -90]           # FACTS §2.1 (JHU)
    axis: [0, 0, 1]                # FACTS §2.1 (JHU): opposite sense to F1
    lower_deg: 0                   # FACTS §3
    upper_deg: 180
  - name: f2_proximal
    parent: f2_knuckle
    child: f2_proximal
    xyz: [0.05, 0.0, 0.0339]       # FACTS §2.1 (JHU)
    rpy_deg: [90, 0, 0]
    axis: [0, 0, 1]
    lower_deg: 0                   # FACTS §3
    upper_deg: 140
  - name: f2_distal
    parent: f2_proximal
    child: f2_distal
    xyz: [0.06994, 0.003, 0.0]     # FACTS §2.1 (CAD, F1 value; F2's 0.02 mm CAD asymmetry dropped)
    rpy_deg: [0, 0, 0]
    axis: [0, 0, 1]
    lower_deg: 0                   # FACTS §3
    upper_deg: 48
  - name: f3_proximal
    parent: palm
    child: f3_proximal
    xyz: [0.0, 0.05, 0.0754]       # FACTS §2.1 (JHU): F3 flexion axis 50 mm out on +y, 75.4 mm up
    rpy_deg: [90, 0, 90]           # FACTS §2.1 (JHU)
    axis: [0, 0, 1]
    lower_deg: 0                   # FACTS §3
    upper_deg: 140
  - name: f3_distal
    parent: f3_proximal
    child: f3_distal
    xyz: [0.06994, 0.003, 0.0]     # FACTS §2.1 (CAD)
    rpy_deg: [0, 0, 0]
    axis: [0, 0, 1]
    lower_deg: 0                   # FACTS §3
    upper_deg: 48

# Finger order F1, F2, F3 everywhere (F3 is the opposing thumb, it has no spread joint).
fingers:
  - {name: f1, spread: f1_spread, proximal: f1_proximal, distal: f1_distal}
  - {name: f2, spread: f2_spread, proximal: f2_proximal, distal: f2_distal}
  - {name: f3, spread: null, proximal: f3_proximal, distal: f3_distal}

coupling:
  # Before breakaway the distal joint moves distal_ratio times the proximal (FACTS §3: theta_k3 =
  # theta_k2 / 3; MAN-262 p.76, LIBB J2_RATIO 125 / J3_RATIO 375). After the TorqueSwitch breaks
  # away at motor position m_b the proximal locks and distal = (1 + ratio) m - m_b (FACTS §3,
  # LIBB hand.cpp 227-233), i.e. the distal's absolute angle keeps following the motor.
  distal_ratio: 0.3333333333333333
  # Both spread joints follow one motor, equal magnitude, opposite sense (FACTS §3, WIKI-SYS);
  # the opposite sense is already in the joints' axes, so the joint values are equal.
  spread_joints: [f1_spread, f2_spread]

pad:
  # The inner (palmar) face of the distal link, FACTS §4.4 (measured from the CAD distal mesh).
  face_angle_deg: 39.95   # FACTS §4.4: face direction 39.95 deg from the proximal link x
  offset: 0.0095          # FACTS §4.4: palmar face plane at v = 9.5 mm (= Barrett D3)
  length: 0.048           # FACTS §4.4: flat from the boss tangent u = 0 to the tip round u = 48 mm
  width: 0.023            # FACTS §4.4: 23 mm across (z); FACTS recommends 23 x 48 for the BH8-282
  centre_u: 0.024         # centre of the 48 mm face (u = 24 mm); docs/CONVENTIONS.md §2 r2 = 24 mm = half the length

links:
  palm:
    mass: 0.50573                        # FACTS §4.1 (JHU)
    collision:
      - {type: cylinder, radius: 0.0445, length: 0.0415, xyz: [0, 0, 0.02075]}  # FACTS §4.1: outer radius 44.5, mounting face to the 41.5 shoulder
      - {type: box, size: [0.0836, 0.0456, 0.0375], xyz: [0, 0, 0.06025]}       # FACTS §4.1: palm top x +-41.8, y +-22.8, shoulder 41.5 -> top 79.0 (crown 78.2-79.25)
      - {type: cylinder, radius: 0.015, length: 0.024, xyz: [0, 0.05, 0.0754], rpy_deg: [0, 90, 0]}  # F3 fixed knuckle about the F3 flexion axis, top 90.4 (FACTS §4.1); r 15 / L 24 as the JHU knuckle cylinder (FACTS §4.2)
      - {type: box, size: [0.024, 0.0272, 0.0339], xyz: [0, 0.0364, 0.05845]}   # F3 knuckle base: y 22.8 ... 50, z 41.5 ... 75.4, 24 wide (FACTS §4.1/§4.2, JHU knuckle box width)
  f1_knuckle: &knuckle
    mass: 0.14109                        # FACTS §4.1 (JHU)
    collision:
      - {type: box, size: [0.066, 0.024, 0.033], xyz: [0.03217, 0, 0.01674]}    # FACTS §4.2 (JHU primitive base box)
      - {type: cylinder, radius: 0.015, length: 0.024, xyz: [0.05, 0, 0.0339], rpy_deg: [90, 0, 0]}  # FACTS §4.2 (JHU knuckle cylinder, axis along y)
    capsules:
      - {a: [0.0, 0, 0.0167], b: [0.05, 0, 0.0339], radius: 0.0125}            # self-collision envelope of the two shapes above
  f1_proximal: &proximal
    mass: 0.062139                       # FACTS §4.1 (JHU)
    collision:
      - {type: cylinder, radius: 0.0125, length: 0.0196, xyz: [0, 0, 0]}        # FACTS §4.3: proximal boss r 12.5, width 19.6
      - {type: cylinder, radius: 0.0095, length: 0.0196, xyz: [0.06994, 0.003, 0]}  # FACTS §4.3: distal boss r 9.5 about the distal axis
      - {type: box, size: [0.06994, 0.022, 0.0196], xyz: [0.03497, 0.0015, 0]}  # FACTS §4.3: palmar face y = +12.5, dorsal -12.45 -> -6.5 (mean -9.5)
      - {type: box, size: [0.035, 0.0025, 0.0145], xyz: [0.0395, 0.01375, 0]}   # FACTS §4.3: raised palmar boss y 12.5 -> 15.0, x 22 ... 57, 14.5 wide
    capsules:
      - {a: [0, 0, 0], b: [0.06994, 0.003, 0], radius: 0.011}                   # FACTS §4.3: between boss radii 12.5 / 9.5 and half-width 9.8
  f1_distal: &distal
    mass: 0.041377                       # FACTS §4.1 (JHU)
    collision:
      - {type: cylinder, radius: 0.0095, length: 0.023, xyz: [0, 0, 0], frame: face}  # FACTS §4.4: joint boss r 9.5, width 23
      - {type: box, size: [0.048, 0.0161, 0.023], xyz: [0.024, 0.00145, 0], frame: face}  # FACTS §4.4: palmar face v = 9.5, u 0 ... 48; dorsal v -9.5 -> -3.8 (mean -6.6)
      - {type: cylinder, radius: 0.0095, length: 0.023, xyz: [0.048, 0, 0], frame: face}  # FACTS §4.4: tip round r 9.5 centred at (u 48, v 0)
    capsules:
      - {a: [0, 0, 0], b: [0.048, 0, 0], radius: 0.0115, frame: face}            # FACTS §4.4: half-width 11.5 covers the 23 mm face
  f2_knuckle: *knuckle
  f2_proximal: *proximal
  f2_distal: *distal
  f3_proximal: *proximal
  f3_distal: *distal
