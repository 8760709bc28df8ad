#include <gtest/gtest.h>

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
