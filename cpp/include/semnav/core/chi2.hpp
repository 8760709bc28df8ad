#pragma once

namespace semnav {

/// Chi-square thresholds at 95% for 2 (u, v) and 3 (u, v, u_right) degrees of freedom,
/// used to classify reprojection residuals whitened by the keypoint level's sigma.
constexpr double kChi2Mono = 5.991;
constexpr double kChi2Stereo = 7.815;

}  // namespace semnav
