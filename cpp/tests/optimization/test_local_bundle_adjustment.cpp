#include <gtest/gtest.h>

#include <random>

#include "semnav/map/map.hpp"
#include "semnav/optimization/local_bundle_adjustment.hpp"

using namespace semnav;

namespace {

// Five keyframes looking at 200 points; every keyframe observes every point it sees, with
// sub-pixel noise and exact depth. Returns the true poses and points.
struct BaScene {
    PinholeCamera camera;
    ScalePyramid pyramid;
    Map map;
    std::vector<std::shared_ptr<KeyFrame>> keyframes;
    std::vector<std::shared_ptr<MapPoint>> points;
    std::vector<SE3> true_T_c_w;
    std::vector<Vec3> true_points;
    std::vector<Vec3> true_position;  ///< per entry of `points`
    std::shared_ptr<MapPoint> corrupted;
};

void build(BaScene& s, bool with_depth, double pixel_noise, int corrupt_point = -1, int corrupt_keyframe = -1,
           int bad_depth_keyframe = -1) {
    s.camera.fx = s.camera.fy = 525;
    s.camera.cx = 319.5;
    s.camera.cy = 239.5;
    // The scene's right-image coordinates carry the keypoints' pixel noise: ORB-SLAM's model.
    s.camera.depth_noise = 0.0;
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> ux(-1.5, 1.5), uz(2.0, 4.0);
    std::normal_distribution<double> noise(0, std::max(pixel_noise, 1e-12));
    for (int i = 0; i < 200; ++i) s.true_points.emplace_back(ux(rng), ux(rng), uz(rng));
    for (int k = 0; k < 5; ++k) {
        Vec6 xi;
        xi << 0.12 * k, -0.03 * k, 0.05 * k, 0.01 * k, -0.04 * k, 0.01 * k;
        s.true_T_c_w.push_back(se3_exp(xi));
    }
    std::vector<std::vector<int>> keypoint_of(5, std::vector<int>(200, -1));
    auto seen_by_all = [&](int i) {
        for (const SE3& T : s.true_T_c_w) {
            const Vec3 p = T * s.true_points[i];
            if (p.z() <= 0 || !s.camera.in_image(s.camera.project(p), 20)) return false;
        }
        return true;
    };
    if (corrupt_point >= 0)
        while (!seen_by_all(corrupt_point)) ++corrupt_point;
    for (int k = 0; k < 5; ++k) {
        auto f = std::make_shared<FrameFeatures>();
        for (int i = 0; i < 200; ++i) {
            const Vec3 p = s.true_T_c_w[k] * s.true_points[i];
            const Vec2 uv = s.camera.project(p);
            if (p.z() <= 0 || !s.camera.in_image(uv)) continue;
            keypoint_of[k][i] = static_cast<int>(f->keypoints.size());
            const double gross = (i == corrupt_point && k == corrupt_keyframe) ? 30.0 : 0.0;
            const double u = uv.x() + noise(rng) + gross, v = uv.y() + noise(rng);
            f->keypoints.emplace_back(cv::Point2f(u, v), 31, 0, 1, 0);
            // Every 5th depth of `bad_depth_keyframe` read 30 cm off (an edge's other side).
            const double z = p.z() + ((k == bad_depth_keyframe && i % 5 == 0) ? 0.3 : 0.0);
            f->depth.push_back(with_depth ? static_cast<float>(z) : 0.0f);
            const double u_right = uv.x() - s.camera.bf() / z + noise(rng);  // independent noise
            f->u_right.push_back(with_depth ? static_cast<float>(u_right) : -1.0f);
        }
        f->descriptors = cv::Mat::zeros(static_cast<int>(f->keypoints.size()), 32, CV_8U);
        s.keyframes.push_back(s.map.create_keyframe(k, 0.1 * k, s.true_T_c_w[k], f));
    }
    for (int i = 0; i < 200; ++i) {
        std::shared_ptr<MapPoint> point;
        for (int k = 0; k < 5; ++k) {
            const int index = keypoint_of[k][i];
            if (index < 0) continue;
            if (!point) point = s.map.create_point(s.true_points[i], s.keyframes[k].get(), index, s.pyramid);
            else point->add_observation(s.keyframes[k].get(), index);
            s.keyframes[k]->set_point(index, point);
        }
        if (!point) continue;
        s.points.push_back(point);
        s.true_position.push_back(s.true_points[i]);
        if (i == corrupt_point) s.corrupted = point;
    }
    for (auto& kf : s.keyframes) kf->update_connections();
}

}  // namespace

void perturb(BaScene& s, double pose_sigma, double point_sigma) {
    std::mt19937 rng(9);
    std::normal_distribution<double> pose_noise(0, pose_sigma), point_noise(0, point_sigma);
    for (int k = 1; k < 5; ++k) {  // keyframe 0 is the gauge
        Vec6 d;
        for (int j = 0; j < 6; ++j) d(j) = pose_noise(rng);
        s.keyframes[k]->set_pose(se3_exp(d) * s.true_T_c_w[k]);
    }
    for (auto& p : s.points) p->set_position(p->position() + Vec3(point_noise(rng), point_noise(rng), point_noise(rng)));
}

std::vector<SE3> poses_of(const BaScene& s) {
    std::vector<SE3> poses;
    for (const auto& kf : s.keyframes) poses.push_back(kf->T_c_w());
    return poses;
}

void expect_poses_within(const BaScene& s, double translation, double rotation) {
    for (int k = 1; k < 5; ++k) {
        const Vec6 err = se3_log(s.keyframes[k]->T_c_w() * s.true_T_c_w[k].inverse());
        EXPECT_LT(err.head<3>().norm(), translation) << "keyframe " << k;
        EXPECT_LT(err.tail<3>().norm(), rotation) << "keyframe " << k;
    }
}

TEST(LocalBundleAdjustment, RecoversPerturbedPosesAndPointsExactly) {
    BaScene s;
    build(s, true, 0.0);  // noise-free observations: the truth is the unique optimum
    perturb(s, 0.003, 0.005);
    const auto result = local_bundle_adjustment(s.map, *s.keyframes[4], s.camera, s.pyramid);
    EXPECT_EQ(result.keyframes, 5);
    EXPECT_FALSE(result.aborted);
    EXPECT_EQ(result.outliers_removed, 0);
    expect_poses_within(s, 1e-4, 1e-5);
    // Points seen twice or more are pinned by triangulation; a single view constrains depth
    // only through the virtual disparity (bf / z^2 px per metre), which the solver's function
    // tolerance leaves a few millimetres loose.
    for (size_t i = 0; i < s.points.size(); ++i) {
        const double tolerance = s.points[i]->num_observations() >= 2 ? 1e-3 : 1e-2;
        EXPECT_LT((s.points[i]->position() - s.true_position[i]).norm(), tolerance) << "point " << i;
    }
}

TEST(LocalBundleAdjustment, ReducesPoseErrorUnderPixelNoise) {
    BaScene s;
    build(s, true, 0.3);
    perturb(s, 0.005, 0.01);
    local_bundle_adjustment(s.map, *s.keyframes[4], s.camera, s.pyramid);
    // Perturbation was ~5 mm / 5 mrad per axis; 0.3 px noise over ~170 points pins poses far tighter.
    expect_poses_within(s, 3e-3, 1e-3);
}

TEST(LocalBundleAdjustment, RemovesGrossOutlierObservations) {
    BaScene s;
    build(s, true, 0.3, 7, 3);  // point 7 is seen 30 px off in keyframe 3
    ASSERT_TRUE(s.corrupted && s.corrupted->observed_by(s.keyframes[3].get()));
    const auto point = s.corrupted;
    const size_t index = point->observations().at(s.keyframes[3].get());
    const size_t before = point->num_observations();
    const auto result = local_bundle_adjustment(s.map, *s.keyframes[4], s.camera, s.pyramid);
    EXPECT_GE(result.outliers_removed, 1);
    EXPECT_EQ(point->num_observations(), before - 1);
    EXPECT_FALSE(point->observed_by(s.keyframes[3].get()));
    EXPECT_EQ(s.keyframes[3]->point(index), nullptr);
}

TEST(LocalBundleAdjustment, AnInterruptedSolveKeepsItsFirstStep) {
    // A newer keyframe waiting interrupts the local BA; what it solved by then is kept (Ceres's
    // SOLVER_ABORT would hand the parameters back as they were), at least one step of it.
    BaScene s;
    build(s, true, 0.0);
    perturb(s, 0.01, 0.005);
    const auto error = [&s] {
        double sum = 0;
        for (int k = 1; k < 5; ++k) sum += se3_log(s.keyframes[k]->T_c_w() * s.true_T_c_w[k].inverse()).norm();
        return sum;
    };
    const double before = error();
    std::atomic<bool> abort{true};
    const auto result = local_bundle_adjustment(s.map, *s.keyframes[4], s.camera, s.pyramid, &abort);
    EXPECT_TRUE(result.aborted);
    EXPECT_LT(error(), 0.5 * before);
}

TEST(LocalBundleAdjustment, AnInterruptedSolveStillRemovesGrossOutliers) {
    BaScene s;
    build(s, true, 0.3, 7, 3);  // point 7 is seen 30 px off in keyframe 3
    ASSERT_TRUE(s.corrupted && s.corrupted->observed_by(s.keyframes[3].get()));
    std::atomic<bool> abort{true};
    const auto result = local_bundle_adjustment(s.map, *s.keyframes[4], s.camera, s.pyramid, &abort);
    EXPECT_TRUE(result.aborted);
    EXPECT_GE(result.outliers_removed, 1);
    EXPECT_FALSE(s.corrupted->observed_by(s.keyframes[3].get()));
}

TEST(LocalBundleAdjustment, AnAbortedGlobalSolveLeavesTheMapAsItWas) {
    BaScene s;
    build(s, true, 0.0);
    perturb(s, 0.01, 0.005);
    const std::vector<SE3> before = poses_of(s);
    std::vector<Vec3> points_before;
    for (const auto& p : s.points) points_before.push_back(p->position());
    std::atomic<bool> abort{true};
    GlobalBundleAdjustmentOptions options;
    options.abort = &abort;
    const auto result = global_bundle_adjustment(s.map, 0, s.camera, s.pyramid, options);
    EXPECT_TRUE(result.aborted);
    EXPECT_EQ(result.outliers_removed, 0);
    for (size_t k = 0; k < s.keyframes.size(); ++k)
        EXPECT_LT((se3_log(s.keyframes[k]->T_c_w() * before[k].inverse())).norm(), 1e-12) << "keyframe " << k;
    for (size_t i = 0; i < s.points.size(); ++i) EXPECT_EQ(s.points[i]->position(), points_before[i]) << "point " << i;
}

TEST(LocalBundleAdjustment, AWrongDepthUnderTheNoiseModelKeepsItsPixel) {
    // Under the depth noise model, keyframe 2's depths of every 5th point are 30 cm off: those
    // observations fail the 3-dof test by far but their pixels agree, so they stay in the map
    // as 2D observations (nothing removed) and the poses still converge to the truth.
    BaScene s;
    build(s, true, 0.0, -1, -1, 2);
    s.camera.depth_noise = 0.0014;
    perturb(s, 0.003, 0.005);
    const auto result = local_bundle_adjustment(s.map, *s.keyframes[4], s.camera, s.pyramid);
    EXPECT_FALSE(result.aborted);
    EXPECT_EQ(result.outliers_removed, 0);
    expect_poses_within(s, 2e-3, 1e-3);
}

TEST(GlobalBundleAdjustment, ReportsEachKeyframeItMovedWithItsPosesBeforeAndAfter) {
    // Whoever tracks against a keyframe follows it through this record (the tracker's last frame).
    BaScene s;
    build(s, true, 0.0);
    perturb(s, 0.003, 0.005);
    const std::vector<SE3> before = poses_of(s);
    int calls = 0;
    KeyframeMoves reported;
    GlobalBundleAdjustmentOptions options;
    options.on_moved = [&](const KeyframeMoves& moves) {
        ++calls;
        reported = moves;
    };
    global_bundle_adjustment(s.map, s.keyframes[0]->map_id(), s.camera, s.pyramid, options);
    EXPECT_EQ(calls, 1);
    expect_poses_within(s, 1e-4, 1e-5);
    ASSERT_EQ(reported.old_T_c_w.size(), s.keyframes.size());
    for (size_t k = 0; k < s.keyframes.size(); ++k) {
        const KeyFrame* kf = s.keyframes[k].get();
        EXPECT_TRUE(reported.old_T_c_w.at(kf).isApprox(before[k], 1e-12)) << "keyframe " << k;
        EXPECT_TRUE(reported.new_T_c_w.at(kf).isApprox(kf->T_c_w(), 1e-12)) << "keyframe " << k;
    }
}

TEST(GlobalBundleAdjustment, APointItLeavesOutMovesWithTheKeyframeThatFirstSawIt) {
    // Points on moving things (a person) are no landmarks and are not solved; the map they are
    // in still moves, so they keep where their first observer saw them.
    BaScene s;
    build(s, true, 0.0);
    perturb(s, 0.003, 0.005);
    std::shared_ptr<MapPoint> moving;
    for (const auto& p : s.points)
        if (p->observations().begin()->first != s.keyframes[0].get()) {
            moving = p;
            break;
        }
    ASSERT_TRUE(moving) << "a point first seen by a keyframe the adjustment moves";
    moving->set_dynamic(true);
    const KeyFrame* first = moving->observations().begin()->first;
    const Vec3 in_first = first->T_c_w() * moving->position();
    const SE3 first_before = first->T_c_w();
    const auto result = global_bundle_adjustment(s.map, s.keyframes[0]->map_id(), s.camera, s.pyramid);
    EXPECT_EQ(result.keyframes_carried, 0);
    ASSERT_GT((first->T_c_w().translation() - first_before.translation()).norm(), 1e-4) << "the keyframe moved";
    EXPECT_LT((first->T_c_w() * moving->position() - in_first).norm(), 1e-9);
}

TEST(GlobalBundleAdjustment, SparseSchurReachesTheSolutionDenseSchurReaches) {
    // A whole map is factored sparse (dense Schur grows with the cube of the keyframes); the
    // answer must not depend on how the normal equations are factored.
    std::vector<std::vector<SE3>> solved;
    for (const auto solver : {BaLinearSolver::DenseSchur, BaLinearSolver::SparseSchur}) {
        BaScene s;
        build(s, true, 0.5);  // noisy: the optimum is not the truth, so both must find the same one
        perturb(s, 0.003, 0.005);
        GlobalBundleAdjustmentOptions options;
        options.solver = solver;
        const auto result = global_bundle_adjustment(s.map, s.keyframes[0]->map_id(), s.camera, s.pyramid, options);
        EXPECT_EQ(result.solver_used, solver);
        EXPECT_FALSE(result.failed);
        solved.emplace_back();
        for (const auto& kf : s.keyframes) solved.back().push_back(kf->T_c_w());
        expect_poses_within(s, 5e-3, 2e-3);
    }
    for (size_t k = 0; k < solved[0].size(); ++k)
        EXPECT_LT(se3_log(solved[0][k] * solved[1][k].inverse()).norm(), 1e-7) << "keyframe " << k;
}

TEST(GlobalBundleAdjustment, AWholeMapIsFactoredSparseAbove150KeyframesAndALocalWindowDense) {
    EXPECT_EQ(solver_for(5), BaLinearSolver::DenseSchur);
    EXPECT_EQ(solver_for(150), BaLinearSolver::DenseSchur);
    EXPECT_EQ(solver_for(151), BaLinearSolver::SparseSchur);  // Debian's Ceres has SuiteSparse
    BaScene s;
    build(s, true, 0.0);
    EXPECT_EQ(global_bundle_adjustment(s.map, s.keyframes[0]->map_id(), s.camera, s.pyramid).solver_used,
              BaLinearSolver::DenseSchur);
}
