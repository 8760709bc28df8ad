#include "semnav/optimization/local_bundle_adjustment.hpp"

#include <functional>

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <array>
#include <mutex>
#include <optional>
#include <shared_mutex>

#include "semnav/core/chi2.hpp"
#include "semnav/core/log.hpp"

namespace semnav {
namespace {

// Residual of one observation: whitened (u, v[, u_right]) minus the projection of the point
// by the pose block [angle-axis(3), t(3)] of T_c_w.
template <int kResiduals>
struct RgbdReprojection {
    double u, v, u_right, whitening, fx, fy, cx, cy, bf;
    double depth_whitening = 0;  ///< 1 / disparity sigma; 0: ORB-SLAM's u_right residual

    template <typename T>
    bool operator()(const T* pose, const T* point, T* residual) const {
        T p[3];
        ceres::AngleAxisRotatePoint(pose, point, p);
        p[0] += pose[3];
        p[1] += pose[4];
        p[2] += pose[5];
        const T iz = T(1.0) / p[2];
        const T u_hat = T(fx) * p[0] * iz + T(cx);
        const T v_hat = T(fy) * p[1] * iz + T(cy);
        residual[0] = T(whitening) * (T(u) - u_hat);
        residual[1] = T(whitening) * (T(v) - v_hat);
        if constexpr (kResiduals == 3) {
            if (depth_whitening > 0)  // the disparity bf / z, with the sensor's depth noise
                residual[2] = T(depth_whitening) * (T(u - u_right) - T(bf) * iz);
            else
                residual[2] = T(whitening) * (T(u_right) - (u_hat - T(bf) * iz));
        }
        return true;
    }
};

struct Observation {
    KeyFrame* keyframe;
    std::shared_ptr<MapPoint> point;
    size_t index;
    double* pose;
    double* position;
    bool stereo;
    ceres::ResidualBlockId block = nullptr;
    bool outlier = false;
};

/// Stops a solve when `abort` is set. An interrupted local BA (a newer keyframe waits) keeps
/// what it solved, after at least one iteration; Ceres's SOLVER_ABORT would hand the
/// parameters back as they were and the iterations would be lost. A global BA asked to stop
/// leaves them so.
class AbortCallback : public ceres::IterationCallback {
public:
    AbortCallback(const std::atomic<bool>* abort, bool keep_progress) : abort_(abort), keep_progress_(keep_progress) {}
    ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
        if (!abort_ || !abort_->load()) return ceres::SOLVER_CONTINUE;
        if (!keep_progress_) return ceres::SOLVER_ABORT;
        return summary.iteration >= 1 ? ceres::SOLVER_TERMINATE_SUCCESSFULLY : ceres::SOLVER_CONTINUE;
    }

private:
    const std::atomic<bool>* abort_;
    bool keep_progress_;
};

std::array<double, 6> to_block(const SE3& T_c_w) {
    const Vec3 aa = so3_log(T_c_w.linear());
    const Vec3 t = T_c_w.translation();
    return {aa.x(), aa.y(), aa.z(), t.x(), t.y(), t.z()};
}

SE3 from_block(const std::array<double, 6>& b) {
    SE3 T = SE3::Identity();
    T.linear() = so3_exp(Vec3(b[0], b[1], b[2]));
    T.translation() = Vec3(b[3], b[4], b[5]);
    return T;
}

double depth_in_camera(const Observation& o) {
    double R[9];
    ceres::AngleAxisToRotationMatrix(o.pose, R);  // column-major
    return R[2] * o.position[0] + R[5] * o.position[1] + R[8] * o.position[2] + o.pose[5];
}

bool is_outlier(ceres::Problem& problem, const Observation& o) {
    double residuals[3];
    double cost = 0;
    problem.EvaluateResidualBlock(o.block, false, &cost, residuals, nullptr);
    return depth_in_camera(o) <= 0 || 2.0 * cost > (o.stereo ? kChi2Stereo : kChi2Mono);
}

}  // namespace

// Above this many optimised keyframes the reduced camera matrix is factored sparse: dense
// Schur's cost grows with their cube. On benchmarks/global_ba.py's walks the instruction
// counts break even near 100 keyframes and wall time between 100 and 200.
constexpr size_t kDenseSchurMaxKeyframes = 150;

BaLinearSolver solver_for(size_t keyframes) {
    static const bool sparse_available =
        ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::Solver::Options().sparse_linear_algebra_library_type);
    return keyframes > kDenseSchurMaxKeyframes && sparse_available ? BaLinearSolver::SparseSchur
                                                                   : BaLinearSolver::DenseSchur;
}

namespace {

/// Fills the window (keyframes to optimise, each marked with the token); false: nothing to do.
using WindowSelector = std::function<bool(std::vector<KeyFrame*>& window, uint64_t token)>;

LocalBundleAdjustmentResult adjust(Map& map, const WindowSelector& select, const PinholeCamera& camera,
                                   const ScalePyramid& pyramid, const std::atomic<bool>* abort, int iterations,
                                   const std::function<void(const KeyframeMoves&)>& on_moved = {},
                                   std::optional<uint32_t> whole_map = std::nullopt,
                                   BaLinearSolver solver = BaLinearSolver::Automatic) {
    static std::atomic<uint64_t> next_token{1};
    const uint64_t token = next_token++;
    LocalBundleAdjustmentResult result;

    std::map<KeyFrame*, std::array<double, 6>, KeyFrameIdLess> poses;
    std::vector<KeyFrame*> window, fixed;
    std::vector<std::shared_ptr<MapPoint>> points;
    std::vector<std::array<double, 3>> positions;
    std::vector<Observation> observations;
    {
        std::shared_lock<std::shared_mutex> lock(map.update_mutex());
        if (!select(window, token)) return result;
        for (KeyFrame* kf : window) {
            for (const auto& p : kf->points()) {
                if (!p || p->is_bad() || p->is_dynamic() || p->ba_window == token) continue;
                p->ba_window = token;
                points.push_back(p);
            }
        }
        for (const auto& p : points)
            for (const auto& [kf, index] : p->observations())
                if (kf->ba_window != token && kf->ba_fixed != token && !kf->is_bad()) {
                    kf->ba_fixed = token;
                    fixed.push_back(kf);
                }
        for (KeyFrame* kf : window) poses[kf] = to_block(kf->T_c_w());
        for (KeyFrame* kf : fixed) poses[kf] = to_block(kf->T_c_w());
        positions.resize(points.size());
        observations.reserve(points.size() * 3);
        for (size_t k = 0; k < points.size(); ++k) {
            const Vec3& p = points[k]->position();
            positions[k] = {p.x(), p.y(), p.z()};
            for (const auto& [kf, index] : points[k]->observations()) {
                auto it = poses.find(kf);
                if (it == poses.end()) continue;
                observations.push_back({kf, points[k], index, it->second.data(), positions[k].data(),
                                        kf->features().u_right[index] >= 0});
            }
        }
    }
    result.keyframes = static_cast<int>(window.size());
    result.fixed_keyframes = static_cast<int>(fixed.size());
    result.points = static_cast<int>(points.size());
    result.observations = static_cast<int>(observations.size());
    if (window.size() < 2 || observations.empty()) return result;

    ceres::Problem::Options problem_options;
    problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    ceres::HuberLoss loss_stereo(std::sqrt(kChi2Stereo)), loss_mono(std::sqrt(kChi2Mono));
    // With a depth noise model, a stereo observation whose depth disagrees but whose pixel
    // agrees is a bad depth reading (an edge, a reflection), not a bad match: it goes on as a
    // 2D observation instead of leaving the map.
    const auto add_block = [&](Observation& o) {
        const cv::KeyPoint& kp = o.keyframe->features().keypoints[o.index];
        const double whitening = 1.0 / pyramid.scale[kp.octave];
        const double ur = o.keyframe->features().u_right[o.index];
        if (o.stereo) {
            const double sigma = o.keyframe->features().disparity_sigma(o.index, camera);
            auto* cost = new ceres::AutoDiffCostFunction<RgbdReprojection<3>, 3, 6, 3>(new RgbdReprojection<3>{
                kp.pt.x, kp.pt.y, ur, whitening, camera.fx, camera.fy, camera.cx, camera.cy, camera.bf(),
                sigma > 0 ? 1.0 / sigma : 0.0});
            o.block = problem.AddResidualBlock(cost, &loss_stereo, o.pose, o.position);
        } else {
            auto* cost = new ceres::AutoDiffCostFunction<RgbdReprojection<2>, 2, 6, 3>(new RgbdReprojection<2>{
                kp.pt.x, kp.pt.y, 0.0, whitening, camera.fx, camera.fy, camera.cx, camera.cy, camera.bf()});
            o.block = problem.AddResidualBlock(cost, &loss_mono, o.pose, o.position);
        }
    };
    const auto only_depth_disagrees = [&](const Observation& o) {
        if (!o.stereo || !(o.keyframe->features().disparity_sigma(o.index, camera) > 0)) return false;
        if (depth_in_camera(o) <= 0) return false;  // behind the camera: a mirrored pixel may agree
        double r[3];
        double cost = 0;
        problem.EvaluateResidualBlock(o.block, false, &cost, r, nullptr);
        return r[0] * r[0] + r[1] * r[1] <= kChi2Mono;
    };
    for (Observation& o : observations) add_block(o);
    // Gauge: fixed keyframes anchor the window; without any, the first keyframe of the map
    // or else the oldest in the window is held.
    for (KeyFrame* kf : fixed) problem.SetParameterBlockConstant(poses[kf].data());
    for (KeyFrame* kf : window)
        if (kf->is_origin()) problem.SetParameterBlockConstant(poses[kf].data());
    if (fixed.empty()) problem.SetParameterBlockConstant(poses.begin()->second.data());

    AbortCallback callback(abort, !whole_map);
    ceres::Solver::Options options;
    if (solver == BaLinearSolver::Automatic) solver = solver_for(window.size());
    options.linear_solver_type = solver == BaLinearSolver::SparseSchur ? ceres::SPARSE_SCHUR : ceres::DENSE_SCHUR;
    options.num_threads = 1;
    options.callbacks.push_back(&callback);
    options.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    options.max_num_iterations = 5;
    ceres::Solve(options, &problem, &summary);
    const auto interrupted = [&summary] {
        return summary.termination_type == ceres::USER_FAILURE || summary.termination_type == ceres::USER_SUCCESS;
    };
    result.aborted = interrupted();
    result.solver_used = summary.linear_solver_type_used == ceres::SPARSE_SCHUR ? BaLinearSolver::SparseSchur
                                                                                : BaLinearSolver::DenseSchur;
    // A solve that failed outright (no usable solution) would judge outliers at its start.
    const auto failed = [&summary, &result] {
        result.failed = !result.aborted && !summary.IsSolutionUsable();
        if (result.failed) log(LogLevel::Warning, "bundle adjustment failed: " + summary.message);
        return result.failed;
    };
    if (failed()) return result;
    const bool stopped_in_first_pass = result.aborted;
    if (!stopped_in_first_pass) {
        for (Observation& o : observations) {
            if (!is_outlier(problem, o)) continue;
            const bool demote = only_depth_disagrees(o);
            problem.RemoveResidualBlock(o.block);
            o.outlier = !demote;
            if (demote) {
                o.stereo = false;
                add_block(o);
            }
        }
        options.max_num_iterations = iterations;
        ceres::Solve(options, &problem, &summary);
        result.aborted = interrupted();
        if (failed()) return result;
    }
    // What the solution written back leaves gross is not kept as if it fitted; after a local BA
    // cut short in its first pass too (it kept its progress; ORB-SLAM's outlier check after a
    // forced stop). A global BA stopped then changes nothing.
    if (!(stopped_in_first_pass && whole_map))
        for (Observation& o : observations)
            if (!o.outlier && is_outlier(problem, o) && !only_depth_disagrees(o)) o.outlier = true;

    std::unique_lock<std::shared_mutex> lock(map.update_mutex());
    for (Observation& o : observations) {
        if (!o.outlier) continue;
        if (o.point->is_bad() || o.keyframe->is_bad() || o.keyframe->point(o.index) != o.point) continue;
        o.keyframe->set_point(o.index, nullptr);
        o.point->erase_observation(o.keyframe);
        ++result.outliers_removed;
        if (o.point->num_observations() == 0) map.erase_point(o.point);
    }
    KeyframeMoves moves;
    for (KeyFrame* kf : window) {
        if (kf->is_bad()) continue;
        const SE3 old_T_c_w = kf->T_c_w();
        kf->set_pose(from_block(poses[kf]));
        if (on_moved || whole_map) moves.record(*kf, old_T_c_w);
    }
    // The whole map was solved with the lock free: what tracking added meanwhile follows.
    if (whole_map) result.keyframes_carried = carry_unlisted_keyframes(map, *whole_map, moves, pyramid);
    for (size_t k = 0; k < points.size(); ++k) {
        if (points[k]->is_bad()) continue;
        points[k]->set_position(Vec3(positions[k][0], positions[k][1], positions[k][2]));
        points[k]->update_normal_and_depth(pyramid);
    }
    if (on_moved) on_moved(moves);
    return result;
}

}  // namespace

LocalBundleAdjustmentResult local_bundle_adjustment(Map& map, KeyFrame& keyframe, const PinholeCamera& camera,
                                                    const ScalePyramid& pyramid, const std::atomic<bool>* abort,
                                                    int extra_keyframes) {
    const auto select = [&keyframe, extra_keyframes](std::vector<KeyFrame*>& window, uint64_t token) {
        if (keyframe.is_bad()) return false;
        window.push_back(&keyframe);
        keyframe.ba_window = token;
        for (const auto& [kf, weight] : keyframe.connections()) {
            if (kf->is_bad()) continue;
            kf->ba_window = token;
            window.push_back(kf);
        }
        // Second-order neighbours widen the window a little, tying it to older parts of the map.
        const size_t direct = window.size(), limit = direct + static_cast<size_t>(std::max(0, extra_keyframes));
        for (size_t k = 1; k < direct && window.size() < limit; ++k) {
            for (KeyFrame* n : window[k]->best_covisible(5)) {
                if (n->is_bad() || n->ba_window == token || window.size() >= limit) continue;
                n->ba_window = token;
                window.push_back(n);
            }
        }
        return true;
    };
    return adjust(map, select, camera, pyramid, abort, 10);
}

LocalBundleAdjustmentResult global_bundle_adjustment(Map& map, uint32_t map_id, const PinholeCamera& camera,
                                                     const ScalePyramid& pyramid,
                                                     const GlobalBundleAdjustmentOptions& options) {
    const auto select = [&map, map_id](std::vector<KeyFrame*>& window, uint64_t token) {
        for (const auto& kf : map.keyframes_of(map_id)) {
            if (kf->is_bad()) continue;
            kf->ba_window = token;
            window.push_back(kf.get());
        }
        return window.size() >= 2;
    };
    return adjust(map, select, camera, pyramid, options.abort, options.iterations, options.on_moved, map_id,
                  options.solver);
}

}  // namespace semnav
