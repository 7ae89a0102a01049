#pragma once
// How the IMU sits on the hinged surface.
#include <Eigen/Core>

namespace rams::sim {

struct Mounting {
  // Direction of the hinge axis in the IMU frame B (normalised by the simulator). The reported true angle is
  // about this axis turned to the paper's sign convention (§2.1: v_x >= 0; v_y > 0 when v_x == 0).
  // Default: the axis of the paper's Fig. 11.
  Eigen::Vector3d axis_in_body{0.1734, 0.9835, -0.0523};
  double axis_elevation = 0;   // rad, angle of the hinge axis above the horizontal plane (0 = horizontal hinge)
  double initial_angle = 0;    // rad, where the surface stands about the hinge at θ = 0 (picks the point of the
                               //   gravity circle the profile starts from); 0 = B's reference direction level
  Eigen::Vector3d lever_arm = Eigen::Vector3d::Zero();  // m, IMU position relative to the nearest point on the
                                                        //   hinge axis, in B (tangential and centripetal terms)
  double gravity = 9.80665;    // m/s², local gravity magnitude

  // The axes the paper's RAMS estimated in its three turntable tests (Table 4); test is 1, 2 or 3.
  static Mounting table4(int test) {
    Mounting mounting;
    if (test == 1) mounting.axis_in_body = {0.9932, -0.1044, 0.0523};
    if (test == 2) mounting.axis_in_body = {0.1043, 0.9921, -0.0698};
    if (test == 3) mounting.axis_in_body = {0.8070, -0.5864, 0.0698};
    return mounting;
  }
};

}  // namespace rams::sim
