#include "semnav/optimization/pose_graph.hpp"

#include <array>

#include <ceres/ceres.h>
#include <ceres/rotation.h>

namespace semnav {
namespace {

// Pose block: angle-axis (3) and translation (3) of T_c_w.
struct RelativePoseError {
    double q_meas[4];  // w, x, y, z
    double t_meas[3];
    double sqrt_weight;

    template <typename T>
    bool operator()(const T* pose_i, const T* pose_j, T* residual) const {
        T q_i[4], q_j[4];
        ceres::AngleAxisToQuaternion(pose_i, q_i);
        ceres::AngleAxisToQuaternion(pose_j, q_j);
        const T q_j_inv[4] = {q_j[0], -q_j[1], -q_j[2], -q_j[3]};
        T q_ij[4];
        ceres::QuaternionProduct(q_i, q_j_inv, q_ij);
        // t_ij = t_i - R_ij t_j
        T rotated[3];
        const T t_j[3] = {pose_j[3], pose_j[4], pose_j[5]};
        ceres::QuaternionRotatePoint(q_ij, t_j, rotated);
        const T q_meas_inv[4] = {T(q_meas[0]), T(-q_meas[1]), T(-q_meas[2]), T(-q_meas[3])};
        T q_err[4];
        ceres::QuaternionProduct(q_meas_inv, q_ij, q_err);
        T aa[3];
        ceres::QuaternionToAngleAxis(q_err, aa);
        for (int k = 0; k < 3; ++k) {
            residual[k] = T(sqrt_weight) * aa[k];
            residual[3 + k] = T(sqrt_weight) * (pose_i[3 + k] - rotated[k] - T(t_meas[k]));
        }
        return true;
    }
};

std::array<double, 6> to_block(const SE3& T) {
    const Vec3 aa = so3_log(T.linear());
    return {aa.x(), aa.y(), aa.z(), T.translation().x(), T.translation().y(), T.translation().z()};
}

}  // namespace

std::vector<SE3> optimize_pose_graph(const std::vector<SE3>& T_c_w, const std::vector<PoseGraphEdge>& edges,
                                     const std::vector<bool>& fixed, int iterations) {
    std::vector<std::array<double, 6>> blocks;
    blocks.reserve(T_c_w.size());
    for (const SE3& T : T_c_w) blocks.push_back(to_block(T));
    ceres::Problem problem;
    for (const PoseGraphEdge& e : edges) {
        const Eigen::Quaterniond q(e.T_i_j.linear());
        auto* cost = new ceres::AutoDiffCostFunction<RelativePoseError, 6, 6, 6>(new RelativePoseError{
            {q.w(), q.x(), q.y(), q.z()},
            {e.T_i_j.translation().x(), e.T_i_j.translation().y(), e.T_i_j.translation().z()},
            std::sqrt(e.weight)});
        problem.AddResidualBlock(cost, nullptr, blocks[e.i].data(), blocks[e.j].data());
    }
    for (size_t k = 0; k < blocks.size(); ++k)
        if (fixed[k] && problem.HasParameterBlock(blocks[k].data())) problem.SetParameterBlockConstant(blocks[k].data());
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    options.max_num_iterations = iterations;
    options.num_threads = 1;
    options.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    std::vector<SE3> out;
    out.reserve(blocks.size());
    for (const auto& b : blocks) {
        SE3 T = SE3::Identity();
        T.linear() = so3_exp(Vec3(b[0], b[1], b[2]));
        T.translation() = Vec3(b[3], b[4], b[5]);
        out.push_back(T);
    }
    return out;
}

}  // namespace semnav
