#include <gtest/gtest.h>

#include "semnav/map/map.hpp"

using namespace semnav;

namespace {

std::shared_ptr<const FrameFeatures> empty_features() {
    auto f = std::make_shared<FrameFeatures>();
    return f;
}

BowVector bow(std::initializer_list<std::pair<uint32_t, float>> words) {
    BowVector v(words);
    float total = 0;
    for (auto& [w, x] : v) total += x;
    for (auto& [w, x] : v) x /= total;
    return v;
}

}  // namespace

TEST(KeyFrameDatabase, FindsTheKeyframeThatSharesTheWordsAndFiltersByMap) {
    Map map;
    auto a = map.create_keyframe(0, 0.0, SE3::Identity(), empty_features(), 0);
    auto b = map.create_keyframe(1, 1.0, SE3::Identity(), empty_features(), 1);
    auto c = map.create_keyframe(2, 2.0, SE3::Identity(), empty_features(), 1);
    a->set_bow(bow({{1, 1}, {2, 1}, {3, 1}, {4, 1}}), {});
    b->set_bow(bow({{5, 1}, {6, 1}, {7, 1}, {8, 1}}), {});
    c->set_bow(bow({{1, 1}, {2, 1}, {9, 1}, {10, 1}}), {});
    for (const auto& kf : {a, b, c}) map.places().add(kf);
    EXPECT_EQ(map.places().size(), 3u);

    const BowVector query = bow({{1, 1}, {2, 1}, {3, 1}, {4, 1}});
    auto found = map.places().query(query, [](const KeyFrame&) { return true; });
    ASSERT_FALSE(found.empty());
    EXPECT_EQ(found.front().keyframe, a);
    EXPECT_NEAR(found.front().score, 1.0, 1e-6);
    for (const auto& candidate : found) EXPECT_NE(candidate.keyframe, b);  // shares no word

    // Only other maps: the best of map 1 is c.
    found = map.places().query(query, [](const KeyFrame& kf) { return kf.map_id() == 1; });
    ASSERT_EQ(found.size(), 1u);
    EXPECT_EQ(found.front().keyframe, c);

    // An erased keyframe is never returned.
    map.erase_keyframe(a);
    found = map.places().query(query, [](const KeyFrame&) { return true; });
    ASSERT_EQ(found.size(), 1u);
    EXPECT_EQ(found.front().keyframe, c);
}

TEST(Map, TransformMapMovesOnlyThatMap) {
    Map map;
    ScalePyramid pyramid(OrbConfig{});
    auto features = std::make_shared<FrameFeatures>();
    features->keypoints.resize(1);
    features->descriptors = cv::Mat::zeros(1, 32, CV_8U);
    features->depth = {1.0f};
    features->u_right = {-1.0f};
    auto a = map.create_keyframe(0, 0.0, SE3::Identity(), features, 0);
    auto b = map.create_keyframe(1, 1.0, SE3::Identity(), features, 1);
    auto pa = map.create_point(Vec3(0, 0, 1), a.get(), 0, pyramid);
    auto pb = map.create_point(Vec3(0, 0, 1), b.get(), 0, pyramid);
    EXPECT_EQ(pb->map_id(), 1u);
    SE3 T = SE3::Identity();
    T.translation() = Vec3(1, 2, 3);
    map.transform_map(1, 0, T);
    EXPECT_EQ(b->map_id(), 0u);
    EXPECT_EQ(pb->map_id(), 0u);
    EXPECT_TRUE(pb->position().isApprox(Vec3(1, 2, 4)));
    EXPECT_TRUE(b->camera_center().isApprox(Vec3(1, 2, 3)));
    EXPECT_TRUE(pa->position().isApprox(Vec3(0, 0, 1)));
    EXPECT_TRUE(a->camera_center().isApprox(Vec3(0, 0, 0)));
}
