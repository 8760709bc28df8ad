#include "semnav/loop/loop_closer.hpp"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <optional>
#include <set>
#include <shared_mutex>
#include <unordered_map>

#include "semnav/core/log.hpp"
#include "semnav/optimization/pose_graph.hpp"

namespace semnav {
namespace {

// Corrections smaller than this are drift the local BA handles; not worth a loop.
constexpr double kMinCorrectionM = 0.01, kMinCorrectionDeg = 0.5;
constexpr int kStrongCovisibility = 100;
constexpr uint64_t kMinKeyframeGap = 10;  // a loop spans at least this many keyframes
constexpr double kMaxCorrectionDeg = 20.0;
// Drift grows with the way travelled (RGB-D SLAM drifts ~1 % of it; tracking by depth in the
// dark more): a correction beyond this, for the way between the two keyframes, is a
// look-alike place (a repeated picture on a parallel surface), not drift.
constexpr double kMaxDriftM = 0.3, kMaxDriftPerMetre = 0.2;

/// Where a verified loop puts the query keyframe, and how far that moves it.
struct Correction {
    SE3 query_T_c_w;  ///< corrected pose: the drifted one re-expressed through T_match_query
    double moved_m, turned_deg;
};

Correction correction_of(const KeyFrame& query, const SE3& T_match_query) {
    const SE3 corrected = query.T_c_w() * T_match_query.inverse();
    return {corrected, (corrected.inverse().translation() - query.camera_center()).norm(),
            so3_log(T_match_query.linear()).norm() * 180 / M_PI};
}

/// The way the camera went between keyframes `a` and `b` of map `map_id`: the steps between
/// the map's keyframes made in between, in order.
double way_between(const Map& map, uint32_t map_id, uint64_t a, uint64_t b) {
    const uint64_t first = std::min(a, b), last = std::max(a, b);
    double way = 0;
    std::optional<Vec3> previous;
    for (const auto& kf : map.keyframes_of(map_id)) {  // by id
        if (kf->id() < first || kf->id() > last || kf->is_bad()) continue;
        const Vec3 centre = kf->camera_center();
        if (previous) way += (centre - *previous).norm();
        previous = centre;
    }
    return way;
}

}  // namespace

LoopCloser::LoopCloser(std::shared_ptr<Map> map, const PinholeCamera& camera, const ScalePyramid& pyramid,
                       const PlaceConfig& config)
    : map_(std::move(map)), camera_(camera), pyramid_(pyramid), config_(config), matcher_(camera, pyramid) {
    config_.validate();
}

std::optional<MergeCandidate> LoopCloser::detect(const std::shared_ptr<KeyFrame>& keyframe) {
    std::optional<MergeCandidate> previous = std::move(pending_);
    pending_.reset();
    std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
    if (keyframe->is_bad() || keyframe->bow().empty()) return std::nullopt;
    const uint32_t own = keyframe->map_id();
    std::set<const KeyFrame*> near;
    for (KeyFrame* kf : neighbourhood(*keyframe, 1000)) near.insert(kf);
    const uint64_t newest_allowed = keyframe->id() > kMinKeyframeGap ? keyframe->id() - kMinKeyframeGap : 0;
    const auto older_and_apart = [&](const KeyFrame& kf) {
        return kf.map_id() == own && kf.id() < newest_allowed && !near.count(&kf);
    };
    for (const auto& c : map_->places().query(keyframe->bow(), older_and_apart, 0.0, config_.merge_candidates)) {
        bool refused = false;
        std::optional<MergeCandidate> verified = verify_place(matcher_, camera_, pyramid_, keyframe, c.keyframe,
                                                              c.score, config_.merge_min_inliers, &refused);
        if (refused) ++refused_by_depth_;
        if (!verified) continue;
        const Correction correction = correction_of(*keyframe, verified->T_match_query);
        if (log_enabled(LogLevel::Debug))
            log(LogLevel::Debug,
                "loop candidate: keyframe " + std::to_string(keyframe->id()) + " against keyframe " +
                    std::to_string(c.keyframe->id()) + ": correction " + std::to_string(correction.moved_m) + " m, " +
                    std::to_string(correction.turned_deg) + " deg; the previous keyframe's " +
                    (!previous ? std::string("none")
                               : same_transform(previous->T_match_query, verified->T_match_query) ? "agrees"
                                                                                                   : "differs"));
        if (correction.moved_m < kMinCorrectionM && correction.turned_deg < kMinCorrectionDeg)
            return std::nullopt;  // no drift to close
        if (correction.turned_deg > kMaxCorrectionDeg) continue;  // not drift: a look-alike place
        if (const double way = way_between(*map_, own, c.keyframe->id(), keyframe->id());
            correction.moved_m > kMaxDriftM + kMaxDriftPerMetre * way) {
            ++refused_beyond_drift_;
            log(LogLevel::Debug, "loop candidate refused: a " + std::to_string(correction.moved_m) +
                                     " m correction after " + std::to_string(way) +
                                     " m of way is not drift");
            continue;
        }
        if (previous && same_transform(previous->T_match_query, verified->T_match_query)) return verified;
        pending_ = verified;  // wait for the next keyframe to agree
        return std::nullopt;
    }
    return std::nullopt;
}

LoopCorrection LoopCloser::close(const MergeCandidate& loop,
                                 const std::function<void(const LoopCorrection&)>& on_moved) {
    LoopCorrection result;
    result.map_id = loop.query->map_id();
    result.query_keyframe = loop.query->id();
    result.match_keyframe = loop.match->id();
    result.inliers = loop.inliers;

    std::vector<std::shared_ptr<KeyFrame>> nodes;
    std::vector<SE3> poses;
    std::vector<bool> fixed;
    std::vector<PoseGraphEdge> edges;
    // The graph is copied under the shared lock and solved with none held: tracking goes on
    // meanwhile, and what it adds is carried along when the poses are written.
    std::shared_lock<std::shared_mutex> shared(map_->update_mutex());
    for (const auto& kf : map_->keyframes_of(result.map_id))
        if (!kf->is_bad()) nodes.push_back(kf);
    std::unordered_map<const KeyFrame*, size_t> index;
    for (const auto& kf : nodes) {
        index[kf.get()] = poses.size();
        poses.push_back(kf->T_c_w());
        fixed.push_back(kf->is_origin() || kf == loop.match);
    }
    const auto relative = [](const KeyFrame& a, const KeyFrame& b) { return a.T_c_w() * b.T_c_w().inverse(); };
    for (const auto& kf : nodes) {
        const size_t i = index[kf.get()];
        if (KeyFrame* parent = kf->parent(); parent && index.count(parent))
            edges.push_back({i, index[parent], relative(*kf, *parent)});
        for (const auto& [other, weight] : kf->connections())
            if (weight >= kStrongCovisibility && other->id() < kf->id() && index.count(other) &&
                other != kf->parent())
                edges.push_back({i, index[other], relative(*kf, *other)});
    }
    for (const LoopEdge& e : loops_) {
        auto a = e.a.lock(), b = e.b.lock();
        if (a && b && index.count(a.get()) && index.count(b.get()))
            edges.push_back({index[a.get()], index[b.get()], e.T_a_b});
    }
    // The loop: where the match says the query is. T_match_query maps the query's (drifted)
    // coordinates to the match's, so the query's corrected pose is T_q_w * T_match_query^-1.
    const Correction correction = correction_of(*loop.query, loop.T_match_query);
    const SE3 T_q_m = correction.query_T_c_w * loop.match->T_c_w().inverse();
    result.correction_m = correction.moved_m;
    result.correction_deg = correction.turned_deg;
    edges.push_back({index[loop.query.get()], index[loop.match.get()], T_q_m, 10.0});
    loops_.push_back({loop.query, loop.match, T_q_m});

    shared.unlock();

    const std::vector<SE3> corrected = optimize_pose_graph(poses, edges, fixed);
    std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
    for (size_t k = 0; k < nodes.size(); ++k) {
        nodes[k]->set_pose(corrected[k]);
        result.moves.record(*nodes[k], poses[k]);
        if (!poses[k].isApprox(corrected[k], 1e-9)) ++result.keyframes_moved;
    }
    // Keyframes tracking made while the graph was solved follow their parents; every point
    // moves with its oldest observer (its pose before and after).
    result.keyframes_carried = carry_unlisted_keyframes(*map_, result.map_id, result.moves, pyramid_);
    if (on_moved) on_moved(result);
    result.points_fused = weld(*map_, matcher_, *loop.query, *loop.match);
    log(LogLevel::Info, "loop closed in map " + std::to_string(result.map_id) + ": keyframe " +
                            std::to_string(result.query_keyframe) + " recognised keyframe " +
                            std::to_string(result.match_keyframe) + " (" + std::to_string(loop.inliers) +
                            " inliers), correction " + std::to_string(result.correction_m * 100) + " cm / " +
                            std::to_string(result.correction_deg) + " deg, " + std::to_string(result.keyframes_moved) +
                            " keyframes moved" +
                            (result.keyframes_carried > 0
                                 ? ", " + std::to_string(result.keyframes_carried) + " made meanwhile carried along"
                                 : std::string()));
    return result;
}

}  // namespace semnav
