#pragma once
// 3D pairs with a known consensus, for the rigid RANSAC's tests and its micro-benchmark.
#include <random>
#include <vector>

#include "semnav/core/se3.hpp"

namespace semnav::testing {

struct PairSet {
    std::vector<Vec3> src, dst;
    std::vector<double> tolerance;  ///< as tracking sets it: 3 cm + 2 % of the depth
};

/// `pairs` pairs in a 3 m room of which the first `consensus` follow T (with 5 mm noise) and
/// the rest are false matches: points of the same room paired at random.
inline PairSet pairs_with_consensus(const SE3& T, int pairs, int consensus, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1.5, 1.5);
    std::normal_distribution<double> noise(0, 0.005);
    PairSet set;
    for (int i = 0; i < pairs; ++i) {
        const Vec3 p(u(rng), u(rng), 2.5 + u(rng));
        set.src.push_back(p);
        set.dst.push_back(i < consensus ? Vec3(T * p + Vec3(noise(rng), noise(rng), noise(rng)))
                                        : Vec3(u(rng), u(rng), 2.5 + u(rng)));
        set.tolerance.push_back(0.03 + 0.02 * set.dst.back().z());
    }
    return set;
}

}  // namespace semnav::testing
