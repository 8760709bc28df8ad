#include <gtest/gtest.h>

#include <random>

#include "semnav/core/error.hpp"
#include "semnav/semantics/labelled_objects.hpp"

using namespace semnav;

namespace {
constexpr uint8_t kRoad = 3, kPole = 2, kCar = 8;

// Two poles 2 m apart (0.1 m thick, 0 to 3 m high), a car (4 x 1.8 x 1.4 m), road underfoot.
std::vector<LabelledPoint> street() {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<LabelledPoint> p;
    for (double x0 : {0.0, 2.0})
        for (int i = 0; i < 200; ++i) p.push_back({Vec3(x0 + 0.1 * u(rng), 5 + 0.1 * u(rng), 3 * u(rng)), kPole, 0.8f, 4});
    for (int i = 0; i < 400; ++i)
        p.push_back({Vec3(4 + 4 * u(rng), 8 + 1.8 * u(rng), 1.4 * u(rng)), kCar, 1.0f, 6});
    for (int i = 0; i < 500; ++i) p.push_back({Vec3(10 * u(rng), 10 * u(rng), 0.0), kRoad, 1.0f, 3});
    p.push_back({Vec3(-5, -5, 1), kPole, 1.0f, 1});  // one stray pole point: not an object
    return p;
}
}  // namespace

TEST(LabelledObjects, ThingsBecomeObjectsStuffDoesNot) {
    std::array<bool, 256> things{};
    things[kPole] = things[kCar] = true;
    const auto objects = cluster_labelled_points(street(), things, Vec3::UnitZ(), LabelledObjectConfig{});
    ASSERT_EQ(objects.size(), 3u);
    int poles = 0, cars = 0;
    for (const LabelledObject& o : objects) {
        EXPECT_NE(o.label, kRoad);
        if (o.label == kPole) {
            ++poles;
            EXPECT_NEAR(o.centroid_w.z(), 1.5, 0.1);
            EXPECT_NEAR(o.extent.z(), 3.0, 0.15);
            EXPECT_LT(o.extent.x(), 0.15);
            EXPECT_NEAR(o.confidence, 0.8, 1e-6);
            EXPECT_EQ(o.observations, 4);
            EXPECT_EQ(o.points, 200);
        }
        if (o.label == kCar) {
            ++cars;
            EXPECT_NEAR(o.centroid_w.x(), 6.0, 0.1);
            EXPECT_NEAR(o.centroid_w.y(), 8.9, 0.1);
            EXPECT_NEAR(o.extent.x(), 4.0, 0.1);  // the long axis first
            EXPECT_NEAR(o.extent.y(), 1.8, 0.15);
            EXPECT_NEAR(std::abs(o.axis_w.x()), 1.0, 0.02);
        }
    }
    EXPECT_EQ(poles, 2);
    EXPECT_EQ(cars, 1);
}

TEST(LabelledObjects, SameInputSameObjectsAndBadConfigRefused) {
    std::array<bool, 256> things{};
    things[kPole] = true;
    const auto a = cluster_labelled_points(street(), things, Vec3::UnitZ(), LabelledObjectConfig{});
    const auto b = cluster_labelled_points(street(), things, Vec3::UnitZ(), LabelledObjectConfig{});
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].centroid_w, b[i].centroid_w);
    LabelledObjectConfig bad;
    bad.link = 0;
    EXPECT_THROW(cluster_labelled_points(street(), things, Vec3::UnitZ(), bad), InputError);
    EXPECT_THROW(cluster_labelled_points(street(), things, Vec3::Zero(), LabelledObjectConfig{}), InputError);
}
