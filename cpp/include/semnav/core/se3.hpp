#pragma once
// Rigid transforms. Convention for the whole code base: T_a_b maps coordinates of frame b
// into frame a, p_a = T_a_b * p_b. A camera pose in the world is T_w_c; tracking estimates
// T_c_w (world to camera) because projection needs it.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace semnav {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;
using SE3 = Eigen::Isometry3d;

/// Skew-symmetric matrix [v]x with [v]x w = v x w.
Mat3 hat(const Vec3& v);

/// Rotation from an axis-angle vector (Rodrigues), so3 exponential map.
Mat3 so3_exp(const Vec3& omega);

/// Axis-angle vector of a rotation, so3 logarithm.
Vec3 so3_log(const Mat3& R);

/// SE3 exponential of xi = (rho, omega): translation part first, rotation second.
SE3 se3_exp(const Vec6& xi);

/// SE3 logarithm, inverse of se3_exp.
Vec6 se3_log(const SE3& T);

/// Re-orthonormalise the rotation part (guards against drift after many compositions).
SE3 normalized(const SE3& T);

}  // namespace semnav
