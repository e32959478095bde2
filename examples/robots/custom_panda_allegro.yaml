# A user robot for `--robot examples/robots/custom_panda_allegro.yaml` (try `h2r robots <this file>`).
# Poses are T_parent_child: xyz in metres, rpy in radians (URDF's fixed-axis roll, pitch, yaw).
# URDF paths are relative to this file, absolute, or package://example-robot-data/... URIs.
name: custom_panda_allegro
arm:
  urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
  flange: panda_link8            # the hand is mounted here; links below it (Franka's gripper) are dropped
hand:
  urdf: package://example-robot-data/robots/allegro_hand_description/urdf/allegro_right_hand.urdf
  root: palm_link                # the hand's root link (default: the URDF's root)
  side: right                    # right | left | null for a gripper
mount: {xyz: [0, 0, 0.095], rpy: [0, 0, -0.7853981633974483]}   # T_flange_palmlink; the palm is 0.095 m long
palm: {xyz: [0, 0, -0.095]}      # T_palmlink_palm: the wrist, with x palm normal, z toward the fingers, y to the thumb
fingertips: {thumb: link_15.0_tip, index: link_3.0_tip, middle: link_7.0_tip, ring: link_11.0_tip}
intermediates: {thumb_mcp: link_14.0, thumb_ip: link_15.0, index_pip: link_2.0, middle_pip: link_6.0, ring_pip: link_10.0}
hand_scale: 1.6                  # robot hand / human hand (dex-retargeting's Allegro factor); default from geometry
