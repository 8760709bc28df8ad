#include "semnav/core/se3.hpp"

#include <cmath>

namespace semnav {

Mat3 hat(const Vec3& v) {
    Mat3 m;
    m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
    return m;
}

Mat3 so3_exp(const Vec3& omega) {
    const double theta = omega.norm();
    if (theta < 1e-10) return Mat3::Identity() + hat(omega);
    return Eigen::AngleAxisd(theta, omega / theta).toRotationMatrix();
}

Vec3 so3_log(const Mat3& R) {
    const Eigen::AngleAxisd aa(R);
    return aa.angle() * aa.axis();
}

namespace {
// Left Jacobian of SO3 and its inverse, needed for the translation part of exp/log.
Mat3 left_jacobian(const Vec3& omega) {
    const double theta = omega.norm();
    const Mat3 W = hat(omega);
    if (theta < 1e-6) return Mat3::Identity() + 0.5 * W;
    const double t2 = theta * theta;
    return Mat3::Identity() + (1 - std::cos(theta)) / t2 * W +
           (theta - std::sin(theta)) / (t2 * theta) * W * W;
}
}  // namespace

SE3 se3_exp(const Vec6& xi) {
    const Vec3 rho = xi.head<3>();
    const Vec3 omega = xi.tail<3>();
    SE3 T = SE3::Identity();
    T.linear() = so3_exp(omega);
    T.translation() = left_jacobian(omega) * rho;
    return T;
}

Vec6 se3_log(const SE3& T) {
    Vec6 xi;
    const Vec3 omega = so3_log(T.linear());
    xi.tail<3>() = omega;
    xi.head<3>() = left_jacobian(omega).inverse() * T.translation();
    return xi;
}

SE3 normalized(const SE3& T) {
    SE3 out = T;
    out.linear() = Eigen::Quaterniond(T.linear()).normalized().toRotationMatrix();
    return out;
}

}  // namespace semnav
