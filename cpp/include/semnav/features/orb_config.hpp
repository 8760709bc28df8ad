#pragma once
#include <vector>

namespace semnav {

/// Parameters of the ORB front end (defaults as in ORB-SLAM, except the fallback threshold).
struct OrbConfig {
    int num_features = 1000;
    int num_levels = 8;
    double scale_factor = 1.2;
    int fast_threshold = 20;      ///< initial FAST threshold per grid cell
    /// Fallback where a cell has no corner at the initial one. ORB-SLAM's 7 leaves weakly
    /// textured cells empty; 3 gives them corners: redkitchen SfM ATE 0.73 -> 0.65 cm, a plain
    /// cabinet starts its map at once (benchmarks/results/fast_threshold.md).
    int fast_min_threshold = 3;

    void validate() const;
    /// Also checks that the top pyramid level of a width x height image keeps room for
    /// features (kMinLevelPixels on its shorter side).
    void validate_for_image(int width, int height) const;

    /// FAST needs 19 px of margin on each side (OpenCV ORB's edge threshold) and a few pixels
    /// between; a smaller level has no place for a corner, and an empty one breaks resizing.
    static constexpr int kMinLevelPixels = 40;
};

/// Scale of every pyramid level and the squared-sigma used to weight residuals.
struct ScalePyramid {
    std::vector<double> scale;         ///< scale_factor^level
    std::vector<double> sigma2;        ///< scale^2 (pixel noise grows with the level)
    std::vector<double> inv_sigma2;
    double log_scale_factor = 0.0;

    explicit ScalePyramid(const OrbConfig& config = {});
    int levels() const { return static_cast<int>(scale.size()); }
    /// Level at which a point seen at `distance` (with max_distance at level 0) is predicted.
    int predict_level(double distance, double max_distance) const;
};

}  // namespace semnav
