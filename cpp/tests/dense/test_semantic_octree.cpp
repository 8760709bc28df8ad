#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "semnav/dense/semantic_octree.hpp"

using namespace semnav;

TEST(SemanticOctree, RaysCarveFreeSpaceAndVoxelsKeepTheirMajorityClass) {
    SemanticOctree tree(0.05, 6.0);
    std::vector<Vec3> wall;
    std::vector<uint8_t> classes;
    for (double y = -0.5; y <= 0.5; y += 0.02)
        for (double z = -0.5; z <= 0.5; z += 0.02) {
            wall.emplace_back(2.0, y, z);
            classes.push_back(y > 0.2 ? 3 : 2);
        }
    tree.insert(Vec3::Zero(), wall, classes);
    EXPECT_TRUE(tree.occupied_at(Vec3(2.0, 0.0, 0.0)));
    EXPECT_FALSE(tree.occupied_at(Vec3(1.0, 0.0, 0.0)));  // on the rays: free
    EXPECT_EQ(tree.label_at(Vec3(2.0, -0.3, 0.0)), 2);
    EXPECT_EQ(tree.label_at(Vec3(2.0, 0.4, 0.0)), 3);
    EXPECT_EQ(tree.label_at(Vec3(1.0, 0.0, 0.0)), kUnclassified);
    const OctreeStats stats = tree.stats();
    EXPECT_EQ(stats.scans, 1u);
    EXPECT_GT(stats.occupied_leaves, 300u);
    EXPECT_GT(stats.memory_bytes, 0u);

    const std::string path = ::testing::TempDir() + "semnav_octree_test.ot";
    tree.write(path, {{0, 0, 0}, {0, 0, 0}, {10, 200, 10}, {200, 10, 10}});
    std::ifstream in(path);
    std::string header;
    std::getline(in, header);
    EXPECT_NE(header.find("Octomap OcTree file"), std::string::npos);
    std::string line, id;
    while (std::getline(in, line))
        if (line.rfind("id ", 0) == 0) {
            id = line;
            break;
        }
    EXPECT_EQ(id, "id ColorOcTree");
    std::remove(path.c_str());
}
