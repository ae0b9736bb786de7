"""The default robot: an iCub3-like humanoid of boxes, cylinders and spheres, and its design space.

Dimensions, masses, joint origins, axes and limits are the figures of the
open iCub3-like "stickBot" model used by the ergoCub co-design paper. The
model is built here from those figures; inertias come from each link's shape
at uniform density (the published file carries placeholder inertias).

Differences from the published file, on purpose:

* the four 1 kg dummy masses of the frames ``base_link``, ``l_sole``,
  ``r_sole`` and ``imu_frame`` are left out (those frames are massless here);
* link inertias are the solid-shape inertias (CoMs and masses are unchanged).

Frames: ``l_sole``, ``r_sole`` (contact frames under the feet),
``l_hand_frame``, ``r_hand_frame`` (grasp frames), ``root_link`` (base).
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from .. import shapes
from ..design import DesignGroup, DesignSpace
from ..model import Model, Topology, make_params, reduce_model
from ..spatial import rpy_to_matrix

X = (1.0, 0.0, 0.0)
O = (0.0, 0.0, 0.0)
EFFORT = 50000.0  # N m: the published file's (non-physical) effort limit
VELOCITY = 120.0  # rad/s

# (link, parent, joint, type, axis, joint xyz, joint rpy, lower, upper, mass,
#  visual shape, visual size, visual xyz, visual rpy); CoM = visual centre.
# fmt: off
_LINKS = (
    ('root_link', None, '', 'root', X, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None, None, 2.67135, 'box', (0.093, 0.095, 0.142), (0.0, 0.0, 0.0), (0.0, 0.0, -1.5707963267948966)),
    ('torso_1', 'root_link', 'torso_roll', 'revolute', (-1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), -0.4014257279586958, 0.4014257279586958, 1.81255, 'box', (0.081, 0.124, 0.1505), (0.0, 0.0, 0.075), (0.0, 0.0, -1.5707963267948966)),
    ('torso_2', 'torso_1', 'torso_pitch', 'revolute', (0.0, 1.0, 0.0), (0.0, 0.0, 0.07250000000000001), (0.0, 0.0, 0.0), -0.3141592653589793, 0.7853981633974483, 1.45349, 'box', (0.1356, 0.0897, 0.1338), (0.0, 0.0, 0.0669), (0.0, 0.0, -1.5707963267948966)),
    ('chest', 'torso_2', 'torso_yaw', 'revolute', (0.0, 0.0, -1.0), (0.0, 0.0, 0.06447000000000001), (0.0, 0.0, 0.0), -0.7504915783575618, 0.7504915783575618, 5.75757, 'box', (0.2041, 0.2152, 0.2092), (0.0, 0.0, 0.09138800000000014), (0.0, 0.0, -1.5707963267948966)),
    ('r_shoulder_1', 'chest', 'r_shoulder_pitch', 'revolute', (0.0, 1.0, 0.0), (-0.03, -0.055555, 0.16), (-0.25326164431680925, 0.0, 0.26179970938509745), -1.53588974175501, 0.22689280275926285, 1.45988, 'cylinder', (0.04, 0.1569), (0.0, -0.07445, 0.0), (-0.19999999999999998, 1.5549999999999993, -1.840815419889917)),
    ('r_shoulder_2', 'r_shoulder_1', 'r_shoulder_roll', 'revolute', (-0.9999999999999989, 4.2105021699999954e-08, 2.4630485499999974e-08), (0.007489008185044645, -0.11150041046657978, 0.0004027858966975245), (0.17453306234069357, -0.053747792579130614, 0.0), 0.20943951023931956, 2.792526803190927, 0.322126, 'sphere', (0.06), (0.0, 0.0, 0.0), (-0.07156446033079357, 0.06196992338505823, -1.8462350402422587)),
    ('r_shoulder_3', 'r_shoulder_2', 'r_arm_ft_sensor', 'fixed', X, (-0.006849946385389875, 2.1904996055921444e-07, -0.05429998157789099), (0.0, 0.0, 0.0), None, None, 0.258699, 'cylinder', (0.03, 0.03), (0.0, 0.0, -0.01), (-0.07156446033079357, 0.06196992338505823, -1.8462350402422587)),
    ('r_upper_arm', 'r_shoulder_3', 'r_shoulder_yaw', 'revolute', (-3.787620819999996e-08, 2.805196989999997e-08, 0.9999999999999989), (0.0, 4.2183273077367467e-07, -0.022499941373153573), (0.0, 0.0, 0.0), -0.8726646259971648, 1.3962634015954636, 2.06334, 'cylinder', (0.05, 0.1581), (0.0, 0.0, -0.05705), (0.0, 0.0, -1.8462350402422587)),
    ('r_elbow_1', 'r_upper_arm', 'r_elbow', 'revolute', (2.494957599999921e-07, -0.9999999999999685, 2.794247939999912e-08), (0.009999931922603816, 0.0014996401320274133, -0.12369999999999999), (0.0, 0.0, 0.0), -0.05235987755982989, 1.3089969389957472, 0.397478, 'sphere', (0.04), (-0.02, 0.0, -0.02), (-0.07156446033079357, 0.06196992338505823, -1.8462350402422587)),
    ('r_forearm', 'r_elbow_1', 'r_wrist_prosup', 'revolute', (-3.787620819999996e-08, 2.805196989999997e-08, 0.9999999999999989), (-0.014999869468812953, -0.001999649905318951, -0.05530006367251966), (0.0, 0.0, 0.0), -1.53588974175501, 1.53588974175501, 0.9032620000000001, 'cylinder', (0.05, 0.1581), (-0.005, 0.0, -0.04001), (0.0, 0.0, -1.8462350402422587)),
    ('r_wrist_1', 'r_forearm', 'r_wrist_pitch', 'revolute', (0.9999999999999989, -4.2105021699999954e-08, -2.4630485499999974e-08), (0.016299953353948633, -0.002007442890811839, -0.10749999999999998), (0.0, 0.0, 0.0), -1.2217304763960306, 0.4363323129985824, 0.0344005, 'cylinder', (0.011, 0.04), (-0.015, 0.0, 0.0), (3.0700281932589997, 1.3345926535897934, 0.11659265358979325)),
    ('r_hand', 'r_wrist_1', 'r_wrist_yaw', 'continuous', (-2.494957599999921e-07, 0.9999999999999685, -2.794247939999912e-08), (-0.016300122874272734, 0.0069993900510918194, 0.0), (0.0, 0.0, 0.0), None, None, 0.264229, 'box', (0.124, 0.0736, 0.1621), (0.025, 0.0, -0.08105), (0.0, 0.0, 0.0)),
    ('r_hand_frame', 'r_hand', 'r_hand_fixed_joint', 'fixed', X, (-0.0, 0.04, -0.08), (0.0, 0.0, 0.0), None, None, 0.0, 'none', (), O, O),
    ('l_shoulder_1', 'chest', 'l_shoulder_pitch', 'revolute', (0.0, 1.0, 0.0), (-0.03, 0.055555, 0.16), (0.25326164431680925, 0.0, -0.26179970938509745), -1.53588974175501, 0.22689280275926285, 1.45562, 'cylinder', (0.04, 0.1569), (0.0, 0.07445, 0.0), (0.19999999999999998, 1.5549999999999993, 1.840815419889917)),
    ('l_shoulder_2', 'l_shoulder_1', 'l_shoulder_roll', 'revolute', (0.9999999999999787, 2.0348256199999565e-07, -4.023023539999914e-08), (0.007489008185044645, 0.11150041046657978, 0.0004027858966975245), (-0.17453306234069357, -0.053747792579130614, 0.0), 0.20943951023931956, 2.792526803190927, 0.322126, 'sphere', (0.06), (0.0, 0.0, 0.0), (-0.0715644949880593, -0.06196998841864677, -1.2953574498236577)),
    ('l_shoulder_3', 'l_shoulder_2', 'l_arm_ft_sensor', 'fixed', X, (-0.004350133156978329, 3.632573233880443e-07, -0.05430003872406172), (0.0, 0.0, 0.0), None, None, 0.256128, 'cylinder', (0.03, 0.03), (0.0, 0.0, -0.01), (-0.0715644949880593, -0.06196998841864677, -1.2953574498236577)),
    ('l_upper_arm', 'l_shoulder_3', 'l_shoulder_yaw', 'revolute', (2.2276468299999976e-08, -4.393785119999995e-08, -0.9999999999999989), (0.0, -4.2345248449371375e-07, -0.02249994137312443), (0.0, 0.0, 0.0), -0.8726646259971648, 1.3962634015954636, 2.06334, 'cylinder', (0.05, 0.1581), (0.0, 0.0, -0.05705), (0.0, 0.0, -1.2953574498236577)),
    ('l_elbow_1', 'l_upper_arm', 'l_elbow', 'revolute', (-8.811821749999957e-08, -0.9999999999999951, 4.404734909999978e-08), (0.009999930234919404, -0.001499647423428896, -0.12369999999999999), (0.0, 0.0, 0.0), -0.05235987755982989, 1.3089969389957472, 0.230254, 'sphere', (0.04), (-0.02, 0.0, -0.02), (-0.0715644949880593, -0.06196998841864677, -1.2953574498236577)),
    ('l_forearm', 'l_elbow_1', 'l_wrist_prosup', 'revolute', (2.2276468299999976e-08, -4.393785119999995e-08, -0.9999999999999989), (-0.014999870654177704, 0.0019996435036348514, -0.055300063582479825), (0.0, 0.0, 0.0), -1.53588974175501, 1.53588974175501, 0.9079300000000001, 'cylinder', (0.05, 0.1581), (-0.005, 0.0, -0.04001), (0.0, 0.0, -1.2953574498236577)),
    ('l_wrist_1', 'l_forearm', 'l_wrist_pitch', 'revolute', (-0.9999999999999787, -2.0348256199999565e-07, 4.023023539999914e-08), (0.016600015934286182, 0.002006895218072541, -0.10749999999999998), (0.0, 0.0, 0.0), -1.2217304763960306, 0.4363323129985824, 0.0344005, 'cylinder', (0.011, 0.04), (-0.015, 0.0, 0.0), (3.0700281932589997, 1.3345926535897934, 0.11659265358979325)),
    ('l_hand', 'l_wrist_1', 'l_wrist_yaw', 'revolute', (8.811821749999957e-08, 0.9999999999999951, -4.404734909999978e-08), (-0.016300121744729387, -0.0069993926815711816, 0.0), (0.0, 0.0, 0.0), -0.2617993877991494, 0.6108652381980153, 0.263541, 'box', (0.124, 0.0736, 0.1621), (0.025, 0.0, -0.08105), (0.0, 0.0, 0.0)),
    ('l_hand_frame', 'l_hand', 'l_hand_fixed_joint', 'fixed', X, (-0.0, -0.04, -0.08), (0.0, 0.0, 0.0), None, None, 0.0, 'none', (), O, O),
    ('neck_1', 'chest', 'neck_fixed_joint', 'fixed', X, (-0.00378849, 0.0, 0.1652995), (0.0, 0.0, 0.0), None, None, 0.380603, 'cylinder', (0.033, 0.089), (0.004, 0.0, 0.03500000000000002), (-1.5707963267948968, 0.0, 0.0)),
    ('neck_2', 'neck_1', 'neck_pitch', 'revolute', (0.0, -1.0, 0.0), (0.00865, 0.0, 0.049000000000000016), (0.0, 0.0, 0.0), -0.5235987755982988, 0.3839724354387525, 0.125549, 'cylinder', (0.027, 0.013), (-0.02, 0.0, 0.015), (-1.5707963267948968, 0.0, -1.5707963267948968)),
    ('neck_3', 'neck_2', 'neck_roll', 'revolute', (1.0, 0.0, 0.0), (0.0, 0.0, 0.009500499999999995), (0.0, 0.0, 0.0), -0.3490658503988659, 0.3490658503988659, 0.190133, 'cylinder', (0.0225, 0.09), (0.0, 0.0, 0.028), (0.0, 0.0, -1.5707963267948968)),
    ('head', 'neck_3', 'neck_yaw', 'revolute', (-1.62554992e-21, -1.09999837e-15, 1.0), (0.0, 0.0, 0.06915000000000002), (0.0, 0.0, 0.0), -0.7853981633974483, 0.7853981633974483, 1.93676, 'sphere', (0.1), (0.0, 0.0, 0.025), (-1.5707963267948966, 0.0, -1.5707963267948966)),
    ('imu_frame', 'head', 'imu_frame_fixed_joint', 'fixed', X, (0.0034999999997785457, 0.0054999999863750895, 0.1013340000004441), (-3.141592653589793, 0.0, -1.570796326794897), None, None, 0.0, 'none', (), O, O),
    ('r_hip_1', 'root_link', 'r_hip_pitch', 'revolute', (0.0, -1.0, 0.0), (0.0216, -0.040549999999999996, 0.0), (0.0, 0.0, 0.0), -0.7853981633974483, 2.007128639793479, 2.50002, 'cylinder', (0.0535, 0.083652), (-0.01, -0.041826, -0.01), (1.5707963267948966, 1.5707963267948966, 0.0)),
    ('r_hip_2', 'r_hip_1', 'r_hip_roll', 'revolute', (-1.0, 0.0, 0.0), (-0.0473, -0.03310000000000001, -0.009000000000000008), (0.0, 0.0, 0.0), -0.17453292519943295, 2.007128639793479, 1.881, 'box', (0.0702, 0.1578, 0.1315), (0.02, 0.0, -0.02), (0.0, 0.0, -1.5707963267948966)),
    ('r_hip_3', 'r_hip_2', 'r_leg_ft_sensor', 'fixed', X, (0.036699999999999997, 0.0, -0.08969999999999995), (0.0, 0.0, 0.0), None, None, 2.29213, 'cylinder', (0.075, 0.216), (0.0, 0.0, -0.049999999999999996), (0.0, 0.0, -1.5707963267948966)),
    ('r_upper_leg', 'r_hip_3', 'r_hip_yaw', 'revolute', (0.0, 0.0, -1.0), (0.0, 0.015000000000000006, -0.07089999999999999), (0.0, 0.0, 0.0), -1.3962634015954636, 1.3962634015954636, 2.2571, 'box', (0.0908, 0.1598, 0.0878), (0.0, 0.0, -0.07), (-1.5707963267948966, 0.0, 0.0)),
    ('r_lower_leg', 'r_upper_leg', 'r_knee', 'revolute', (0.0, -1.0, 0.0), (0.015000000000000003, -0.0249, -0.10619999999999999), (0.0, 0.0, 0.0), -1.2217304763960306, 0.08726646259971647, 5.898710000000001, 'cylinder', (0.065, 0.2), (-0.02, 0.015, -0.13), (0.0, 0.0, -1.5707963267948966)),
    ('r_ankle_1', 'r_lower_leg', 'r_ankle_pitch', 'revolute', (0.0, 1.0, 0.0), (0.0, 0.0005000000000000004, -0.255989), (0.0, 0.0, 0.0), -0.7853981633974483, 0.7853981633974483, 0.366025, 'box', (0.085207, 0.0601674, 0.14254), (0.0, 0.01, -0.015), (0.0, 1.5707963267948966, 0.0)),
    ('r_ankle_2', 'r_ankle_1', 'r_ankle_roll', 'revolute', (-1.0, 0.0, 0.0), (-0.052750000000000005, 0.018200000000000008, -0.03500000000000003), (0.0, 0.0, 0.0), -0.4363323129985824, 0.4363323129985824, 1.06609, 'box', (0.0927, 0.0634, 0.2055), (0.06, 0.0, -0.014), (0.0, 1.5707963267948966, 0.0)),
    ('r_foot_front', 'r_ankle_2', 'r_foot_front_ft_sensor', 'fixed', X, (0.13525, 0.0, -0.06579999999999997), (0.0, 0.0, 0.0), None, None, 0.185773, 'box', (0.1, 0.117, 0.0103), (0.0, 0.0, 0.0), (0.0, 0.0, -1.5707963267948966)),
    ('r_foot_rear', 'r_ankle_2', 'r_foot_rear_ft_sensor', 'fixed', X, (0.016, 0.0, -0.06579999999999997), (0.0, 0.0, 0.0), None, None, 0.184841, 'box', (0.1, 0.117, 0.0103), (0.0, 0.0, 0.0), (0.0, 0.0, -1.5707963267948966)),
    ('r_sole', 'r_foot_rear', 'r_sole_fixed_joint', 'fixed', X, (0.05963000000000001, 0.0, 0.0), (0.0, 0.0, 0.0), None, None, 0.0, 'none', (), O, O),
    ('l_hip_1', 'root_link', 'l_hip_pitch', 'revolute', (0.0, -1.0, 0.0), (0.0216, 0.04045000000000001, 0.0), (0.0, 0.0, 0.0), -0.7853981633974483, 2.007128639793479, 2.48546, 'cylinder', (0.0535, 0.083652), (-0.01, 0.041826, -0.01), (1.5707963267948966, 1.5707963267948966, 0.0)),
    ('l_hip_2', 'l_hip_1', 'l_hip_roll', 'revolute', (1.0, 0.0, 0.0), (-0.04725, 0.0331, -0.009000000000000008), (0.0, 0.0, 0.0), -0.17453292519943295, 2.007128639793479, 1.8834, 'box', (0.0702, 0.1578, 0.1315), (0.02, 0.0, -0.02), (0.0, 0.0, -1.5707963267948966)),
    ('l_hip_3', 'l_hip_2', 'l_leg_ft_sensor', 'fixed', X, (0.036699999999999997, 0.0, -0.08969999999999995), (0.0, 0.0, 0.0), None, None, 2.29352, 'cylinder', (0.075, 0.216), (0.0, 0.0, -0.049999999999999996), (0.0, 0.0, -1.5707963267948966)),
    ('l_upper_leg', 'l_hip_3', 'l_hip_yaw', 'revolute', (0.0, 0.0, 1.0), (0.0, -0.015000000000000006, -0.07089999999999999), (0.0, 0.0, 0.0), -1.3962634015954636, 1.3962634015954636, 2.24396, 'box', (0.0908, 0.1598, 0.0878), (0.0, 0.0, -0.07), (-1.5707963267948966, 0.0, 0.0)),
    ('l_lower_leg', 'l_upper_leg', 'l_knee', 'revolute', (0.0, -1.0, 0.0), (0.015, 0.024900000000000012, -0.10619999999999999), (0.0, 0.0, 0.0), -1.2217304763960306, 0.08726646259971647, 5.66584, 'cylinder', (0.065, 0.2), (-0.02, -0.015, -0.13), (0.0, 0.0, -1.5707963267948966)),
    ('l_ankle_1', 'l_lower_leg', 'l_ankle_pitch', 'revolute', (0.0, 1.0, 0.0), (0.0, -0.0005000000000000004, -0.255989), (0.0, 0.0, 0.0), -0.7853981633974483, 0.7853981633974483, 0.366025, 'box', (0.085207, 0.0601674, 0.14254), (0.0, -0.01, -0.015), (0.0, 1.5707963267948966, 0.0)),
    ('l_ankle_2', 'l_ankle_1', 'l_ankle_roll', 'revolute', (1.0, 0.0, 0.0), (-0.052750000000000005, -0.018200000000000008, -0.03500000000000003), (0.0, 0.0, 0.0), -0.4363323129985824, 0.4363323129985824, 1.06953, 'box', (0.0927, 0.0634, 0.2055), (0.06, 0.0, -0.014), (0.0, 1.5707963267948966, 0.0)),
    ('l_foot_rear', 'l_ankle_2', 'l_foot_rear_ft_sensor', 'fixed', X, (0.016, 0.0, -0.06579999999999997), (0.0, 0.0, 0.0), None, None, 0.184608, 'box', (0.1, 0.117, 0.0103), (0.0, 0.0, 0.0), (0.0, 0.0, -1.5707963267948966)),
    ('l_sole', 'l_foot_rear', 'l_sole_fixed_joint', 'fixed', X, (0.05963, 0.0, 0.0), (0.0, 0.0, 0.0), None, None, 0.0, 'none', (), O, O),
    ('l_foot_front', 'l_ankle_2', 'l_foot_front_ft_sensor', 'fixed', X, (0.13524999999999998, 0.0, -0.06579999999999997), (0.0, 0.0, 0.0), None, None, 0.185074, 'box', (0.1, 0.117, 0.0103), (0.0, 0.0, 0.0), (0.0, 0.0, -1.5707963267948966)),
    ('base_link', 'root_link', 'base_link_fixed_joint', 'fixed', X, (0.0, 0.0, 0.0), (0.0, -0.0, 0.0), None, None, 0.0, 'none', (), O, O),)

#: The 25 joints the paper optimizes postures over (the others are locked at 0).
PAPER_JOINTS = (
    "torso_pitch", "torso_roll", "torso_yaw",
    "l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow", "l_wrist_prosup",
    "r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow", "r_wrist_prosup",
    "l_hip_pitch", "l_hip_roll", "l_hip_yaw", "l_knee", "l_ankle_pitch", "l_ankle_roll",
    "r_hip_pitch", "r_hip_roll", "r_hip_yaw", "r_knee", "r_ankle_pitch", "r_ankle_roll",
)
# fmt: on

#: The paper's 8 symmetric length multipliers, in design-vector order.
PAPER_DESIGN_GROUPS = (
    DesignGroup("upper_arm", ("r_upper_arm", "l_upper_arm")),
    DesignGroup("forearm", ("r_forearm", "l_forearm")),
    DesignGroup("thigh", ("r_hip_3", "l_hip_3")),
    DesignGroup("shin", ("r_lower_leg", "l_lower_leg")),
    DesignGroup("root_link", ("root_link",)),
    DesignGroup("torso_1", ("torso_1",)),
    DesignGroup("torso_2", ("torso_2",)),
    DesignGroup("chest", ("chest",)),
)

SOLE_SIZE = (0.2, 0.117)  # m, length x width of each foot's contact rectangle (front + rear plates)


@functools.lru_cache(maxsize=4)
def _full_robot(dtype_name: str) -> Model:
    names = [row[0] for row in _LINKS]
    index = {n: i for i, n in enumerate(names)}
    L = len(_LINKS)
    parents, jnames, jtypes, axes, vshapes = [], [], [], [], []
    joint_pos, joint_rot = np.zeros((L, 3)), np.zeros((L, 3, 3))
    mass, inertia = np.zeros(L), np.zeros((L, 3, 3))
    vsize, vpos, vrot = np.zeros((L, 3)), np.zeros((L, 3)), np.zeros((L, 3, 3))
    lower, upper = [], []
    for i, (_name, parent, joint, jtype, axis, jxyz, jrpy, lo, hi, m, shape, size, vxyz, vrpy) in enumerate(_LINKS):
        parents.append(-1 if parent is None else index[parent])
        jnames.append(joint)
        jtypes.append(jtype)
        axes.append(tuple(float(a) for a in np.asarray(axis) / np.linalg.norm(axis)))
        vshapes.append(shape)
        joint_pos[i], joint_rot[i] = jxyz, rpy_to_matrix(jrpy)
        size = np.atleast_1d(np.asarray(size, dtype=float))
        vsize[i, : len(size)] = size
        vpos[i], vrot[i] = vxyz, rpy_to_matrix(vrpy)
        mass[i] = m
        if shape != "none" and m > 0:
            diag = np.asarray(shapes.inertia_diagonal(shape, np.asarray(vsize[i]), np.asarray(m)))
            inertia[i] = vrot[i] @ np.diag(diag) @ vrot[i].T
        if jtype in ("revolute", "prismatic"):
            lower.append(lo)
            upper.append(hi)
        elif jtype == "continuous":
            lower.append(-np.inf)
            upper.append(np.inf)
    topo = Topology(
        name="stickbot",
        link_names=tuple(names),
        parents=tuple(parents),
        joint_names=tuple(jnames),
        joint_types=tuple(jtypes),
        joint_axes=tuple(axes),
        visual_shapes=tuple(vshapes),
        floating_base=True,
    )
    D = topo.num_dofs
    params = make_params(
        L, D, dtype=np.dtype(dtype_name),
        joint_pos=joint_pos, joint_rot=joint_rot, mass=mass, com=vpos, inertia=inertia,
        visual_size=vsize, visual_pos=vpos, visual_rot=vrot,
        lower=np.asarray(lower), upper=np.asarray(upper),
        effort=np.full(D, EFFORT), velocity=np.full(D, VELOCITY),
    )  # fmt: skip
    return Model(topo, params)


def _dtype(dtype) -> str:
    return np.dtype(dtype or jax.dtypes.canonicalize_dtype(np.float64)).name


def stickbot(joints: tuple[str, ...] | None = PAPER_JOINTS, dtype=None) -> Model:
    """The default robot (48 links; base ``root_link``, floating).

    Args:
        joints: joints kept movable (others locked at 0); ``None`` keeps all 32.
        dtype: float32 or float64 (default: JAX's default float).
    """
    model = _full_robot(_dtype(dtype))
    return model if joints is None else reduce_model(model, joints)


def stickbot_design_space(model: Model | None = None, lower: float = 0.6, upper: float = 1.8) -> DesignSpace:
    """The paper's 8-parameter length design space on the default robot."""
    model = stickbot() if model is None else model
    return DesignSpace(model, PAPER_DESIGN_GROUPS).with_bounds(lower, upper)
