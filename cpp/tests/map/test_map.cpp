#include <gtest/gtest.h>

#include "semnav/map/map.hpp"

using namespace semnav;

namespace {
std::shared_ptr<FrameFeatures> features(int n) {
    auto f = std::make_shared<FrameFeatures>();
    for (int i = 0; i < n; ++i) {
        f->keypoints.emplace_back(cv::Point2f(10.f * i, 10.f), 31, 0, 1, i % 3);
        f->depth.push_back(2.0f);
        f->u_right.push_back(0.0f);
    }
    f->descriptors = cv::Mat::zeros(n, 32, CV_8U);
    for (int i = 0; i < n; ++i) f->descriptors.at<uint8_t>(i, 0) = static_cast<uint8_t>(i);
    return f;
}
}  // namespace

TEST(Map, OwnsKeyframesAndPointsInIdOrder) {
    Map map;
    ScalePyramid pyramid;
    auto a = map.create_keyframe(0, 0.0, SE3::Identity(), features(20));
    auto b = map.create_keyframe(5, 0.2, SE3::Identity(), features(20));
    EXPECT_EQ(a->id(), 0u);
    EXPECT_EQ(b->id(), 1u);
    for (int i = 0; i < 20; ++i) {
        auto p = map.create_point(Vec3(0.1 * i, 0, 2), a.get(), i, pyramid);
        a->set_point(i, p);
        if (i < 16) {  // b sees 16 of them
            b->set_point(i, p);
            p->add_observation(b.get(), i);
        }
    }
    EXPECT_EQ(map.num_keyframes(), 2u);
    EXPECT_EQ(map.num_points(), 20u);
    const auto points = map.points();
    for (size_t i = 1; i < points.size(); ++i) EXPECT_LT(points[i - 1]->id(), points[i]->id());
    EXPECT_EQ(points[3]->num_observations(), 2u);
    EXPECT_EQ(points[18]->num_observations(), 1u);
    // Observation weight: 2 per keyframe whose keypoint has depth (all of them here).
    EXPECT_EQ(points[3]->observation_weight(), 4);
    EXPECT_EQ(a->tracked_points(3), 16);
    EXPECT_EQ(a->tracked_points(2), 20);

    b->update_connections();
    ASSERT_EQ(b->connections().size(), 1u);
    EXPECT_EQ(b->connections().at(a.get()), 16);
    EXPECT_EQ(a->connections().at(b.get()), 16);  // kept symmetric
    EXPECT_EQ(a->best_covisible(5).front(), b.get());

    points[3]->erase_observation(a.get());
    EXPECT_EQ(points[3]->num_observations(), 1u);
    EXPECT_EQ(points[3]->reference_keyframe(), b.get());  // reference moves to a survivor
    map.clear();
    EXPECT_EQ(map.num_points(), 0u);
}

TEST(MapPoint, DescriptorIsTheMostCentralObservation) {
    // Row k has its first bits[k] bits set, so distances are differences of bit counts;
    // row 1 has the smallest median distance to the others (8).
    const int bits[5] = {0, 8, 14, 24, 80};
    Map map;
    ScalePyramid pyramid;
    auto f = features(5);
    f->descriptors.setTo(0);
    for (int k = 0; k < 5; ++k)
        for (int b = 0; b < bits[k]; ++b) f->descriptors.at<uint8_t>(k, b / 8) |= 1 << (b % 8);
    std::vector<std::shared_ptr<KeyFrame>> kfs;
    for (int k = 0; k < 5; ++k) kfs.push_back(map.create_keyframe(k, 0.1 * k, SE3::Identity(), f));
    auto p = map.create_point(Vec3(0, 0, 2), kfs[0].get(), 0, pyramid);
    for (int k = 1; k < 5; ++k) p->add_observation(kfs[k].get(), k);
    p->update_descriptor();
    EXPECT_EQ(cv::norm(p->descriptor(), f->descriptors.row(1), cv::NORM_HAMMING), 0.0);
}

TEST(MapPoint, DistanceRangeFollowsThePyramid) {
    Map map;
    ScalePyramid pyramid;
    auto kf = map.create_keyframe(0, 0.0, SE3::Identity(), features(3));
    auto p = map.create_point(Vec3(0, 0, 2), kf.get(), 0, pyramid);  // level 0 at 2 m
    EXPECT_NEAR(p->max_distance(), 1.2 * 2.0, 1e-9);
    EXPECT_NEAR(p->min_distance(), 0.8 * 2.0 / std::pow(1.2, 7), 1e-9);
    EXPECT_EQ(p->predict_level(2.0, pyramid), 0);
    EXPECT_EQ(p->predict_level(2.0 / 1.2 / 1.2, pyramid), 2);
}

TEST(Map, ErasingAKeyframeKeepsGraphTreeAndPointsConsistent) {
    Map map;
    ScalePyramid pyramid;
    // Three keyframes in a chain, all seeing the same 30 points: a <- b <- c in the tree.
    std::vector<std::shared_ptr<KeyFrame>> kfs;
    for (int k = 0; k < 3; ++k) kfs.push_back(map.create_keyframe(k, 0.1 * k, SE3::Identity(), features(40)));
    for (int i = 0; i < 40; ++i) {
        auto p = map.create_point(Vec3(0.05 * i, 0, 2), kfs[0].get(), i, pyramid);
        kfs[0]->set_point(i, p);
        for (int k = 1; k < 3; ++k) {
            if (i >= 30 && k == 2) continue;  // c sees only the first 30
            kfs[k]->set_point(i, p);
            p->add_observation(kfs[k].get(), i);
        }
    }
    kfs[1]->update_connections();
    kfs[2]->update_connections();
    kfs[0]->update_connections();
    EXPECT_EQ(kfs[0]->parent(), nullptr);  // the root: no older keyframe
    EXPECT_EQ(kfs[1]->parent(), kfs[0].get());
    EXPECT_EQ(kfs[2]->parent(), kfs[0].get());  // a and b tie as its best older neighbour; lower id wins
    EXPECT_EQ(kfs[0]->connections().at(kfs[2].get()), 30);
    EXPECT_EQ(kfs[1]->connections().at(kfs[2].get()), 30);

    // Make c a child of b, then cull b: c must move to a, and the points lose b's observation.
    kfs[2]->set_parent(kfs[1]);
    const SE3 b_pose = kfs[1]->T_w_c();
    map.erase_keyframe(kfs[1]);
    EXPECT_TRUE(kfs[1]->is_bad());
    EXPECT_EQ(kfs[2]->parent(), kfs[0].get());
    EXPECT_TRUE(kfs[0]->children().count(kfs[2].get()));
    EXPECT_FALSE(kfs[0]->children().count(kfs[1].get()));
    EXPECT_FALSE(kfs[0]->connections().count(kfs[1].get()));
    EXPECT_FALSE(kfs[2]->connections().count(kfs[1].get()));
    EXPECT_EQ(map.num_keyframes(), 2u);
    EXPECT_EQ(map.num_points(), 40u);
    for (const auto& p : map.points()) EXPECT_FALSE(p->observed_by(kfs[1].get()));
    EXPECT_EQ(map.points()[35]->num_observations(), 1u);
    // A culled keyframe's pose follows its parent.
    Vec6 xi;
    xi << 0.1, 0, 0, 0, 0, 0;
    kfs[0]->set_pose(se3_exp(xi));
    EXPECT_LT((kfs[1]->resolved_T_w_c().matrix() - (se3_exp(xi).inverse() * b_pose).matrix()).norm(), 1e-12);
    // And its map: a merge relabels only the keyframes still in the map.
    const uint32_t other = map.new_map_id();
    map.transform_map(kfs[0]->map_id(), other, SE3::Identity());
    EXPECT_EQ(kfs[0]->map_id(), other);
    EXPECT_NE(kfs[1]->map_id(), other);
    EXPECT_EQ(kfs[1]->resolved_map_id(), other);
}

TEST(Map, ReplacingAPointMovesItsObservations) {
    Map map;
    ScalePyramid pyramid;
    auto a = map.create_keyframe(0, 0.0, SE3::Identity(), features(4));
    auto b = map.create_keyframe(1, 0.1, SE3::Identity(), features(4));
    auto p = map.create_point(Vec3(0, 0, 2), a.get(), 0, pyramid);
    a->set_point(0, p);
    auto q = map.create_point(Vec3(0, 0, 2.01), b.get(), 1, pyramid);
    b->set_point(1, q);
    map.replace_point(q, p);
    EXPECT_TRUE(q->is_bad());
    EXPECT_EQ(q->replaced_by(), p);
    EXPECT_EQ(b->point(1), p);
    EXPECT_TRUE(p->observed_by(b.get()));
    EXPECT_EQ(map.num_points(), 1u);
    map.erase_point(p);
    EXPECT_TRUE(p->is_bad());
    EXPECT_EQ(a->point(0), nullptr);
    EXPECT_EQ(b->point(1), nullptr);
    EXPECT_EQ(map.num_points(), 0u);
}
