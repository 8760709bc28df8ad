#include <gtest/gtest.h>

#include <opencv2/features2d.hpp>

#include "../synthetic.hpp"
#include "semnav/core/error.hpp"
#include "semnav/features/descriptor.hpp"
#include "semnav/features/fast_grid.hpp"
#include "semnav/features/keypoint_distribution.hpp"
#include "semnav/features/orb_descriptor.hpp"
#include "semnav/features/orb_extractor.hpp"
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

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


TEST(OrbExtractor, FaintTextureStillGivesEnoughFeaturesToStartAMap) {
    // A plain cabinet or a white cupboard: the texture at 1/24 of full contrast. ORB-SLAM's
    // fallback threshold (7) finds too few corners to start a map (500 with depth); the
    // default (3) fills the image (benchmarks/results/fast_threshold.md).
    cv::Mat image = test::make_texture(640, 480, 7);
    image.convertTo(image, CV_8U, 1.0 / 24, 120);
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    OrbExtractor().extract(image, kps, desc);
    EXPECT_GE(kps.size(), 900u) << kps.size();
    OrbConfig orb_slam;
    orb_slam.fast_min_threshold = 7;
    std::vector<cv::KeyPoint> few;
    OrbExtractor(orb_slam).extract(image, few, desc);
    EXPECT_LT(few.size(), 500u) << few.size();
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

namespace {

cv::Ptr<cv::ORB> opencv_orb() {
    return cv::ORB::create(1000, 1.2f, 8, 19, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20);
}

double mean_bits_apart(const cv::Mat& a, const cv::Mat& b) {
    double bits = 0;
    for (int i = 0; i < a.rows; ++i) bits += hamming_distance(a.ptr<uint8_t>(i), b.ptr<uint8_t>(i));
    return bits / a.rows;
}

}  // namespace

TEST(FastGrid, StrongCornersAreTheFallbackCornersWithAHighEnoughScore) {
    // The identity the one-pass grid detector rests on: FAST with non-maximum suppression at
    // 20 gives exactly the corners it gives at 7 whose score is >= 20, scores included.
    const cv::Mat image = test::make_texture(320, 240, 5);
    std::vector<cv::KeyPoint> strong, fallback;
    cv::FAST(image, strong, 20, true);
    cv::FAST(image, fallback, 7, true);
    std::vector<cv::KeyPoint> filtered;
    for (const cv::KeyPoint& kp : fallback)
        if (kp.response >= 20) filtered.push_back(kp);
    ASSERT_GT(strong.size(), 100u);
    ASSERT_EQ(filtered.size(), strong.size());
    for (size_t i = 0; i < strong.size(); ++i) {
        EXPECT_EQ(filtered[i].pt, strong[i].pt);
        EXPECT_EQ(filtered[i].response, strong[i].response);
    }
}

TEST(FastGrid, OwnFast9IsOpenCvsFastCornerForCorner) {
    // Same corners, responses and order as cv::FAST (TYPE_9_16, non-maximum suppression) on
    // real frames and every pyramid level size, at both thresholds, and on narrow images
    // (the scalar path) and flat ones (no corner).
    std::vector<cv::Mat> images;
    for (const char* frame : {"/rgb/1000.000000.jpg", "/rgb/1002.000000.jpg"}) {
        const cv::Mat gray = cv::imread(std::string(SEMNAV_SAMPLE_DIR) + frame, cv::IMREAD_GRAYSCALE);
        ASSERT_FALSE(gray.empty()) << frame;
        for (double s = 1.0; s < 4.0; s *= 1.2) {
            cv::Mat level;
            cv::resize(gray, level, cv::Size(), 1 / s, 1 / s, cv::INTER_LINEAR_EXACT);
            images.push_back(level);
        }
    }
    images.push_back(test::make_texture(21, 40, 12));
    images.push_back(test::make_texture(7, 7, 13));
    images.push_back(test::make_texture(640, 480, 14)(cv::Rect(16, 16, 300, 200)));  // a region
    images.push_back(cv::Mat(50, 60, CV_8U, cv::Scalar(128)));
    FastGridDetector detector;
    size_t total = 0;
    for (const cv::Mat& image : images)
        for (int threshold : {0, 7, 20, 254, 255}) {
            std::vector<cv::KeyPoint> expected, ours;
            cv::FAST(image, expected, threshold, true);
            detector.fast9(image, threshold, ours);
            ASSERT_EQ(ours.size(), expected.size()) << image.size() << " t " << threshold;
            for (size_t i = 0; i < ours.size(); ++i) {
                ASSERT_EQ(ours[i].pt, expected[i].pt) << i;
                ASSERT_EQ(ours[i].response, expected[i].response) << ours[i].pt;
            }
            total += ours.size();
        }
    EXPECT_GT(total, 10000u);
}

TEST(OrbConfig, RefusesFastThresholdsNoPixelCanPass) {
    OrbConfig config;
    config.fast_threshold = 255;
    EXPECT_THROW(config.validate(), InputError);
    config.fast_threshold = 254;
    EXPECT_NO_THROW(config.validate());
}

TEST(FastGrid, WeakCellsFallBackAndStrongCellsKeepOnlyStrongCorners) {
    // Left half textured at full contrast, right half at 1/8 of it: the right cells have no
    // corner at 20, so they keep their weaker ones; the left cells keep only corners >= 20.
    cv::Mat image = test::make_texture(320, 240, 6);
    cv::Mat right = image(cv::Rect(160, 0, 160, 240));
    right.convertTo(right, CV_8U, 1.0 / 8, 100);
    FastGridDetector fast;
    std::vector<cv::KeyPoint> corners;
    fast.detect(image, 20, 7, corners);
    // The grid as the detector lays it: 30 px cells over [16, size - 16), corners 3 px inside.
    const cv::Rect area = FastGridDetector::area(image.size());
    const int cols = area.width / 30, rows = area.height / 30;
    const int cell_w = (area.width + cols - 1) / cols, cell_h = (area.height + rows - 1) / rows;
    std::vector<int> strong(cols * rows, 0), weak(cols * rows, 0);
    int weak_right = 0, right_total = 0;
    for (const cv::KeyPoint& kp : corners) {
        EXPECT_GE(kp.pt.x, 19);
        EXPECT_GE(kp.pt.y, 19);
        EXPECT_LT(kp.pt.x, 320 - 19);
        EXPECT_LT(kp.pt.y, 240 - 19);
        const int c = std::min(cols - 1, (int(kp.pt.x) - 19) / cell_w);
        const int r = std::min(rows - 1, (int(kp.pt.y) - 19) / cell_h);
        ++(kp.response >= 20 ? strong : weak)[r * cols + c];
        if (kp.pt.x > 180) {
            ++right_total;
            if (kp.response < 20) ++weak_right;
        }
    }
    EXPECT_GT(right_total, 20);  // 44 on aarch64, whose OpenCV rounds the texture a little differently
    EXPECT_EQ(weak_right, right_total);
    for (int cell = 0; cell < cols * rows; ++cell) EXPECT_TRUE(strong[cell] == 0 || weak[cell] == 0) << cell;
}

TEST(OrbDescriptor, PatternReadFromOpenCvGivesOpenCvsDescriptorsAtEveryAngle) {
    const cv::Mat image = test::make_texture(320, 240, 7);
    std::vector<cv::KeyPoint> keypoints;
    std::vector<cv::Point> pixels;
    std::vector<float> angles;
    for (int i = 0; i < 300; ++i) {
        pixels.emplace_back(40 + (i * 37) % 240, 40 + (i * 17) % 160);
        angles.push_back(i * 1.2f);
        keypoints.emplace_back(cv::Point2f(pixels.back()), 31.0f, angles.back(), 0.0f, 0);
    }
    cv::Mat expected;
    cv::ORB::create(300, 1.2f, 1, 19, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20)->compute(image, keypoints, expected);
    ASSERT_EQ(expected.rows, 300);
    cv::Mat ours(300, kDescriptorBytes, CV_8U);
    compute_orb_descriptors(blur_as_opencv_orb(image), pixels, angles, OrbPattern::opencv(), ours, 0);
    EXPECT_EQ(cv::norm(expected, ours, cv::NORM_HAMMING), 0);
}

TEST(OrbDescriptor, IntensityCentroidIsTheMomentAngleOverTheCircularPatch) {
    const cv::Mat image = test::make_texture(200, 200, 8);
    for (int i = 0; i < 200; ++i) {
        const int x = 20 + (i * 31) % 160, y = 20 + (i * 7) % 160;
        double m10 = 0, m01 = 0;
        for (int v = -15; v <= 15; ++v)
            for (int u = -15; u <= 15; ++u) {
                if (u * u + v * v > 15 * 15 + 15) continue;  // the symmetric ORB circle
                m10 += u * image.at<uchar>(y + v, x + u);
                m01 += v * image.at<uchar>(y + v, x + u);
            }
        double expected = std::atan2(m01, m10) * 180 / CV_PI;
        if (expected < 0) expected += 360;
        double diff = std::abs(intensity_centroid_angle(image, x, y) - expected);
        EXPECT_LT(std::min(diff, 360 - diff), 2.0) << x << "," << y;
    }
}

TEST(OrbExtractor, DescriptorsAgreeWithOpenCvOnTheSameKeypoints) {
    // The one difference to OpenCV's compute, on its own pyramid: it blurs with the
    // floating-point Gaussian, we with the faster fixed-point one, which rounds ~2 % of pixels
    // one grey level apart; a bit differs only where a test compares such near-equal pixels.
    const cv::Mat image = test::make_texture(640, 480, 9);
    OrbExtractor extractor;
    std::vector<cv::KeyPoint> keypoints;
    cv::Mat ours;
    extractor.extract(image, keypoints, ours);
    std::vector<cv::KeyPoint> theirs_kp = keypoints;
    cv::Mat theirs;
    opencv_orb()->compute(image, theirs_kp, theirs);
    ASSERT_EQ(theirs.rows, ours.rows);
    int level0 = 0;
    while (level0 < ours.rows && keypoints[level0].octave == 0) ++level0;
    ASSERT_GT(level0, 100);
    EXPECT_LT(mean_bits_apart(ours.rowRange(0, level0), theirs.rowRange(0, level0)), 1.0);
    EXPECT_LT(mean_bits_apart(ours, theirs), 1.0);
}

TEST(OrbExtractor, SameImageSameFeaturesWhateverCameBefore) {
    // Buffers are reused between frames: a frame of another size in between changes nothing.
    const cv::Mat image = test::make_texture(640, 480, 10);
    OrbExtractor extractor;
    std::vector<cv::KeyPoint> first, again, small;
    cv::Mat first_d, again_d, small_d;
    extractor.extract(image, first, first_d);
    extractor.extract(test::make_texture(320, 240, 11), small, small_d);
    extractor.extract(image, again, again_d);
    ASSERT_EQ(first.size(), again.size());
    for (size_t i = 0; i < first.size(); ++i) {
        EXPECT_EQ(first[i].pt, again[i].pt);
        EXPECT_EQ(first[i].angle, again[i].angle);
    }
    EXPECT_EQ(cv::norm(first_d, again_d, cv::NORM_HAMMING), 0);
    EXPECT_NE(first_d.data, again_d.data);
}
