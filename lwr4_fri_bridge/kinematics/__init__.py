# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Kinematics of the KUKA LWR4+ (numpy and the standard library only, no ROS).

The public facade: import every kinematics name from here.

- the model, frames, forward kinematics and Jacobian: :mod:`lwr4_fri_bridge.kinematics.chain`;
- the closed-form inverse kinematics, the elbow angle psi and the solution families:
  :mod:`lwr4_fri_bridge.kinematics.srs` (definitions, singularities),
  :mod:`lwr4_fri_bridge.kinematics.solve` (the three redundancy modes),
  :mod:`lwr4_fri_bridge.kinematics.nearest` (the default: nearest to the seed over psi and
  families; metric and weights), :mod:`lwr4_fri_bridge.kinematics.elbow_forms` (the joints
  as closed-form functions of psi), :mod:`lwr4_fri_bridge.kinematics.checks` (limit and
  argument checks), :mod:`lwr4_fri_bridge.kinematics.elbow_intervals` (feasible psi
  intervals), :mod:`lwr4_fri_bridge.kinematics.batch` (many poses at once) and
  :mod:`lwr4_fri_bridge.kinematics.fast` (the compiled kernel of the default and elbow-angle
  modes, C sources in ``kinematics/csrc``, with the Python code as reference and fallback);
- 12-float ``[R|p]`` frames (:data:`Frame12`), their converters to and from 4x4 matrices and
  their products: :mod:`lwr4_fri_bridge.kinematics.frames`;
- pose conversions (KUKA X, Y, Z, A, B, C and quaternions): :mod:`lwr4_fri_bridge.kinematics.pose`;
- named tools and the world offset from configuration: :mod:`lwr4_fri_bridge.kinematics.tools`.
"""

from lwr4_fri_bridge.kinematics.batch import BatchSolution, inverse_kinematics_batch
from lwr4_fri_bridge.kinematics.chain import (DH_A, DH_ALPHA, DH_D, forward_kinematics, jacobian,
                                              joint_frames)
from lwr4_fri_bridge.kinematics.elbow_intervals import feasible_intervals
from lwr4_fri_bridge.kinematics.frames import Frame12, frame_from_matrix, matrix_from_frame
from lwr4_fri_bridge.kinematics.pose import (abc_from_rotation, kuka_from_matrix, matrix_from_kuka,
                                             matrix_from_quaternion, matrix_from_xyzabc,
                                             quaternion_from_matrix, rotation_from_abc,
                                             xyzabc_from_matrix)
from lwr4_fri_bridge.kinematics.solve import all_solutions, best_solution, inverse_kinematics
from lwr4_fri_bridge.kinematics.srs import (DEFAULT_WEIGHTS, elbow_angle, FAMILIES, Family,
                                            geometry, REACH_M, Solution, solution_family,
                                            target_rows)
from lwr4_fri_bridge.kinematics.tools import load_tool_config, tool_config_from_params, ToolConfig

__all__ = [
    'BatchSolution', 'DEFAULT_WEIGHTS', 'DH_A', 'DH_ALPHA', 'DH_D', 'FAMILIES', 'Family',
    'Frame12', 'REACH_M', 'Solution', 'ToolConfig', 'abc_from_rotation', 'all_solutions',
    'best_solution', 'elbow_angle', 'feasible_intervals', 'forward_kinematics',
    'frame_from_matrix', 'geometry', 'inverse_kinematics', 'inverse_kinematics_batch', 'jacobian',
    'joint_frames', 'kuka_from_matrix', 'load_tool_config', 'matrix_from_frame',
    'matrix_from_kuka', 'matrix_from_quaternion', 'matrix_from_xyzabc', 'quaternion_from_matrix',
    'rotation_from_abc', 'solution_family', 'target_rows', 'tool_config_from_params',
    'xyzabc_from_matrix',
]
