#pragma once
#include <cstdint>
#include <cstring>

namespace semnav {

/// 256-bit rBRIEF descriptors are stored as 32-byte rows of a CV_8U matrix.
constexpr int kDescriptorBytes = 32;

/// Hamming distance between two 256-bit descriptors.
inline int hamming_distance(const uint8_t* a, const uint8_t* b) {
    int distance = 0;
    for (int i = 0; i < kDescriptorBytes; i += 8) {
        uint64_t wa, wb;
        std::memcpy(&wa, a + i, 8);
        std::memcpy(&wb, b + i, 8);
        distance += __builtin_popcountll(wa ^ wb);
    }
    return distance;
}

}  // namespace semnav
