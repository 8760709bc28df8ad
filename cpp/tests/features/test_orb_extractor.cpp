#include <gtest/gtest.h>

#include <opencv2/features2d.hpp>

#include "../synthetic.hpp"
#include "semnav/core/error.hpp"
#include "semnav/features/descriptor.hpp"
#include "semnav/features/keypoint_distribution.hpp"
#include "semnav/features/orb_extractor.hpp"

using namespace semnav;

TEST(OrbExtractor, ExtractsTheRequestedCountOverAllLevels) {
    const cv::Mat image = test::make_texture(640, 480, 1);
    OrbExtractor extractor;
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    extractor.extract(image, kps, desc);
    EXPECT_GT(kps.size(), 900u);
    EXPECT_LE(kps.size(), 1000u);
    EXPECT_EQ(desc.rows, static_cast<int>(kps.size()));
    EXPECT_EQ(desc.cols, kDescriptorBytes);
    std::vector<int> per_level(8, 0);
    for (const auto& kp : kps) ++per_level[kp.octave];
    for (int level = 0; level < 8; ++level) EXPECT_GT(per_level[level], 0) << "level " << level;
    EXPECT_GT(per_level[0], per_level[7]);  // geometric split favours the finer levels
}

TEST(OrbExtractor, SpreadsKeypointsEvenly) {
    // Texture only in the left half, but strong corners everywhere: every 4x4 cell of the
    // image must still get features, and no cell may hold most of them.
    cv::Mat image = test::make_texture(640, 480, 2);
    OrbExtractor extractor;
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    extractor.extract(image, kps, desc);
    int cells[4][4] = {};
    for (const auto& kp : kps) ++cells[std::min(3, int(kp.pt.y / 120))][std::min(3, int(kp.pt.x / 160))];
    for (auto& row : cells)
        for (int count : row) {
            EXPECT_GT(count, 0.25 * kps.size() / 16);
            EXPECT_LT(count, 3.0 * kps.size() / 16);
        }
}

TEST(OrbExtractor, DescriptorsAreRotationInvariant) {
    const cv::Mat image = test::make_texture(480, 480, 3);
    cv::Mat rotated;
    cv::rotate(image, rotated, cv::ROTATE_90_CLOCKWISE);
    OrbConfig config;
    config.num_features = 500;
    OrbExtractor extractor(config);
    std::vector<cv::KeyPoint> ka, kb;
    cv::Mat da, db;
    extractor.extract(image, ka, da);
    extractor.extract(rotated, kb, db);
    cv::BFMatcher matcher(cv::NORM_HAMMING, true);
    std::vector<cv::DMatch> matches;
    matcher.match(da, db, matches);
    int good = 0, consistent = 0;
    for (const auto& m : matches) {
        if (m.distance > 50) continue;
        ++good;
        // (x, y) -> (H - 1 - y, x) under a clockwise quarter turn.
        const cv::Point2f expected(image.rows - 1 - ka[m.queryIdx].pt.y, ka[m.queryIdx].pt.x);
        if (cv::norm(expected - kb[m.trainIdx].pt) < 3.0 * (1 << ka[m.queryIdx].octave)) ++consistent;
    }
    EXPECT_GT(good, 150);
    EXPECT_GT(consistent, 0.9 * good);
}

TEST(OrbExtractor, RejectsWrongImageType) {
    OrbExtractor extractor;
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    EXPECT_THROW(extractor.extract(cv::Mat(480, 640, CV_8UC3), kps, desc), InputError);
    EXPECT_THROW(extractor.extract(cv::Mat(), kps, desc), InputError);
}

TEST(OrbExtractor, BlankImageGivesNoFeatures) {
    OrbExtractor extractor;
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    extractor.extract(cv::Mat(480, 640, CV_8UC1, cv::Scalar(90)), kps, desc);
    EXPECT_TRUE(kps.empty());
    EXPECT_EQ(desc.rows, 0);
}

TEST(KeypointDistribution, KeepsTargetAndPrefersSpreadOverStrength) {
    // 900 strong corners in one corner, 100 weak ones spread elsewhere: the spread wins.
    std::vector<cv::KeyPoint> kps;
    for (int i = 0; i < 900; ++i) kps.emplace_back(cv::Point2f(5 + i % 30, 5 + i / 30), 7, -1, 100.0f);
    for (int i = 0; i < 100; ++i)
        kps.emplace_back(cv::Point2f(100 + (i % 10) * 50, 100 + (i / 10) * 35), 7, -1, 1.0f);
    const auto kept = distribute_quadtree(kps, cv::Rect2f(0, 0, 640, 480), 150);
    EXPECT_EQ(kept.size(), 150u);
    int weak = 0;
    for (const auto& kp : kept)
        if (kp.response < 50) ++weak;
    EXPECT_GT(weak, 80);
}

TEST(Hamming, CountsDifferingBits) {
    uint8_t a[32] = {}, b[32] = {};
    b[0] = 0xFF;
    b[31] = 0x01;
    EXPECT_EQ(hamming_distance(a, b), 9);
    EXPECT_EQ(hamming_distance(a, a), 0);
}
