#include <algorithm>

#include "semnav/matching/matcher.hpp"

namespace semnav {

void RotationHistogram::add(float angle_a, float angle_b, int index) {
    float diff = angle_a - angle_b;
    if (diff < 0) diff += 360.0f;
    int bin = static_cast<int>(diff * kBins / 360.0f);
    if (bin >= kBins) bin = 0;
    bins_[bin].push_back(index);
}

std::vector<int> RotationHistogram::rejected() const {
    int order[kBins];
    for (int i = 0; i < kBins; ++i) order[i] = i;
    std::sort(order, order + kBins, [this](int a, int b) { return bins_[a].size() > bins_[b].size(); });
    const size_t first = bins_[order[0]].size();
    std::vector<int> out;
    for (int rank = 0; rank < kBins; ++rank) {
        const size_t count = bins_[order[rank]].size();
        // A secondary bin survives only if it is substantial compared with the first.
        const bool keep = rank == 0 || (rank < 3 && count > 0.1 * first);
        if (!keep) out.insert(out.end(), bins_[order[rank]].begin(), bins_[order[rank]].end());
    }
    return out;
}

}  // namespace semnav
