"""Robots behind the primitives: URDF models, joint limits, forward kinematics.

- :mod:`dmpctl.robot.model`: :class:`~dmpctl.robot.model.RobotModel` from a URDF
  (``load_robot("panda")`` or a file), its joints, limits and chains;
- :mod:`dmpctl.robot.kinematics`: forward kinematics of many configurations at
  once, and Jacobians (Pinocchio, and a vectorized numpy product of joint
  transforms checked against it);
- :mod:`dmpctl.robot.arm`: a primitive's dimensions bound to a robot's joints
  (:class:`~dmpctl.robot.arm.Arm`): limits, end-effector summaries and paths;
- :mod:`dmpctl.robot.store`: the robot stored with a primitive in the library;
- :mod:`dmpctl.robot.start`: the start joints recorded with a Cartesian demonstration;
- :mod:`dmpctl.robot.rerun_robot`: the moving robot in a Rerun recording;
- :mod:`dmpctl.robot.outputs`: the end-effector path as CSV (``--ee-csv``).

Pinocchio (``pip install 'dmpctl[robot]'``) is imported only inside the functions
that need it, so importing this package is free.
"""
