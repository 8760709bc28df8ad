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

TEST(KeyFrameDatabase, AKeyframeCountsWithItsBestCovisibilityGroup) {
    // x - y - z covisible in a chain (x and z share nothing): the groups of x, y and z all
    // elect y, whose own group (x + y + z) is the largest. y is returned once, with that
    // group's score whatever order the groups were scored in (it used to follow the heap
    // addresses of the keyframes: the first group met won).
    Map map;
    ScalePyramid pyramid;
    auto features = [] {
        auto f = std::make_shared<FrameFeatures>();
        for (int i = 0; i < 40; ++i) {
            f->keypoints.emplace_back(cv::Point2f(10.f * i, 10.f), 31, 0, 1, 0);
            f->depth.push_back(2.0f);
            f->u_right.push_back(0.0f);
        }
        f->descriptors = cv::Mat::zeros(40, 32, CV_8U);
        return std::shared_ptr<const FrameFeatures>(f);
    };
    auto x = map.create_keyframe(0, 0.0, SE3::Identity(), features(), 0);
    auto y = map.create_keyframe(1, 1.0, SE3::Identity(), features(), 0);
    auto z = map.create_keyframe(2, 2.0, SE3::Identity(), features(), 0);
    for (int i = 0; i < 40; ++i) {
        auto p = map.create_point(Vec3(0.1 * i, 0, 2), y.get(), i, pyramid);
        y->set_point(i, p);
        KeyFrame* other = i < 20 ? x.get() : z.get();
        other->set_point(i, p);
        p->add_observation(other, i);
    }
    y->update_connections();
    ASSERT_EQ(y->connections().size(), 2u);
    ASSERT_TRUE(x->connections().count(z.get()) == 0);
    x->set_bow(bow({{1, 1}, {2, 1}, {3, 1}, {7, 1}}), {});
    y->set_bow(bow({{1, 1}, {2, 1}, {3, 1}, {4, 1}}), {});
    z->set_bow(bow({{1, 1}, {2, 1}, {4, 1}, {8, 1}}), {});
    for (const auto& kf : {z, x, y}) map.places().add(kf);

    const BowVector query = bow({{1, 1}, {2, 1}, {3, 1}, {4, 1}});
    const auto found = map.places().query(query, [](const KeyFrame&) { return true; });
    ASSERT_EQ(found.size(), 1u);
    EXPECT_EQ(found.front().keyframe, y);
    const double expected = bow_score(query, x->bow()) + bow_score(query, y->bow()) + bow_score(query, z->bow());
    EXPECT_NEAR(found.front().group_score, expected, 1e-9);
    EXPECT_NEAR(found.front().score, 1.0, 1e-6);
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
