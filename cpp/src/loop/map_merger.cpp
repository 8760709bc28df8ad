#include "semnav/loop/map_merger.hpp"

#include <algorithm>
#include <mutex>
#include <set>
#include <shared_mutex>

#include "semnav/camera/depth_agreement.hpp"
#include "semnav/core/error.hpp"
#include "semnav/core/log.hpp"
#include "semnav/geometry/rigid_alignment.hpp"
#include "semnav/map/frame.hpp"
#include "semnav/optimization/pose_optimizer.hpp"

namespace semnav {

void PlaceConfig::validate() const {
    if (merge_candidates < 1) throw InputError("places.merge_candidates must be >= 1");
    if (merge_min_inliers < 20) throw InputError("places.merge_min_inliers must be >= 20");
}

namespace {
// The depth range keyframes are checked in (the depth config's default maximum; the
// keyframe's readings are the sensor's own, not clipped to the configured range).
constexpr double kMaxAgreementDepth = 6.0;
}  // namespace

bool same_transform(const SE3& a, const SE3& b) {
    const SE3 difference = a.inverse() * b;
    return difference.translation().norm() < 0.10 && so3_log(difference.linear()).norm() * 180 / M_PI < 3.0;
}

int weld(Map& map, const Matcher& matcher, KeyFrame& query, KeyFrame& match) {
    const std::vector<KeyFrame*> query_side = neighbourhood(query, 10);
    const std::vector<KeyFrame*> match_side = neighbourhood(match, 10);
    const std::vector<std::shared_ptr<MapPoint>> match_points = neighbourhood_points(match_side);
    int fused = 0;
    for (KeyFrame* kf : query_side) fused += matcher.fuse(*kf, match_points, 3.0, map);
    for (KeyFrame* kf : query_side) kf->update_connections();
    for (KeyFrame* kf : match_side) kf->update_connections();
    return fused;
}

std::vector<KeyFrame*> neighbourhood(KeyFrame& keyframe, size_t n) {
    std::vector<KeyFrame*> out{&keyframe};
    for (KeyFrame* kf : keyframe.best_covisible(n))
        if (!kf->is_bad()) out.push_back(kf);
    return out;
}

std::vector<std::shared_ptr<MapPoint>> neighbourhood_points(const std::vector<KeyFrame*>& keyframes) {
    std::set<MapPoint*> seen;
    std::vector<std::shared_ptr<MapPoint>> out;
    for (KeyFrame* kf : keyframes)
        for (const auto& p : kf->points())
            if (p && !p->is_bad() && seen.insert(p.get()).second) out.push_back(p);
    return out;
}

MapMerger::MapMerger(std::shared_ptr<Map> map, const PinholeCamera& camera, const ScalePyramid& pyramid,
                     const PlaceConfig& config)
    : map_(std::move(map)), camera_(camera), pyramid_(pyramid), config_(config), matcher_(camera, pyramid) {
    config_.validate();
}

std::optional<MergeCandidate> MapMerger::detect(const std::shared_ptr<KeyFrame>& keyframe) const {
    std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
    if (keyframe->is_bad() || keyframe->bow().empty()) return std::nullopt;
    // No relative score bar (ORB-SLAM's loop detector's): a new map's keyframes are far more
    // alike one another than any old place is to them; geometry decides instead.
    const double min_score = 0.0;
    const uint32_t own = keyframe->map_id();
    const auto other_map = [own](const KeyFrame& kf) { return kf.map_id() != own; };
    const auto candidates = map_->places().query(keyframe->bow(), other_map, min_score, config_.merge_candidates);
    if (log_enabled(LogLevel::Debug))
        log(LogLevel::Debug, "merge search: keyframe " + std::to_string(keyframe->id()) + " (map " + std::to_string(own) +
                                 "), bar " + std::to_string(min_score) + ", " + std::to_string(candidates.size()) +
                                 " candidates" +
                                 (candidates.empty() ? "" : ", best " + std::to_string(candidates.front().score)));
    for (const auto& c : candidates) {
        bool refused = false;
        if (auto verified = verify_place(matcher_, camera_, pyramid_, keyframe, c.keyframe, c.score,
                                         config_.merge_min_inliers, &refused))
            return verified;
        if (refused) ++refused_by_depth_;
    }
    return std::nullopt;
}

std::optional<MergeCandidate> verify_place(const Matcher& matcher, const PinholeCamera& camera,
                                           const ScalePyramid& pyramid, const std::shared_ptr<KeyFrame>& query,
                                           const std::shared_ptr<KeyFrame>& match, double score, int min_inliers,
                                           bool* refused_by_depth) {
    Frame frame(query->frame_id(), query->timestamp(), query->shared_features());
    frame.bow = query->bow();
    frame.feature_vector = query->feature_vector();
    std::vector<std::pair<int, int>> pairs;
    int matches = matcher.search_by_bow(*match, frame, 0.75f, kMatchThresholdHigh - 20, &pairs);
    if (matches < 20) {
        // BoW-guided matching misses matches under strong viewpoint change; compare all
        // pairs (about a millisecond on this thread), RANSAC and the inlier bar still decide.
        frame.clear_matches();
        pairs.clear();
        matches = matcher.search_by_descriptors(*match, frame, 0.9f, kMatchThresholdHigh - 20, &pairs);
    }
    if (matches < 20) {
        if (log_enabled(LogLevel::Debug))
            log(LogLevel::Debug, "merge check: keyframe " + std::to_string(query->id()) + " against keyframe " +
                                     std::to_string(match->id()) + ": " + std::to_string(matches) + " matches");
        return std::nullopt;
    }
    // The query's depth gives its side in 3D: an SE3 from 3D-3D pairs, no scale to find.
    const FrameFeatures& f = query->features();
    std::vector<Vec3> in_match, in_query;
    std::vector<double> tolerance;
    std::vector<int> index;
    for (const auto& [match_index, query_index] : pairs) {
        const float z = f.depth[query_index];
        if (z <= 0) continue;
        const cv::Point2f& pt = f.keypoints[query_index].pt;
        in_match.push_back(match->point(match_index)->position());
        in_query.push_back(camera.unproject(pt.x, pt.y, z));
        tolerance.push_back(0.03 + 0.02 * z);
        index.push_back(query_index);
    }
    RigidRansacOptions ransac_options;
    ransac_options.min_iterations = 300;
    ransac_options.min_inliers = 15;
    ransac_options.seed = 7 + static_cast<uint32_t>(query->id());
    const RigidRansacResult ransac = ransac_rigid(in_match, in_query, tolerance, ransac_options);
    if (!ransac.success) return std::nullopt;
    std::vector<std::shared_ptr<MapPoint>> consistent(frame.size());
    for (int k : ransac.inliers) consistent[index[k]] = frame.points[index[k]];
    frame.points = std::move(consistent);
    frame.T_c_w = ransac.T_dst_src;  // query camera from the match's map
    // Verified against the match's whole neighbourhood, not one keyframe.
    const std::vector<std::shared_ptr<MapPoint>> local = neighbourhood_points(neighbourhood(*match, 20));
    optimize_pose(frame, camera, pyramid);
    for (size_t i = 0; i < frame.size(); ++i)
        if (frame.outlier[i]) frame.points[i] = nullptr;
    frame.outlier.assign(frame.size(), false);
    matcher.search_points_by_projection(frame, local, 5.0);
    const int inliers = optimize_pose(frame, camera, pyramid);
    if (log_enabled(LogLevel::Debug))
        log(LogLevel::Debug, "merge check: keyframe " + std::to_string(query->id()) + " (map " +
                                 std::to_string(query->map_id()) + ") against keyframe " + std::to_string(match->id()) +
                                 " (map " + std::to_string(match->map_id()) + "): " + std::to_string(pairs.size()) +
                                 " BoW matches, " + std::to_string(ransac.inliers.size()) + " RANSAC, " +
                                 std::to_string(inliers) + " inliers");
    if (inliers < min_inliers) return std::nullopt;
    // Repeated texture can pass all of the above at a wrong place; the query's depth must not
    // see through the match's points.
    std::vector<Vec3> positions;
    positions.reserve(local.size());
    for (const auto& point : local) positions.push_back(point->position());
    // The depth of `keyframes` (in map `here`) against `points_there` (in the other map).
    const auto agreement_of = [](const std::vector<KeyFrame*>& keyframes, const SE3& T_here_there,
                                 const std::vector<Vec3>& points_there) {
        DepthAgreement sum;
        for (KeyFrame* kf : keyframes)
            sum += depth_agreement(kf->coarse_depth(), kf->T_c_w() * T_here_there, points_there, kAgreementMinDepth,
                                   kMaxAgreementDepth);
        return sum;
    };
    const SE3 T_query_match = query->T_c_w().inverse() * frame.T_c_w;  // query's map from the match's
    // Its neighbours' too: they see more of the place than one view.
    const std::vector<KeyFrame*> query_side = neighbourhood(*query, 10);
    const DepthAgreement agreement = agreement_of(query_side, T_query_match, positions);
    // And the other way: the query side's points in the match side's depth. A look-alike
    // surface (a poster of a wall, a wall's pattern on a cabinet) lines up with the copy, and
    // what stands behind the copy in one place is only occluded, not seen through, from the
    // other; what stands in front of it is seen through from the other side.
    std::vector<Vec3> query_positions;
    for (const auto& point : neighbourhood_points(query_side)) query_positions.push_back(point->position());
    const DepthAgreement reverse = agreement_of(neighbourhood(*match, 10), T_query_match.inverse(), query_positions);
    const bool refuted = agreement.refutes() || reverse.refutes();
    if (refuted || log_enabled(LogLevel::Debug))
        log(refuted ? LogLevel::Info : LogLevel::Debug,
            "place check: keyframe " + std::to_string(query->id()) + " against keyframe " + std::to_string(match->id()) +
                ": depth confirms " + std::to_string(agreement.confirmed) + " points and sees through " +
                std::to_string(agreement.seen_through) + "; from the match's side confirms " +
                std::to_string(reverse.confirmed) + " and sees through " + std::to_string(reverse.seen_through) +
                (refuted ? " (a wrong place that looks the same: refused)" : ""));
    if (refuted) {
        if (refused_by_depth) *refused_by_depth = true;
        return std::nullopt;
    }
    MergeCandidate out;
    out.query = query;
    out.match = match;
    out.query_map = query->map_id();
    out.match_map = match->map_id();
    // T_q_match = frame.T_c_w, T_q_query = query pose: T_match_query = T_q_match^-1 T_q_query.
    out.T_match_query = frame.T_c_w.inverse() * query->T_c_w();
    out.inliers = inliers;
    out.score = score;
    return out;
}

MergeResult MapMerger::merge(const MergeCandidate& c, const std::function<void(const MergeResult&)>& on_moved) {
    std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
    MergeResult result;
    // The older map keeps its coordinates: the run's world frame stays the first camera's.
    const bool query_moves = c.query_map > c.match_map;
    result.anchor = query_moves ? c.match_map : c.query_map;
    result.moved = query_moves ? c.query_map : c.match_map;
    result.T_anchor_moved = query_moves ? c.T_match_query : c.T_match_query.inverse();
    result.query_keyframe = c.query->id();
    result.match_keyframe = c.match->id();
    result.inliers = c.inliers;
    map_->transform_map(result.moved, result.anchor, result.T_anchor_moved);
    if (on_moved) on_moved(result);
    result.points_fused = weld(*map_, matcher_, *c.query, *c.match);
    log(LogLevel::Info, "maps merged: map " + std::to_string(result.moved) + " into map " +
                            std::to_string(result.anchor) + " (keyframe " + std::to_string(c.query->id()) +
                            " recognised keyframe " + std::to_string(c.match->id()) + ", " +
                            std::to_string(c.inliers) + " inliers, " + std::to_string(result.points_fused) +
                            " points fused)");
    return result;
}

}  // namespace semnav
