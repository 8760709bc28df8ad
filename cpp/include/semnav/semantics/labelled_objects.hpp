#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "semnav/core/se3.hpp"

namespace semnav {

/// A map point as the object clustering sees it: position, fused label, the label's share of
/// the point's votes and how many keyframes observe it.
struct LabelledPoint {
    Vec3 p_w;
    uint8_t label;
    float share;
    int observations;
};

struct LabelledObjectConfig {
    double link = 0.3;     ///< metres: points of one class closer than about this are one object
    int min_points = 5;    ///< fewer labelled points are not believed to be a thing
    void validate() const;
};

/// A thing the network named (a pole, a car, a person): same-class map points that lie together.
struct LabelledObject {
    uint8_t label;
    Vec3 centroid_w;
    Vec3 extent;        ///< along axis_w, across it (both in the floor plane), and along up
    Vec3 axis_w;        ///< the footprint's long axis, perpendicular to up
    int points;
    int observations;   ///< the most keyframes that observe one of its points
    double confidence;  ///< mean share of its points' votes that went to the class
};

/// Clusters the labelled points of the classes with `is_object[label]` (things, not stuff such
/// as road or sky): points of one class in 26-connected cells of `link` metres are one object.
/// Deterministic: objects ordered by class, then by their lowest cell.
std::vector<LabelledObject> cluster_labelled_points(const std::vector<LabelledPoint>& points,
                                                    const std::array<bool, 256>& is_object, const Vec3& up_w,
                                                    const LabelledObjectConfig& config);

}  // namespace semnav
