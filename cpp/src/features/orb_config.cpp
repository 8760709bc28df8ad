#include "semnav/features/orb_config.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "semnav/core/error.hpp"

namespace semnav {

void OrbConfig::validate() const {
    if (num_features < 50 || num_features > 20000)
        throw InputError("orb.num_features must be in [50, 20000]");
    if (num_levels < 1 || num_levels > 16) throw InputError("orb.num_levels must be in [1, 16]");
    if (!(scale_factor > 1.0 && scale_factor < 2.0))
        throw InputError("orb.scale_factor must be in (1, 2)");
    if (fast_threshold < 1 || fast_min_threshold < 1 || fast_min_threshold > fast_threshold)
        throw InputError("orb.fast thresholds must satisfy 1 <= min <= initial");
    if (fast_threshold > 254)  // grey-level differences: no pixel passes 255
        throw InputError("orb.fast_threshold must be at most 254 (a grey-level difference)");
}

void OrbConfig::validate_for_image(int width, int height) const {
    validate();
    const double top = std::min(width, height) / std::pow(scale_factor, num_levels - 1);
    if (top < kMinLevelPixels)
        throw InputError("orb.num_levels " + std::to_string(num_levels) + " with orb.scale_factor " +
                         std::to_string(scale_factor) + " shrinks the " + std::to_string(width) + "x" +
                         std::to_string(height) + " image to " + std::to_string(static_cast<int>(top)) +
                         " px at the top level; it needs at least " + std::to_string(kMinLevelPixels) +
                         ": use fewer levels or a smaller scale factor");
}

ScalePyramid::ScalePyramid(const OrbConfig& config) {
    log_scale_factor = std::log(config.scale_factor);
    double s = 1.0;
    for (int level = 0; level < config.num_levels; ++level) {
        scale.push_back(s);
        sigma2.push_back(s * s);
        inv_sigma2.push_back(1.0 / (s * s));
        s *= config.scale_factor;
    }
}

int ScalePyramid::predict_level(double distance, double max_distance) const {
    const double ratio = max_distance / distance;
    const int level = static_cast<int>(std::ceil(std::log(ratio) / log_scale_factor));
    return std::clamp(level, 0, levels() - 1);
}

}  // namespace semnav
