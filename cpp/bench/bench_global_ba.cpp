// A loop correction's stages at the sizes a wearer's walk reaches: the global bundle
// adjustment (dense against sparse Schur), the pose graph, and the write under the map's
// exclusive lock, the only part that holds tracking up.
//
//   semnav_bench_global_ba [google-benchmark flags]
//   semnav_bench_global_ba --check N     one adjustment of an N-keyframe walk with each solver;
//                                        fails unless both reach the same poses (ctest runs it)
//   semnav_bench_global_ba --once N dense|sparse   one adjustment (for callgrind's counts)
//
// The map is a walk down a corridor 3 m wide, a keyframe every 0.25 m (about what the
// mapper keeps at walking pace), the walls and floor textured with points; every keyframe
// sees the points 0.5-5 m ahead of it with half-pixel noise and depth, as the RGB-D tracker
// makes them. The poses and points start perturbed (3 mm, 0.1 degree; 5 mm), so each run
// solves the same problem from the same start.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstring>
#include <random>
#include <string>

#include "semnav/map/keyframe_moves.hpp"
#include "semnav/map/map.hpp"
#include "semnav/optimization/local_bundle_adjustment.hpp"
#include "semnav/optimization/pose_graph.hpp"
#include "../tests/synthetic.hpp"  // the test camera

namespace {

using namespace semnav;

constexpr double kKeyframeStepM = 0.25, kPointsPerMetre = 120;

struct Walk {
    PinholeCamera camera;
    ScalePyramid pyramid;
    Map map;
    std::vector<std::shared_ptr<KeyFrame>> keyframes;
    std::vector<SE3> true_T_c_w;
    int observations = 0;
};

PinholeCamera walk_camera() {
    PinholeCamera camera = test::test_camera();  // 640x480, f 525
    camera.depth_noise = 0.0;  // the right coordinate carries the keypoint noise (ORB-SLAM's model)
    return camera;
}

/// Camera looking down +z (the corridor), walking along it with a slight sway.
SE3 pose_at(int k) {
    const double z = kKeyframeStepM * k;
    Vec6 xi;  // (translation, rotation) of T_w_c: a little pitch and yaw
    xi << 0.0, 0.0, 0.0, 0.02 * std::sin(0.3 * k), 0.05 * std::sin(0.17 * k), 0.0;
    SE3 T_w_c = se3_exp(xi);
    T_w_c.translation() = Vec3(0.1 * std::sin(0.21 * k), 0.0, z);
    return T_w_c.inverse();
}

std::unique_ptr<Walk> make_walk(int keyframes) {
    auto w = std::make_unique<Walk>();
    w->camera = walk_camera();
    std::mt19937 rng(3);
    const double length = kKeyframeStepM * keyframes + 6.0;
    std::uniform_real_distribution<double> along(0.0, length), across(-1.5, 1.5), height(-1.2, 1.2), side(0, 1);
    std::vector<Vec3> points;
    for (int i = 0; i < static_cast<int>(length * kPointsPerMetre); ++i) {
        const double pick = side(rng);  // left wall, right wall, floor
        if (pick < 0.4) points.emplace_back(-1.5, height(rng), along(rng));
        else if (pick < 0.8) points.emplace_back(1.5, height(rng), along(rng));
        else points.emplace_back(across(rng), 1.2, along(rng));
    }
    std::normal_distribution<double> noise(0, 0.5);
    std::vector<std::vector<int>> keypoint_of(keyframes, std::vector<int>(points.size(), -1));
    for (int k = 0; k < keyframes; ++k) {
        const SE3 T_c_w = pose_at(k);
        w->true_T_c_w.push_back(T_c_w);
        auto f = std::make_shared<FrameFeatures>();
        const double z_here = kKeyframeStepM * k;
        for (size_t i = 0; i < points.size(); ++i) {
            if (points[i].z() < z_here || points[i].z() > z_here + 6) continue;
            const Vec3 p = T_c_w * points[i];
            if (p.z() < 0.5 || p.z() > 5.0) continue;
            const Vec2 uv = w->camera.project(p);
            if (!w->camera.in_image(uv, 10)) continue;
            keypoint_of[k][i] = static_cast<int>(f->keypoints.size());
            f->keypoints.emplace_back(cv::Point2f(uv.x() + noise(rng), uv.y() + noise(rng)), 31, 0, 1, 0);
            f->depth.push_back(static_cast<float>(p.z()));
            f->u_right.push_back(static_cast<float>(uv.x() - w->camera.bf() / p.z() + noise(rng)));
        }
        f->descriptors = cv::Mat::zeros(static_cast<int>(f->keypoints.size()), 32, CV_8U);
        w->keyframes.push_back(w->map.create_keyframe(k, 0.5 * k, T_c_w, f));
    }
    std::normal_distribution<double> pose_noise(0, 0.003), angle_noise(0, 0.1 * M_PI / 180), point_noise(0, 0.005);
    for (size_t i = 0; i < points.size(); ++i) {
        std::shared_ptr<MapPoint> point;
        for (int k = 0; k < keyframes; ++k) {
            const int index = keypoint_of[k][i];
            if (index < 0) continue;
            const Vec3 start = points[i] + Vec3(point_noise(rng), point_noise(rng), point_noise(rng));
            if (!point) point = w->map.create_point(start, w->keyframes[k].get(), index, w->pyramid);
            else point->add_observation(w->keyframes[k].get(), index);
            w->keyframes[k]->set_point(index, point);
            ++w->observations;
        }
    }
    for (auto& kf : w->keyframes) kf->update_connections();
    for (int k = 1; k < keyframes; ++k) {  // keyframe 0 is the map's origin, the gauge
        Vec6 d;
        d << pose_noise(rng), pose_noise(rng), pose_noise(rng), angle_noise(rng), angle_noise(rng), angle_noise(rng);
        w->keyframes[k]->set_pose(se3_exp(d) * w->true_T_c_w[k]);
    }
    return w;
}

// The loop's global BA (10 iterations after the outlier pass) with a forced factorisation.
GlobalBundleAdjustmentOptions bench_options(BaLinearSolver solver) {
    GlobalBundleAdjustmentOptions options;
    options.iterations = 10;
    options.solver = solver;
    return options;
}

std::vector<SE3> poses(const Walk& w) {
    std::vector<SE3> T_c_w;
    for (const auto& kf : w.keyframes) T_c_w.push_back(kf->T_c_w());
    return T_c_w;
}

void BM_GlobalBa(benchmark::State& state, BaLinearSolver solver) {
    const int keyframes = static_cast<int>(state.range(0));
    for (auto _ : state) {
        state.PauseTiming();
        auto w = make_walk(keyframes);
        state.ResumeTiming();
        const auto result = global_bundle_adjustment(w->map, w->keyframes[0]->map_id(), w->camera, w->pyramid,
                                                     bench_options(solver));
        benchmark::DoNotOptimize(result);
        state.PauseTiming();
        state.counters["points"] = result.points;
        state.counters["observations"] = result.observations;
        state.counters["automatic_sparse"] = solver_for(keyframes) == BaLinearSolver::SparseSchur;
        w.reset();
        state.ResumeTiming();
    }
}

/// The loop closer's essential graph over the walk: spanning tree (each keyframe to the one
/// before), strong covisibility edges, and a loop edge from the last keyframe to the first
/// that says the walk drifted 1 %.
void BM_PoseGraph(benchmark::State& state) {
    const int keyframes = static_cast<int>(state.range(0));
    const auto w = make_walk(keyframes);
    std::vector<SE3> poses;
    std::vector<bool> fixed(keyframes, false);
    fixed[0] = true;
    for (const auto& kf : w->keyframes) poses.push_back(kf->T_c_w());
    const auto relative = [&](int i, int j) { return poses[i] * poses[j].inverse(); };
    std::vector<PoseGraphEdge> edges;
    for (int k = 1; k < keyframes; ++k) {
        edges.push_back({static_cast<size_t>(k), static_cast<size_t>(k - 1), relative(k, k - 1)});
        for (const auto& [other, weight] : w->keyframes[k]->connections())
            if (weight >= 100 && other->frame_id() + 1 < static_cast<uint64_t>(k))
                edges.push_back({static_cast<size_t>(k), static_cast<size_t>(other->frame_id()),
                               relative(k, static_cast<int>(other->frame_id()))});
    }
    SE3 drift = SE3::Identity();
    drift.translation() = Vec3(0.01 * kKeyframeStepM * keyframes, 0, 0);
    edges.push_back({static_cast<size_t>(keyframes - 1), 0, relative(keyframes - 1, 0) * drift, 10.0});
    for (auto _ : state) benchmark::DoNotOptimize(optimize_pose_graph(poses, edges, fixed));
    state.counters["edges"] = static_cast<double>(edges.size());
}

/// What a loop correction does under the exclusive map lock: write every keyframe's corrected
/// pose and move every point with its oldest observer.
void BM_CorrectionWrite(benchmark::State& state) {
    const int keyframes = static_cast<int>(state.range(0));
    const auto w = make_walk(keyframes);
    Vec6 step;
    step << 1e-4, 0, 0, 0, 1e-5, 0;
    for (auto _ : state) {
        KeyframeMoves moves;
        for (const auto& kf : w->keyframes) {
            const SE3 before = kf->T_c_w();
            kf->set_pose(before * se3_exp(step));
            moves.record(*kf, before);
        }
        benchmark::DoNotOptimize(carry_unlisted_keyframes(w->map, w->keyframes[0]->map_id(), moves, w->pyramid));
    }
    state.counters["points"] = static_cast<double>(w->map.num_points());
}

BENCHMARK_CAPTURE(BM_GlobalBa, dense_schur, BaLinearSolver::DenseSchur)
    ->Arg(25)->Arg(50)->Arg(100)->Arg(200)->Arg(300)->Arg(400)->Arg(800)
    ->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_GlobalBa, sparse_schur, BaLinearSolver::SparseSchur)
    ->Arg(25)->Arg(50)->Arg(100)->Arg(200)->Arg(300)->Arg(400)->Arg(800)
    ->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_PoseGraph)->Arg(25)->Arg(50)->Arg(100)->Arg(200)->Arg(300)->Arg(400)->Arg(800)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CorrectionWrite)->Arg(25)->Arg(50)->Arg(100)->Arg(200)->Arg(300)->Arg(400)->Arg(800)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
    if (argc == 3 && std::strcmp(argv[1], "--check") == 0) {
        const int keyframes = std::stoi(argv[2]);
        std::vector<std::vector<SE3>> solved;
        for (const auto solver : {BaLinearSolver::DenseSchur, BaLinearSolver::SparseSchur}) {
            auto w = make_walk(keyframes);
            const auto result = global_bundle_adjustment(w->map, w->keyframes[0]->map_id(), w->camera, w->pyramid,
                                                         bench_options(solver));
            if (result.failed || result.solver_used != solver) return 1;
            solved.push_back(poses(*w));
        }
        double apart_m = 0, apart_deg = 0;
        for (int k = 0; k < keyframes; ++k) {
            const Vec6 d = se3_log(solved[0][k] * solved[1][k].inverse());
            const Vec3 centres_apart = solved[0][k].inverse().translation() - solved[1][k].inverse().translation();
            apart_m = std::max(apart_m, centres_apart.norm());
            apart_deg = std::max(apart_deg, d.tail<3>().norm() * 180 / M_PI);
        }
        std::printf("%d keyframes: dense and sparse Schur poses at most %.4f mm and %.5f degrees apart\n", keyframes,
                    apart_m * 1000, apart_deg);
        return apart_m < 1e-4 && apart_deg < 1e-3 ? 0 : 1;
    }
    if (argc == 4 && std::strcmp(argv[1], "--once") == 0) {
        auto w = make_walk(std::stoi(argv[2]));
        const auto solver =
            std::strcmp(argv[3], "dense") == 0 ? BaLinearSolver::DenseSchur : BaLinearSolver::SparseSchur;
        global_bundle_adjustment(w->map, w->keyframes[0]->map_id(), w->camera, w->pyramid, bench_options(solver));
        return 0;
    }
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks();
    return 0;
}
