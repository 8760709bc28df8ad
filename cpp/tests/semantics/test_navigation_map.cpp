#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "semnav/semantics/floor_plane.hpp"
#include "semnav/semantics/navigation_map.hpp"

using namespace semnav;

namespace {
// A floor (z = 0) 4 x 4 m, a table top at 0.75 m, a shelf at 1.5 m, a wall at x = 2.
std::vector<Vec3> scene() {
    std::vector<Vec3> p;
    for (double x = -2; x < 2; x += 0.02)
        for (double y = -2; y < 2; y += 0.02) p.emplace_back(x, y, 0.0);
    for (double x = 0.5; x < 1.3; x += 0.02)
        for (double y = 0.0; y < 0.6; y += 0.02) p.emplace_back(x, y, 0.75);
    for (double x = -1.0; x < -0.6; x += 0.02)
        for (double y = -1.0; y < -0.2; y += 0.02) p.emplace_back(x, y, 1.5);
    for (double y = -2; y < 2; y += 0.02)
        for (double z = 0; z < 2.4; z += 0.02) p.emplace_back(2.0, y, z);
    return p;
}
}  // namespace

TEST(FloorPlane, FoundBelowTheCameraNotAtTableHeight) {
    const std::vector<Vec3> points = scene();
    const Vec3 up_prior = Vec3(0.3, 0.1, 1).normalized();  // a tilted camera's up
    const auto floor = fit_floor(points, up_prior, Vec3(0, 0, 1.4), FloorFitConfig{});
    ASSERT_TRUE(floor);
    EXPECT_GT(floor->normal.dot(Vec3::UnitZ()), std::cos(0.5 * M_PI / 180));
    EXPECT_NEAR(floor->d, 0.0, 0.01);
}

TEST(FloorPlane, AFarFloorBentByTheDepthIsNotALowerLevel) {
    // Depth bends the far floor (here 12 mm x (x - 2 m)^2 down beyond 2 m, 11 cm at 5 m); the
    // near floor, seen with more pixels, holds most points. Planes fitted to the bent part are
    // tilted and lower at the camera: with 5 deg / 5 cm for "another level", one of them was
    // taken for the floor, 0.8-3.8 deg and up to 14 cm off, for 8 of 10 seeds.
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> unit(0.0, 1.0), across(-1.5, 1.5), height(0.0, 2.5);
    std::normal_distribution<double> noise(0.0, 0.005);
    std::vector<Vec3> points;
    for (int i = 0; i < 30000; ++i) {
        const double x = 0.3 + 4.7 * std::pow(unit(rng), 2.0);  // denser near the camera
        const double bend = x > 2.0 ? -0.012 * (x - 2.0) * (x - 2.0) : 0.0;
        points.emplace_back(x, across(rng), bend + noise(rng));
    }
    for (int i = 0; i < 60000; ++i) points.emplace_back(5.5 + noise(rng), 2 * across(rng), height(rng));
    for (uint64_t seed = 1; seed <= 10; ++seed) {
        FloorFitConfig config;
        config.seed = seed;
        const auto floor = fit_floor(points, Vec3(0.3, 0, 0.95).normalized(), Vec3(0, 0, 1.4), config);
        ASSERT_TRUE(floor) << seed;
        EXPECT_GT(floor->normal.dot(Vec3::UnitZ()), std::cos(1.0 * M_PI / 180)) << seed;
        EXPECT_NEAR(floor->d, 0.0, 0.02) << seed;
    }
}

TEST(NavigationMap, ClassesAndObjectsOfAKnownScene) {
    NavigationMap map(Plane{Vec3::UnitZ(), 0.0}, NavigationConfig{});
    map.integrate(scene());
    int wall = 0, overhang = 0, obstacle = 0, total_wall = 0;
    for (const NavVoxel& v : map.voxels()) {
        if (v.centre_w.x() > 1.99 && v.centre_w.x() < 2.06 && v.height > 0.1) {
            ++total_wall;
            wall += v.cls == NavClass::Wall;
        }
        if (v.height > 1.4 && v.height < 1.6 && v.centre_w.x() < 0) overhang += v.cls == NavClass::Overhang;
        if (std::abs(v.height - 0.75) < 0.03) obstacle += v.cls == NavClass::Obstacle;
    }
    EXPECT_EQ(wall, total_wall);
    EXPECT_GT(overhang, 50);
    EXPECT_GT(obstacle, 100);
    bool table = false, low_ceiling = false;
    for (const NavObject& o : map.objects()) {
        if (o.kind == "table-height surface") {
            table = true;
            EXPECT_NEAR(o.centroid_w.x(), 0.9, 0.05);
            EXPECT_NEAR(o.centroid_w.y(), 0.3, 0.05);
            EXPECT_NEAR(o.top, 0.75, 0.03);
        }
        if (o.kind == "low ceiling") {
            low_ceiling = true;
            EXPECT_NEAR(o.centroid_w.z(), 1.5, 0.05);
        }
    }
    EXPECT_TRUE(table);
    EXPECT_TRUE(low_ceiling);
}

namespace {
// A floor (z = 0) with a flight of four steps up (rise 0.17 m, tread 0.28 m, 1 m wide) to a
// landing along +x from x = 1, and beside it a flight of four steps down along +x from x = 1.
// Treads and risers are sampled as depth would see them (risers facing the wearer only).
std::vector<Vec3> stairwell() {
    std::vector<Vec3> p;
    auto patch = [&p](double x0, double x1, double y0, double y1, double z) {
        for (double x = x0; x < x1; x += 0.02)
            for (double y = y0; y < y1; y += 0.02) p.emplace_back(x, y, z);
    };
    auto riser = [&p](double x, double y0, double y1, double z0, double z1) {
        for (double y = y0; y < y1; y += 0.02)
            for (double z = z0; z < z1; z += 0.02) p.emplace_back(x, y, z);
    };
    const double rise = 0.17, tread = 0.28;
    patch(-1.0, 1.0, -1.5, 1.5, 0.0);
    patch(1.0, 3.5, 1.0, 1.5, 0.0);  // floor beyond, between the flights
    for (int i = 0; i < 4; ++i) {
        const double x0 = 1.0 + i * tread, x1 = i == 3 ? 3.0 : x0 + tread;
        riser(x0, -1.5, -0.5, i * rise, (i + 1) * rise);
        patch(x0, x1, -1.5, -0.5, (i + 1) * rise);  // up (the last one is the landing)
        patch(x0, x1, 0.0, 1.0, -(i + 1) * rise);    // down
    }
    return p;
}
}  // namespace

TEST(NavigationMap, StairsUpAndDownAreStairsNotStepsSeatsAndTables) {
    NavigationMap map(Plane{Vec3::UnitZ(), 0.0}, NavigationConfig{});
    map.integrate(stairwell());
    int up = 0, down = 0;
    for (const NavObject& o : map.objects()) {
        EXPECT_TRUE(o.kind == "stairs up" || o.kind == "stairs down") << o.kind;  // landings included
        if (o.kind == "stairs up") {
            ++up;
            EXPECT_EQ(o.steps, 4);
            EXPECT_NEAR(o.bottom, 0.17, 0.03);
            EXPECT_NEAR(o.top, 0.51, 0.03);  // the landing at 0.68 is not a step
            EXPECT_NEAR(o.centroid_w.y(), -1.0, 0.05);
            EXPECT_NEAR(o.centroid_w.x(), 1.42, 0.06);
        }
        if (o.kind == "stairs down") {
            ++down;
            EXPECT_EQ(o.steps, 4);
            EXPECT_NEAR(o.top, -0.17, 0.03);
            EXPECT_NEAR(o.centroid_w.y(), 0.5, 0.05);
        }
    }
    EXPECT_EQ(up, 1);
    EXPECT_EQ(down, 1);
}

TEST(NavigationMap, StepsThatStartAboveTheFloorAreNotStairs) {
    // Things stacked on a counter 0.7 m up read as treads and risers (a localised kitchen
    // walk called them "stairs up", bottom 0.70 m, top 0.96 m): no one walks a flight that
    // neither starts nor ends at their floor.
    std::vector<Vec3> p;
    auto patch = [&p](double x0, double x1, double z) {
        for (double x = x0; x < x1; x += 0.02)
            for (double y = -0.5; y < 0.5; y += 0.02) p.emplace_back(x, y, z);
    };
    auto riser = [&p](double x, double z0, double z1) {
        for (double y = -0.5; y < 0.5; y += 0.02)
            for (double z = z0; z < z1; z += 0.02) p.emplace_back(x, y, z);
    };
    for (double x = -1.5; x < 0.0; x += 0.02)
        for (double y = -1.0; y < 1.0; y += 0.02) p.emplace_back(x, y, 0.0);
    const double rise = 0.13, tread = 0.28;
    patch(0.0, 0.6, 0.70);  // the counter top
    for (int i = 0; i < 3; ++i) {
        const double x0 = 0.6 + i * tread;
        riser(x0, 0.70 + i * rise, 0.70 + (i + 1) * rise);
        patch(x0, i == 2 ? x0 + 0.6 : x0 + tread, 0.70 + (i + 1) * rise);
    }
    NavigationMap map(Plane{Vec3::UnitZ(), 0.0}, NavigationConfig{});
    map.integrate(p);
    for (const NavObject& o : map.objects()) EXPECT_EQ(o.kind.rfind("stairs", 0), std::string::npos) << o.kind;
}

TEST(NavigationMap, OneStepIsAStepNotStairs) {
    std::vector<Vec3> p;
    for (double x = -1; x < 1; x += 0.02)
        for (double y = -1; y < 1; y += 0.02) p.emplace_back(x, y, x < 0.3 ? 0.0 : 0.15);
    NavigationMap map(Plane{Vec3::UnitZ(), 0.0}, NavigationConfig{});
    map.integrate(p);
    bool step = false;
    for (const NavObject& o : map.objects()) {
        EXPECT_EQ(o.kind.rfind("stairs", 0), std::string::npos) << o.kind;
        step |= o.kind == "step up";
    }
    EXPECT_TRUE(step);
}

TEST(NavigationMap, RemovingAScanTakesBackExactlyItsVotes) {
    // Integrating A and B, then removing B, is the map of A alone: what re-integrating a
    // keyframe that bundle adjustment moved relies on.
    std::vector<Vec3> a = scene(), b;
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-2, 2);
    for (int i = 0; i < 20000; ++i) b.emplace_back(u(rng), u(rng), 0.5 + 0.25 * u(rng));
    NavigationMap only_a(Plane{Vec3::UnitZ(), 0.0}, NavigationConfig{});
    only_a.integrate(a);
    NavigationMap both(Plane{Vec3::UnitZ(), 0.0}, NavigationConfig{});
    both.integrate(a);
    both.integrate(b);
    EXPECT_GT(both.occupied(), only_a.occupied());
    NavigationMap again(Plane{Vec3::UnitZ(), 0.0}, NavigationConfig{});
    again.integrate(a);
    again.integrate(b);
    again.remove(b);
    ASSERT_EQ(again.occupied(), only_a.occupied());
    const auto va = only_a.voxels(), vb = again.voxels();
    ASSERT_EQ(va.size(), vb.size());
    for (size_t i = 0; i < va.size(); ++i) EXPECT_EQ(va[i].cls, vb[i].cls);
    EXPECT_EQ(only_a.objects().size(), again.objects().size());
}
