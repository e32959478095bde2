"""The paper's operators, one module each, in the order ``h2r convert`` runs them.

- `retargeting`: hand keypoints → the robot's joint trajectory (the human-to-robot step).
- `nominalization`: actions → the nominal trajectory the robot's own controller realizes (``Φ_R``).
- `robot_rendering`: a joint trajectory → the robot's RGB, depth and end-effector depth (``Π_R``).
- `static_context`: the scene without the hand or robot, along the camera path (``Π_S``).
- `conditions`: robot streams + static context → the world model's conditions (a streams bundle, or the model's
  inputs at its own size).
- `generation`: the world model's robot video from those conditions.
"""
