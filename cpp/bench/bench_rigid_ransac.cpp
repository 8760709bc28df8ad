// The 3D-3D RANSAC that poses a frame against a keyframe (tracking's fallback after a jump,
// relocalisation, map merging): time per call, draws and how often a consensus is found, for
// the adaptive draws and for the fixed 200 draws tracking used before. 100 pair sets per case,
// cycled through. benchmarks/rigid_ransac.py runs it and writes the table.
#include <benchmark/benchmark.h>

#include <vector>

#include "../tests/rigid_pairs.hpp"
#include "semnav/geometry/rigid_alignment.hpp"

namespace {

using semnav::RigidRansacOptions;
using semnav::testing::PairSet;

std::vector<PairSet> pair_sets(int pairs, int consensus) {
    semnav::Vec6 xi;
    xi << 0.3, -0.2, 0.4, 0.05, 0.2, -0.1;
    std::vector<PairSet> sets;
    for (uint32_t seed = 0; seed < 100; ++seed)
        sets.push_back(semnav::testing::pairs_with_consensus(semnav::se3_exp(xi), pairs, consensus, 1000 + seed));
    return sets;
}

// Args: adaptive (1) or fixed 200 draws (0), pairs, of which the consensus.
void BM_RigidRansac(benchmark::State& state) {
    const bool adaptive = state.range(0) != 0;
    const std::vector<PairSet> sets = pair_sets(static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
    RigidRansacOptions options;
    options.min_inliers = 10;  // the tracker's consensus
    if (!adaptive) options.max_iterations = options.min_iterations;
    size_t calls = 0, found = 0, draws = 0;
    for (auto _ : state) {
        const PairSet& set = sets[calls % sets.size()];
        options.seed = static_cast<uint32_t>(calls);
        const auto result = semnav::ransac_rigid(set.src, set.dst, set.tolerance, options);
        benchmark::DoNotOptimize(result.T_dst_src);
        found += result.success;
        draws += result.draws;
        ++calls;
    }
    state.counters["found"] = static_cast<double>(found) / static_cast<double>(calls);
    state.counters["draws"] = static_cast<double>(draws) / static_cast<double>(calls);
}

}  // namespace

BENCHMARK(BM_RigidRansac)
    ->ArgNames({"adaptive", "pairs", "consensus"})
    ->ArgsProduct({{0, 1}, {40}, {10}})
    ->ArgsProduct({{0, 1}, {80}, {0, 10, 20}})
    ->ArgsProduct({{0, 1}, {100}, {60}})
    ->ArgsProduct({{0, 1}, {200}, {20}})
    ->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
