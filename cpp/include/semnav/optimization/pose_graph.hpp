#pragma once
#include <vector>

#include "semnav/core/se3.hpp"

namespace semnav {

/// A relative-pose constraint between nodes i and j: T_i_j = T_i_w * T_j_w^-1 (world-to-camera
/// poses, as keyframes store them).
struct PoseGraphEdge {
    size_t i, j;
    SE3 T_i_j;
    double weight = 1.0;
};

/// Pose-graph optimisation (the essential graph of a loop correction, RGB-D: SE3, no scale):
/// moves the poses T_c_w so the edges agree, holding the `fixed` ones; the residual of an
/// edge is (angle-axis of R_meas^T R_ij, t_ij - t_meas), times sqrt(weight). Ceres, LM.
std::vector<SE3> optimize_pose_graph(const std::vector<SE3>& T_c_w, const std::vector<PoseGraphEdge>& edges,
                                     const std::vector<bool>& fixed, int iterations = 20);

}  // namespace semnav
