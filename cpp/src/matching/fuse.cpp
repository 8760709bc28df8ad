#include "semnav/features/descriptor.hpp"
#include "semnav/map/map.hpp"
#include "semnav/matching/matcher.hpp"

namespace semnav {

int Matcher::fuse(KeyFrame& keyframe, const std::vector<std::shared_ptr<MapPoint>>& points, double radius,
                  Map& map) const {
    const FrameFeatures& f = keyframe.features();
    const Vec3 center = keyframe.camera_center();
    int fused = 0;
    for (const auto& point : points) {
        if (!point || point->is_bad() || point->observed_by(&keyframe)) continue;
        const Vec3 p_c = keyframe.T_c_w() * point->position();
        if (p_c.z() <= 0) continue;
        const Vec2 uv = camera_.project(p_c);
        if (!camera_.in_image(uv)) continue;
        const Vec3 ray = point->position() - center;
        const double distance = ray.norm();
        if (distance < point->min_distance() || distance > point->max_distance()) continue;
        if (ray.dot(point->normal()) < 0.5 * distance) continue;  // viewing angle over 60 degrees
        const int level = point->predict_level(distance, pyramid_);
        const double r = radius * pyramid_.scale[level];
        const double u_right = uv.x() - camera_.bf() / p_c.z();
        int best = 256, best_index = -1;
        for (int i : f.in_area(uv.x(), uv.y(), r)) {
            const cv::KeyPoint& kp = f.keypoints[i];
            if (kp.octave < level - 1 || kp.octave > level) continue;
            if (!f.reprojection_consistent(i, uv, u_right, pyramid_)) continue;
            const int d = hamming_distance(point->descriptor().data, f.descriptor(i));
            if (d < best) {
                best = d;
                best_index = i;
            }
        }
        if (best_index < 0 || best > kMatchThresholdLow) continue;
        const std::shared_ptr<MapPoint> existing = keyframe.point(best_index);
        if (existing && !existing->is_bad()) {
            if (existing->observation_weight() > point->observation_weight()) map.replace_point(point, existing);
            else map.replace_point(existing, point);
        } else {
            point->add_observation(&keyframe, best_index);
            keyframe.set_point(best_index, point);
        }
        ++fused;
    }
    return fused;
}

}  // namespace semnav
