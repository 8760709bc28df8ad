#pragma once
#include "semnav/core/se3.hpp"

namespace semnav {

/// Linear (DLT) triangulation of one point from two views. `x1`, `x2` are normalised image
/// coordinates ((u - cx) / fx, (v - cy) / fy); T_ci_w map world to each camera. Returns false
/// for a degenerate or infinitely distant solution.
bool triangulate(const Vec2& x1, const Vec2& x2, const SE3& T_c1_w, const SE3& T_c2_w, Vec3& p_w);

}  // namespace semnav
