# Franka Emika Panda: joint acceleration limits in MoveIt's joint_limits.yaml format
# (rad/s^2), from Franka's published joint limits (ddq_max). dmpctl reads max_acceleration
# (`--acc-limits panda`, or this file's path); the velocity limits are the URDF's.
joint_limits:
  panda_joint1: {has_acceleration_limits: true, max_acceleration: 15.0}
  panda_joint2: {has_acceleration_limits: true, max_acceleration: 7.5}
  panda_joint3: {has_acceleration_limits: true, max_acceleration: 10.0}
  panda_joint4: {has_acceleration_limits: true, max_acceleration: 12.5}
  panda_joint5: {has_acceleration_limits: true, max_acceleration: 15.0}
  panda_joint6: {has_acceleration_limits: true, max_acceleration: 20.0}
  panda_joint7: {has_acceleration_limits: true, max_acceleration: 20.0}
