#include <gtest/gtest.h>

#include <atomic>

#include "semnav/mapping/local_mapper.hpp"

using namespace semnav;

namespace {
std::shared_ptr<FrameFeatures> features(int n, bool with_depth) {
    auto f = std::make_shared<FrameFeatures>();
    for (int i = 0; i < n; ++i) {
        f->keypoints.emplace_back(cv::Point2f(100.f + 10.f * i, 200.f), 31, 0, 1, 0);
        f->depth.push_back(with_depth ? 2.0f : 0.0f);
        f->u_right.push_back(with_depth ? 80.f + 10.f * i : -1.0f);
    }
    f->descriptors = cv::Mat::zeros(n, 32, CV_8U);
    for (int i = 0; i < n; ++i) f->descriptors.at<uint8_t>(i, i % 32) = static_cast<uint8_t>(1 + i);
    f->grid.assign(FrameFeatures::kGridCols * FrameFeatures::kGridRows, {});
    f->grid_scale_x = FrameFeatures::kGridCols / 640.0;
    f->grid_scale_y = FrameFeatures::kGridRows / 480.0;
    return f;
}

struct Fixture {
    PinholeCamera camera;
    ScalePyramid pyramid;
    std::shared_ptr<Map> map = std::make_shared<Map>();
    MappingConfig config;
    Fixture() { config.local_ba = false; }
};
}  // namespace

TEST(LocalMapper, CullsPointsFoundTooRarely) {
    Fixture fx;
    LocalMapper mapper(fx.map, fx.camera, fx.pyramid, fx.config);
    auto kf = fx.map->create_keyframe(0, 0.0, SE3::Identity(), features(10, true));
    for (int i = 0; i < 10; ++i) {
        auto p = fx.map->create_point(Vec3(0.1 * i, 0, 2), kf.get(), i, fx.pyramid);
        kf->set_point(i, p);
        if (i < 4) p->increase_visible(20);  // visible 21 times, found once: ratio < 0.25
    }
    mapper.process(kf);
    EXPECT_EQ(fx.map->num_points(), 6u);
    for (int i = 0; i < 10; ++i) EXPECT_EQ(kf->point(i) == nullptr, i < 4) << i;
    EXPECT_EQ(mapper.stats().points_culled, 4u);
}

TEST(LocalMapper, CullsPointsNotSeenAgainWithinTwoKeyframes) {
    Fixture fx;
    LocalMapper mapper(fx.map, fx.camera, fx.pyramid, fx.config);
    auto kf0 = fx.map->create_keyframe(0, 0.0, SE3::Identity(), features(10, true));
    std::vector<std::shared_ptr<MapPoint>> points;
    for (int i = 0; i < 10; ++i) {
        points.push_back(fx.map->create_point(Vec3(0.1 * i, 0, 2), kf0.get(), i, fx.pyramid));
        kf0->set_point(i, points.back());
    }
    mapper.process(kf0);
    // Two later keyframes far away (no shared points) except that keyframe 1 sees points 0-5.
    SE3 far = SE3::Identity();
    far.translation() = Vec3(10, 0, 0);
    auto kf1 = fx.map->create_keyframe(1, 0.1, far, features(10, true));
    for (int i = 0; i < 6; ++i) {
        kf1->set_point(i, points[i]);
        points[i]->add_observation(kf1.get(), i);
    }
    mapper.process(kf1);
    EXPECT_EQ(fx.map->num_points(), 10u);  // too young to judge
    auto kf2 = fx.map->create_keyframe(2, 0.2, far, features(10, true));
    mapper.process(kf2);
    // Two keyframes on, points 6-9 (weight 2: one keyframe with depth) are culled; 0-5 have 4.
    for (int i = 0; i < 10; ++i) EXPECT_EQ(points[i]->is_bad(), i >= 6) << i;
}

TEST(LocalMapper, CullsAKeyframeWhosePointsOthersSee) {
    Fixture fx;
    LocalMapper mapper(fx.map, fx.camera, fx.pyramid, fx.config);
    std::vector<std::shared_ptr<KeyFrame>> kfs;
    for (int k = 0; k < 5; ++k) kfs.push_back(fx.map->create_keyframe(k, 0.1 * k, SE3::Identity(), features(20, true)));
    kfs[0]->set_origin();  // as tracking marks the first keyframe of a map
    for (int i = 0; i < 20; ++i) {
        auto p = fx.map->create_point(Vec3(0.1 * i, 0, 2), kfs[0].get(), i, fx.pyramid);
        for (int k = 0; k < 5; ++k) {
            kfs[k]->set_point(i, p);
            if (k > 0) p->add_observation(kfs[k].get(), i);
        }
    }
    for (auto& kf : kfs) kf->update_connections();
    mapper.process(kfs[4]);
    // Keyframes 1-3 each see only points that four others see too: redundant. Culling one
    // makes the rest less redundant, so at least one goes; the map's origin never does.
    EXPECT_FALSE(kfs[0]->is_bad());
    EXPECT_GE(mapper.stats().keyframes_culled, 1u);
    EXPECT_EQ(fx.map->num_keyframes(), 5u - mapper.stats().keyframes_culled);
}

TEST(LocalMapper, CountsAKeyframeWhoseBaANewerKeyframeForestalled) {
    // A newer keyframe waiting before the BA starts: the BA is skipped and counted as such.
    Fixture fx;
    fx.config.local_ba = true;
    LocalMapper mapper(fx.map, fx.camera, fx.pyramid, fx.config);
    std::shared_ptr<KeyFrame> kf;
    for (int k = 0; k < 3; ++k) {
        SE3 T = SE3::Identity();
        T.translation() = Vec3(0.1 * k, 0, 0);
        kf = fx.map->create_keyframe(k, 0.1 * k, T, features(10, true));
    }
    std::atomic<bool> newer_waits{true};
    mapper.process(kf, &newer_waits);
    EXPECT_EQ(mapper.stats().ba_skipped, 1u);
    EXPECT_EQ(mapper.stats().ba_interrupted, 0u);
}

TEST(MappingConfig, RejectsBadValues) {
    MappingConfig c;
    c.min_found_ratio = 1.5;
    EXPECT_THROW(c.validate(), std::runtime_error);
}
