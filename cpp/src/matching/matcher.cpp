#include "semnav/matching/matcher.hpp"

#include <limits>

#include "semnav/features/descriptor.hpp"

namespace semnav {
namespace {

struct Best {
    int distance = 256, second = 256, index = -1, level = -1, second_level = -1;
};

// Best and second-best keypoint for `descriptor` among `candidates`; keypoints already
// matched to a point with observations are skipped, and so is one whose virtual right
// coordinate disagrees with the predicted one.
Best best_candidate(const Frame& frame, const std::vector<int>& candidates, const cv::Mat& descriptor,
                    double predicted_u_right, double radius) {
    Best best;
    const FrameFeatures& f = *frame.features;
    for (int i : candidates) {
        if (frame.points[i] && frame.points[i]->num_observations() > 0) continue;
        if (predicted_u_right > 0 && f.u_right[i] > 0 && std::abs(predicted_u_right - f.u_right[i]) > radius)
            continue;
        const int d = hamming_distance(descriptor.data, f.descriptor(i));
        if (d < best.distance) {
            best.second = best.distance;
            best.second_level = best.level;
            best.distance = d;
            best.index = i;
            best.level = f.keypoints[i].octave;
        } else if (d < best.second) {
            best.second = d;
            best.second_level = f.keypoints[i].octave;
        }
    }
    return best;
}

void apply_rotation_check(Frame& frame, const RotationHistogram& histogram, int& matches) {
    for (int i : histogram.rejected()) {
        frame.points[i] = nullptr;
        --matches;
    }
}

}  // namespace

int Matcher::search_by_projection(Frame& current, const Frame& last, double radius,
                                  bool check_orientation) const {
    int matches = 0;
    RotationHistogram histogram;
    const FrameFeatures& cf = *current.features;
    for (size_t i = 0; i < last.points.size(); ++i) {
        const auto& point = last.points[i];
        if (!point || last.outlier[i]) continue;
        const Vec3 p_c = current.T_c_w * point->position();
        if (p_c.z() <= 0) continue;
        const Vec2 uv = camera_.project(p_c);
        if (!camera_.in_image(uv)) continue;
        const int level = last.features->keypoints[i].octave;
        const double r = radius * pyramid_.scale[level];
        const std::vector<int> candidates =
            cf.in_area(uv.x(), uv.y(), r, std::max(0, level - 1), level + 1);
        if (candidates.empty()) continue;
        const double u_right = uv.x() - camera_.bf() / p_c.z();
        const Best best = best_candidate(current, candidates, point->descriptor(), u_right, r);
        if (best.index < 0 || best.distance > kMatchThresholdHigh) continue;
        if (current.points[best.index]) continue;  // taken by an earlier point this pass
        current.points[best.index] = point;
        ++matches;
        if (check_orientation)
            histogram.add(last.features->keypoints[i].angle, cf.keypoints[best.index].angle, best.index);
    }
    if (check_orientation) apply_rotation_check(current, histogram, matches);
    return matches;
}

bool Matcher::is_in_frustum(MapPoint& point, const Frame& frame, double min_view_cos) const {
    point.in_view = false;
    const Vec3 p_c = frame.T_c_w * point.position();
    if (p_c.z() <= 0) return false;
    const Vec2 uv = camera_.project(p_c);
    if (!camera_.in_image(uv)) return false;
    const Vec3 center = frame.T_c_w.inverse().translation();
    const Vec3 ray = point.position() - center;
    const double distance = ray.norm();
    if (distance < point.min_distance() || distance > point.max_distance()) return false;
    const double view_cos = ray.dot(point.normal()) / distance;
    if (view_cos < min_view_cos) return false;
    point.in_view = true;
    point.proj_u = uv.x();
    point.proj_v = uv.y();
    point.proj_u_right = uv.x() - camera_.bf() / p_c.z();
    point.view_cos = view_cos;
    point.predicted_level = point.predict_level(distance, pyramid_);
    return true;
}

int Matcher::search_points_by_projection(Frame& current, const std::vector<std::shared_ptr<MapPoint>>& points,
                                         double radius) const {
    int matches = 0;
    const FrameFeatures& cf = *current.features;
    const Vec3 center = current.T_c_w.inverse().translation();
    for (const auto& point : points) {
        if (!point || point->is_bad()) continue;
        const Vec3 p_c = current.T_c_w * point->position();
        if (p_c.z() <= 0) continue;
        const Vec2 uv = camera_.project(p_c);
        if (!camera_.in_image(uv)) continue;
        const double distance = (point->position() - center).norm();
        if (distance < point->min_distance() || distance > point->max_distance()) continue;
        const int level = point->predict_level(distance, pyramid_);
        const double r = radius * pyramid_.scale[level];
        const std::vector<int> candidates = cf.in_area(uv.x(), uv.y(), r, level - 1, level + 1);
        if (candidates.empty()) continue;
        const Best best = best_candidate(current, candidates, point->descriptor(), uv.x() - camera_.bf() / p_c.z(), r);
        if (best.index < 0 || best.distance > kMatchThresholdHigh || current.points[best.index]) continue;
        current.points[best.index] = point;
        ++matches;
    }
    return matches;
}

int Matcher::search_local_points(Frame& current, const std::vector<std::shared_ptr<MapPoint>>& points, double radius) const {
    int matches = 0;
    const FrameFeatures& cf = *current.features;
    for (const auto& point : points) {
        if (!point->in_view) continue;
        const int level = point->predicted_level;
        // A point seen head-on is predicted well; one seen obliquely needs a wider window.
        const double r = radius * (point->view_cos > 0.998 ? 2.5 : 4.0) * pyramid_.scale[level];
        const std::vector<int> candidates = cf.in_area(point->proj_u, point->proj_v, r, level - 1, level);
        if (candidates.empty()) continue;
        const Best best = best_candidate(current, candidates, point->descriptor(), point->proj_u_right, r);
        if (best.index < 0 || best.distance > kMatchThresholdHigh) continue;
        if (best.level == best.second_level && best.distance > 0.8 * best.second) continue;
        if (current.points[best.index]) continue;
        current.points[best.index] = point;
        ++matches;
    }
    return matches;
}

int Matcher::search_by_descriptors(const KeyFrame& keyframe, Frame& current, float ratio, int max_distance,
                                   std::vector<std::pair<int, int>>* matches_out) const {
    return match_keyframe(keyframe, current, ratio, max_distance, nullptr, matches_out);
}

int Matcher::search_by_bow(const KeyFrame& keyframe, Frame& current, float ratio, int max_distance,
                           std::vector<std::pair<int, int>>* matches_out) const {
    // For each keyframe feature, the current frame's features under the same node.
    std::vector<const std::vector<int>*> allowed(keyframe.features().size(), nullptr);
    const FeatureVector& kf_nodes = keyframe.feature_vector();
    for (const auto& [node, current_indices] : current.feature_vector) {
        const auto it = kf_nodes.find(node);
        if (it == kf_nodes.end()) continue;
        for (int i : it->second) allowed[i] = &current_indices;
    }
    return match_keyframe(keyframe, current, ratio, max_distance, &allowed, matches_out);
}

int Matcher::match_keyframe(const KeyFrame& keyframe, Frame& current, float ratio, int max_distance,
                            const std::vector<const std::vector<int>*>* allowed,
                            std::vector<std::pair<int, int>>* matches_out) const {
    const FrameFeatures& kf = keyframe.features();
    const FrameFeatures& cf = *current.features;
    std::vector<int> best_for_current(cf.size(), 256);
    std::vector<int> owner(cf.size(), -1);
    for (size_t i = 0; i < kf.size(); ++i) {
        const auto& point = keyframe.point(i);
        if (!point || point->is_bad()) continue;
        const std::vector<int>* candidates = allowed ? (*allowed)[i] : nullptr;
        if (allowed && !candidates) continue;
        const uint8_t* d = kf.descriptor(i);
        int best = 256, second = 256, best_index = -1;
        const size_t n = candidates ? candidates->size() : cf.size();
        for (size_t k = 0; k < n; ++k) {
            const size_t j = candidates ? static_cast<size_t>((*candidates)[k]) : k;
            const int dist = hamming_distance(d, cf.descriptor(j));
            if (dist < best) {
                second = best;
                best = dist;
                best_index = static_cast<int>(j);
            } else if (dist < second) {
                second = dist;
            }
        }
        if (best_index < 0 || best > max_distance || best >= ratio * second) continue;
        if (best < best_for_current[best_index]) {  // keep the closest keyframe feature
            best_for_current[best_index] = best;
            owner[best_index] = static_cast<int>(i);
        }
    }
    RotationHistogram histogram;
    std::vector<std::pair<int, int>> pairs;
    for (size_t j = 0; j < cf.size(); ++j) {
        if (owner[j] < 0) continue;
        histogram.add(kf.keypoints[owner[j]].angle, cf.keypoints[j].angle, static_cast<int>(j));
    }
    std::vector<bool> rejected(cf.size(), false);
    for (int j : histogram.rejected()) rejected[j] = true;
    int matches = 0;
    for (size_t j = 0; j < cf.size(); ++j) {
        if (owner[j] < 0 || rejected[j]) continue;
        current.points[j] = keyframe.point(owner[j]);
        if (matches_out) matches_out->emplace_back(owner[j], static_cast<int>(j));
        ++matches;
    }
    return matches;
}

}  // namespace semnav
