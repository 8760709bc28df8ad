#pragma once
#include <string>
#include <vector>

#include "semnav/core/se3.hpp"

namespace semnav {

struct StampedPose {
    double timestamp;
    SE3 T_w_c;
};

/// TUM RGB-D trajectory format: "timestamp tx ty tz qx qy qz qw" per line (camera to world).
void write_tum_trajectory(const std::string& path, const std::vector<StampedPose>& poses);
/// Reads a TUM trajectory; throws std::runtime_error naming the file and line when malformed.
std::vector<StampedPose> read_tum_trajectory(const std::string& path);

}  // namespace semnav
