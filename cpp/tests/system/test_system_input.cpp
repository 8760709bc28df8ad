#include <gtest/gtest.h>

#include "../synthetic.hpp"
#include "semnav/core/error.hpp"
#include "semnav/system/system.hpp"

using namespace semnav;

namespace {
SystemConfig config() {
    SystemConfig c;
    c.camera = test::test_camera();
    return c;
}
}  // namespace

TEST(SystemInput, RejectsWrongTypesAndSizes) {
    System system(config());
    const cv::Mat rgb(480, 640, CV_8UC3, cv::Scalar(0)), depth(480, 640, CV_32F, cv::Scalar(1.0f));
    EXPECT_THROW(system.track(0.0, cv::Mat(480, 640, CV_8UC1), depth), InputError);
    EXPECT_THROW(system.track(0.1, rgb, cv::Mat(480, 640, CV_16UC1)), InputError);
    EXPECT_THROW(system.track(0.2, rgb, cv::Mat(240, 320, CV_32F)), InputError);
    EXPECT_THROW(system.track(0.3, cv::Mat(240, 320, CV_8UC3), cv::Mat(240, 320, CV_32F)), InputError);
}

TEST(SystemInput, RejectsNonIncreasingTimestamps) {
    System system(config());
    const cv::Mat rgb(480, 640, CV_8UC3, cv::Scalar(0)), depth(480, 640, CV_32F, cv::Scalar(1.0f));
    system.track(1.0, rgb, depth);
    EXPECT_THROW(system.track(1.0, rgb, depth), InputError);
    EXPECT_THROW(system.track(0.5, rgb, depth), InputError);
    EXPECT_THROW(system.track(std::nan(""), rgb, depth), InputError);
    EXPECT_NO_THROW(system.track(1.5, rgb, depth));
}

TEST(SystemInput, RejectsBadConfig) {
    SystemConfig c = config();
    c.orb.num_features = 0;
    EXPECT_THROW(System{c}, InputError);
    c = config();
    c.depth.max_depth = 0.1;
    EXPECT_THROW(System{c}, InputError);
    c = config();
    c.tracking.keyframe_tracked_ratio = 1.5;
    EXPECT_THROW(System{c}, InputError);
}

TEST(SystemInput, RejectsSettingsThatCanNeverTrack) {
    SystemConfig c = config();
    c.orb.num_levels = 16;  // each valid alone; together the top level is under a pixel
    c.orb.scale_factor = 1.99;
    EXPECT_THROW(System{c}, InputError);
    c = config();
    c.tracking.min_init_features = c.orb.num_features + 1;
    EXPECT_THROW(System{c}, InputError);
    c = config();
    c.depth.border_fraction = 0.49;
    EXPECT_THROW(System{c}, InputError);
    c = config();
    c.camera.cx = -5000;
    EXPECT_THROW(System{c}, InputError);
}
