#include "semnav/geometry/triangulation.hpp"

#include <Eigen/SVD>

namespace semnav {

bool triangulate(const Vec2& x1, const Vec2& x2, const SE3& T_c1_w, const SE3& T_c2_w, Vec3& p_w) {
    const Eigen::Matrix<double, 3, 4> P1 = T_c1_w.matrix().topRows<3>();
    const Eigen::Matrix<double, 3, 4> P2 = T_c2_w.matrix().topRows<3>();
    Eigen::Matrix4d A;
    A.row(0) = x1.x() * P1.row(2) - P1.row(0);
    A.row(1) = x1.y() * P1.row(2) - P1.row(1);
    A.row(2) = x2.x() * P2.row(2) - P2.row(0);
    A.row(3) = x2.y() * P2.row(2) - P2.row(1);
    const Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
    const Eigen::Vector4d h = svd.matrixV().col(3);
    if (std::abs(h(3)) < 1e-12) return false;
    p_w = h.head<3>() / h(3);
    return p_w.allFinite();
}

}  // namespace semnav
