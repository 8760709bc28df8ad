#include "semnav/tracking/tracker.hpp"

#include <algorithm>

#include "semnav/camera/depth_agreement.hpp"
#include "semnav/core/log.hpp"
#include "semnav/geometry/rigid_alignment.hpp"
#include "semnav/optimization/depth_alignment.hpp"
#include "semnav/optimization/pose_optimizer.hpp"

namespace semnav {
namespace {

/// 3D-3D pairs that must agree on one motion for a pose from a keyframe's matches.
constexpr int kMinRigidConsensus = 10;

/// The farthest a wearer's camera gets in `seconds` (walking at most ~2 m/s), plus a quarter
/// metre for a prediction's error: beyond it a pose is a wrong place, not a move.
double wearer_reach(double seconds) { return 0.25 + 2.0 * std::max(0.0, seconds); }

/// Adds one more cause to a frame's "why not tracked" text.
void append_reason(std::string& reason, const std::string& cause) {
    reason += (reason.empty() ? "" : "; ") + cause;
}

/// Up to `most` of the sets, each adding the most elements not yet covered (greedy set cover);
/// `covered` receives how many elements they cover together.
std::vector<size_t> greedy_cover(const std::vector<std::vector<bool>>& sets, size_t most, size_t& covered) {
    std::vector<size_t> chosen;
    covered = 0;
    if (sets.empty()) return chosen;
    std::vector<bool> in(sets.front().size(), false);
    while (chosen.size() < most) {
        size_t best = 0, best_gain = 0;
        for (size_t k = 0; k < sets.size(); ++k) {
            if (std::find(chosen.begin(), chosen.end(), k) != chosen.end()) continue;
            size_t gain = 0;
            for (size_t i = 0; i < in.size(); ++i) gain += sets[k][i] && !in[i];
            if (gain > best_gain) best = k, best_gain = gain;
        }
        if (best_gain == 0) break;
        chosen.push_back(best);
        covered += best_gain;
        for (size_t i = 0; i < in.size(); ++i) in[i] = in[i] || sets[best][i];
    }
    return chosen;
}

}  // namespace

const char* to_string(TrackingState state) {
    switch (state) {
        case TrackingState::NotInitialized: return "not_initialized";
        case TrackingState::Ok: return "ok";
        default: return "lost";
    }
}

Tracker::Tracker(std::shared_ptr<Map> map, const PinholeCamera& camera, const ScalePyramid& pyramid,
                 const TrackingConfig& config, std::shared_ptr<const Vocabulary> vocabulary)
    : map_(std::move(map)), camera_(camera), pyramid_(pyramid), config_(config), matcher_(camera, pyramid),
      vocabulary_(std::move(vocabulary)) {
    config_.validate();
    if (vocabulary_ && vocabulary_->empty()) vocabulary_.reset();
}

void Tracker::start_in_loaded_map(uint32_t map_id) {
    state_ = TrackingState::Lost;
    map_id_ = map_id;
    lost_frames_ = 0;
    last_tracked_timestamp_ = -1e300;  // lost "for ever": a new map may start at once if nothing is recognised
    depth_frames_ = 0;
    depth_anchor_.reset();
    velocity_.reset();
    reference_.reset();
}

bool Tracker::may_create_map(double timestamp) const {
    if (localization_only_) return false;
    if (state_ == TrackingState::NotInitialized) return true;
    return state_ == TrackingState::Lost && lost_frames_ + 1 >= config_.new_map_after_frames &&
           timestamp - last_tracked_timestamp_ >= config_.new_map_after_s;
}

void Tracker::reanchor(uint32_t moved, uint32_t anchor, const SE3& T_anchor_moved) {
    if (map_id_ == moved || map_id_ == anchor) frames_in_young_map_ = 0;  // joined again
    if (map_id_ != moved) return;
    last_.T_c_w = last_.T_c_w * T_anchor_moved.inverse();
    if (depth_anchor_ && !depth_anchor_->on_keyframes())
        depth_anchor_->T_c_w = depth_anchor_->T_c_w * T_anchor_moved.inverse();
    map_id_ = anchor;
}

void Tracker::follow_correction(const KeyframeMoves& moves) {
    if (!reference_) return;
    // The reference's own move where it was moved (culled since or not), else its first moved
    // ancestor's, which a reference culled before the move follows.
    const std::optional<SE3> T_wold_wnew = moves.world_change_through(*reference_);
    if (!T_wold_wnew) {
        if (reference_->is_bad())
            log(LogLevel::Warning, "a map correction did not reach the last frame: its reference keyframe " +
                                       std::to_string(reference_->id()) + " was culled with no moved ancestor");
        return;
    }
    // What was posed in the old world keeps its pose relative to the reference.
    last_.T_c_w = last_.T_c_w * *T_wold_wnew;
    if (depth_anchor_ && !depth_anchor_->on_keyframes()) depth_anchor_->T_c_w = depth_anchor_->T_c_w * *T_wold_wnew;
}

TrackResult Tracker::track(Frame frame, StageTimings& timings, const MapperStatus& mapper, bool may_create_map) {
    TrackResult result;
    last_.refresh_points();  // mapping may have fused or culled points since
    if (state_ == TrackingState::NotInitialized) {
        ScopedTimer timer(timings, "initialize");
        if (may_create_map && initialize(frame, false)) {
            state_ = TrackingState::Ok;
            result.initialized = true;
            result.inliers = frame.num_matches();
            last_tracked_timestamp_ = frame.timestamp;
        } else {
            result.reason = initialization_failure(frame);
        }
        result.state = state_;
        result.map_id = map_id_;
        result.T_w_c = frame.T_c_w.inverse();
        last_ = std::move(frame);
        return result;
    }

    bool ok = false;
    std::string reason;
    const bool recently_relocalized =
        last_relocalization_frame_ > 0 && frame.id < last_relocalization_frame_ + config_.max_frames_between_keyframes;
    // While posed by depth alone, depth stays first: the last frame has no matched points, and
    // matching a far-off reference keyframe can latch onto repeated texture; features take
    // over only where they agree with the depth pose (rejoin_local_map).
    const bool in_depth_mode = state_ == TrackingState::Ok && depth_frames_ > 0;
    const uint32_t map_at_start = map_id_;
    // What tentative searches change (the failed feature path rebuilds the local map from a
    // frame with few matches; a failed relocalisation may move to another map), to put back.
    std::optional<LocalState> at_start;
    if (state_ == TrackingState::Ok) at_start = save_local_state();
    const auto try_depth = [&] {
        if (!(config_.depth_tracking_max_s > 0)) return false;
        ScopedTimer timer(timings, "track_depth");
        if (!track_by_depth(frame, reason)) return false;
        result.by_depth = !rejoin_local_map(frame);
        result.depth_on_keyframe = result.by_depth && depth_tied_;
        if (result.by_depth && relocalize_from_depth(frame)) {
            result.by_depth = result.depth_on_keyframe = false;
            result.relocalized = true;
        }
        return true;
    };
    if (state_ == TrackingState::Ok && !in_depth_mode) {
        bool by_reference = false;
        {
            ScopedTimer timer(timings, "track_motion");
            ok = velocity_ && track_with_motion_model(frame);
            by_reference = !ok;
            if (!ok) ok = track_reference_keyframe(frame, reference_.get(), false);
        }
        if (ok) {
            ScopedTimer timer(timings, "track_local_map");
            ok = track_local_map(frame, recently_relocalized ? config_.min_inliers_after_relocal : config_.min_inliers);
        }
        if (!ok) reason = "too few inliers against the local map";
        // Matching the reference keyframe by descriptors alone can latch onto repeated texture
        // (the motion model's projection search cannot stray far): checked like a relocalisation.
        else if (by_reference && !depth_confirms(frame, *reference_, "reference keyframe")) {
            ok = false;
            reason = "the reference keyframe's matches put the camera where the depth disagrees";
        }
    }
    if (in_depth_mode) ok = try_depth();
    if (!ok) {
        // Features before depth: relocalisation gives a pose in the map; depth alone drifts.
        ScopedTimer timer(timings, "relocalize");
        ok = relocalize(frame, reason);
        // Out of depth mode the camera's whereabouts are known to centimetres, so a place
        // recognised far from them is repeated texture, not a move.
        if (ok && in_depth_mode && !plausible_after(frame, map_at_start)) {
            ok = false;
            append_reason(reason, "a place recognised too far from where the camera was a moment ago (refused)");
        }
        if (ok && state_ == TrackingState::Lost)
            log(LogLevel::Info, "frame " + std::to_string(frame.id) + ": relocalised against " + relocalized_against_);
        result.relocalized = ok;
        if (!ok && at_start) restore_local_state(*at_start);
    }
    if (!ok && state_ == TrackingState::Ok && !in_depth_mode) ok = try_depth();

    if (ok) {
        // A velocity over a gap of lost frames would mislead the next prediction.
        if (state_ == TrackingState::Ok && reference_->resolved_map_id() == map_at_start)
            velocity_ = frame.T_c_w * last_.T_c_w.inverse();
        else velocity_.reset();
        // Nor does a jump no wearer makes (the view jumped: the stream skipped, or the camera
        // was moved by hand): it would predict a second one.
        if (velocity_ && velocity_->inverse().translation().norm() > wearer_reach(frame.timestamp - last_.timestamp))
            velocity_.reset();
        state_ = TrackingState::Ok;
        if (result.by_depth) {
            if (depth_frames_++ == 0)
                log(LogLevel::Info, "frame " + std::to_string(frame.id) + ": features lost, tracking by depth");
        } else {
            if (depth_frames_ > 0)
                log(LogLevel::Info, "frame " + std::to_string(frame.id) + ": features found again after " +
                                        std::to_string(depth_frames_) + " frames tracked by depth");
            depth_frames_ = 0;
            depth_anchor_.reset();
        }
        // Colour back in a place the map does not cover: a keyframe at the depth pose starts
        // mapping it, joined to the map through that pose (see insert_keyframe).
        const bool extend_by_depth = result.by_depth && depth_frames_ >= 3 && rejoin_in_view_ < 100 &&
                                     mapper.queued < 3 && with_depth(frame) >= config_.min_init_features;
        result.new_keyframe = !localization_only_ && (result.by_depth ? extend_by_depth : need_keyframe(frame, mapper));
        frame.reference_keyframe = reference_;
        map_id_ = reference_->resolved_map_id();
        // Tracking on in a map started after being lost: every 10th frame, look for the
        // older maps too (a merge found here needs no keyframe to be made at the right place).
        if (frames_in_young_map_ > 0 && map_id_ != young_map_) frames_in_young_map_ = 0;  // back in an old map
        if (frames_in_young_map_ > 0 && vocabulary_ && ++frames_in_young_map_ % 10 == 0)
            recognise_other_maps(frame);
    } else {
        if (state_ == TrackingState::Ok) {
            log(LogLevel::Warning, "frame " + std::to_string(frame.id) + ": tracking lost (" + reason + ")");
            result.lost_now = true;
            lost_frames_ = 0;
        }
        state_ = TrackingState::Lost;
        velocity_.reset();
        depth_frames_ = 0;
        depth_anchor_.reset();
        ++lost_frames_;
        if (may_create_map) {
            // Lost for long: a new map from this frame (depth makes one frame enough); the
            // old maps stay, and place recognition merges them when it sees one again.
            ScopedTimer init_timer(timings, "new_map");
            frame.clear_matches();
            const uint32_t previous = map_id_;
            const int lost = lost_frames_;
            if (initialize(frame, true)) {
                ok = true;
                frames_in_young_map_ = 1;
                young_map_ = map_id_;
                state_ = TrackingState::Ok;
                result.initialized = result.new_map = true;
                log(LogLevel::Info, "frame " + std::to_string(frame.id) + ": new map " + std::to_string(map_id_) +
                                        " after " + std::to_string(lost) + " lost frames (map " +
                                        std::to_string(previous) + " kept)");
            } else {
                reason += "; a new map needs more features with depth";
            }
        }
        if (!ok) result.reason = reason;
    }
    if (ok) {
        lost_frames_ = 0;
        last_tracked_timestamp_ = frame.timestamp;
    }
    discard_outliers(frame);
    result.state = state_;
    result.map_id = map_id_;
    result.T_w_c = frame.T_c_w.inverse();
    result.inliers = ok && !result.by_depth ? (result.new_map ? frame.num_matches() : inliers_) : 0;
    if (ok) last_ = std::move(frame);
    return result;
}

bool Tracker::agrees_with(const SE3& T_c_w, const SE3& depth_T_c_w) {
    const SE3 change = T_c_w * depth_T_c_w.inverse();
    return change.inverse().translation().norm() <= 0.2 && so3_log(change.linear()).norm() <= 5.0 * M_PI / 180.0;
}

SE3 Tracker::predicted_T_c_w() const { return velocity_ ? *velocity_ * last_.T_c_w : last_.T_c_w; }

bool Tracker::plausible_after(const Frame& frame, uint32_t map_before) const {
    // Repeated texture can pass relocalisation's checks at a wrong place far away, while the
    // wearer walks at most ~2 m/s: a pose farther than that from the last tracked frame (plus
    // a quarter metre for the prediction) is refused, and so is another map (the depth poses
    // say the camera is in this one; merging is the mapping thread's, with its own checks).
    if (!reference_ || reference_->resolved_map_id() != map_before) return false;
    const double moved = (frame.T_c_w.inverse().translation() - predicted_T_c_w().inverse().translation()).norm();
    return moved <= wearer_reach(frame.timestamp - last_tracked_timestamp_);
}

std::shared_ptr<const DepthSurface> Tracker::surface_of(Frame& frame) const {
    // Every 4th pixel: 160x120 cells at VGA, ~0.5 ms to build, so only frames that need it.
    constexpr int kStride = 4;
    if (!frame.surface && !frame.depth.empty())
        frame.surface =
            std::make_shared<const DepthSurface>(DepthSurface::build(frame.depth, camera_, kStride, min_depth_, max_depth_));
    return frame.surface;
}

bool Tracker::track_by_depth(Frame& frame, std::string& reason) {
    if (frame.depth.empty()) return false;
    if (surface_of(frame)->valid == 0) {
        append_reason(reason, "no depth to track by");
        return false;
    }
    if (depth_frames_ == 0) {
        if (last_.depth.empty() || surface_of(last_)->valid == 0) return false;
        depth_anchor_ = DepthAnchor::frame(last_.surface, last_.T_c_w);
        depth_since_ = last_.timestamp;
    }
    if (frame.timestamp - depth_since_ > config_.depth_tracking_max_s) {
        append_reason(reason, depth_frames_ == 0 ? "the last tracked frame is too long ago to track by depth"
                                                 : "tracked by depth away from the map's keyframes for as long as "
                                                   "allowed (tracking.depth_tracking_max_s)");
        return false;
    }
    SE3 T_anchor_w = depth_anchor_->pose();
    DepthAlignment fit =
        align_depth(*frame.surface, depth_anchor_->targets(), T_anchor_w * predicted_T_c_w().inverse());
    // The view moved past the anchor faster than its fit weakened: the last frame, posed by
    // depth a moment ago, overlaps the most.
    if (!trusted(fit) && depth_frames_ > 0 && last_.surface && depth_anchor_->surfaces.front() != last_.surface) {
        DepthAlignment to_last = align_depth(*frame.surface, *last_.surface, last_.T_c_w * predicted_T_c_w().inverse());
        if (trusted(to_last)) {
            depth_anchor_ = DepthAnchor::frame(last_.surface, last_.T_c_w);
            T_anchor_w = last_.T_c_w;
            fit = to_last;
        }
    }
    if (log_enabled(LogLevel::Debug))
        log(LogLevel::Debug, "frame " + std::to_string(frame.id) + ": depth fit " + std::to_string(fit.inliers) + "/" +
                                 std::to_string(fit.candidates) + " overlap " + std::to_string(fit.overlap()) +
                                 " rmse " + std::to_string(fit.rmse) + " weakest " + std::to_string(fit.weakest) +
                                 (fit.converged ? "" : " (not converged)"));
    if (!trusted(fit)) {
        const char* why = fit.inliers == 0 ? "depth does not overlap the last tracked frame's"
                          : fit.weakest < config_.depth_min_constraint
                              ? "depth alone leaves the motion free (a plane or a corridor)"
                              : "depth does not align with the last tracked frame's";
        append_reason(reason, why);
        return false;
    }
    frame.T_c_w = fit.T_target_source.inverse() * T_anchor_w;
    frame.clear_matches();
    // One anchor as long as it overlaps well keeps the drift of a standing or turning wearer
    // from growing frame by frame; once its fit weakens (the view moved on), well before it
    // would fail the trust bar, the next frames align to a keyframe near by (whose pose colour
    // tracking made: no drift) or, where none fits, to this frame. A keyframe anchor is kept
    // longer, down to 75 % overlap: switching away from it can only add drift.
    const bool on_keyframe = depth_anchor_->on_keyframes();
    const size_t anchor_keyframes = depth_anchor_->keyframes.size();
    const bool weakening = on_keyframe
                               ? fit.overlap() < 0.75 || fit.inlier_fraction() < tie_inliers(anchor_keyframes) - 0.05
                               : fit.overlap() < 0.9 || fit.inlier_fraction() < 0.75;
    // Only a fit as strong as a new anchor needs holds the frame to its keyframe (and restarts
    // the time limit); a weaker one still poses it, as a frame anchor's fit does.
    bool tied = on_keyframe && ties_to_keyframe(fit, anchor_keyframes);
    if (weakening) {
        if (anchor_to_keyframe(frame)) tied = true;
        else depth_anchor_ = DepthAnchor::frame(frame.surface, frame.T_c_w);
    }
    // A pose aligned to a keyframe's depth hangs from colour tracking's pose of that keyframe,
    // not from a chain of depth fits: it does not drift, so the time limit starts again.
    if (tied) depth_since_ = frame.timestamp;
    depth_tied_ = tied;
    return true;
}

bool Tracker::ties_to_keyframe(const DepthAlignment& fit, size_t keyframes) const {
    return trusted(fit) && fit.overlap() >= kTieOverlap && fit.inlier_fraction() >= tie_inliers(keyframes);
}

bool Tracker::trusted(const DepthAlignment& fit) const {
    return fit.converged && fit.inlier_fraction() >= config_.depth_min_overlap && fit.rmse <= config_.depth_max_rmse &&
           fit.weakest >= config_.depth_min_constraint;
}

std::shared_ptr<const DepthSurface> Tracker::unpacked_surface(const KeyFrame& keyframe) {
    constexpr size_t kKept = 12;  // 460 kB each at VGA
    auto it = std::find_if(unpacked_.begin(), unpacked_.end(), [&](const auto& e) { return e.first == keyframe.id(); });
    if (it == unpacked_.end()) {
        if (unpacked_.size() >= kKept) unpacked_.pop_back();
        unpacked_.emplace_back(keyframe.id(),
                               std::make_shared<const DepthSurface>(keyframe.depth_surface().unpack(camera_)));
        it = std::prev(unpacked_.end());
    }
    std::rotate(unpacked_.begin(), it, std::next(it));  // to the front
    return unpacked_.front().second;
}

std::vector<DepthTarget> Tracker::DepthAnchor::targets() const {
    std::vector<DepthTarget> out;
    const SE3 T_w_first = keyframes.empty() ? SE3::Identity() : keyframes.front()->resolved_T_w_c();
    for (size_t k = 0; k < surfaces.size(); ++k) {
        const SE3 T_k_first = k == 0 ? SE3::Identity() : keyframes[k]->resolved_T_w_c().inverse() * T_w_first;
        out.push_back({surfaces[k].get(), T_k_first});
    }
    return out;
}

bool Tracker::anchor_to_keyframe(Frame& frame) {
    // Candidates: the keyframes of this map near the pose in place and view direction (from the
    // map: the local map's raw pointers are not refreshed in the dark, and mapping may cull).
    const SE3 T_w_c = frame.T_c_w.inverse();
    const Vec3 axis = T_w_c.linear().col(2);
    constexpr double kMaxDistance = 1.0, kMaxAngle = 30.0 * M_PI / 180.0;
    std::vector<std::pair<double, std::shared_ptr<KeyFrame>>> near;
    for (auto& kf : map_->keyframes_of(map_id_)) {
        if (kf->is_bad() || kf->depth_surface().empty()) continue;
        const SE3 T_w_k = kf->T_w_c();
        const double distance = (T_w_k.translation() - T_w_c.translation()).norm();
        const double angle = std::acos(std::clamp(T_w_k.linear().col(2).dot(axis), -1.0, 1.0));
        if (distance <= kMaxDistance && angle <= kMaxAngle)
            near.emplace_back(distance + angle, std::move(kf));  // 1 rad ~ 1 m
    }
    std::sort(near.begin(), near.end(), [](const auto& a, const auto& b) {
        return a.first < b.first || (a.first == b.first && a.second->id() < b.second->id());
    });
    const std::vector<std::shared_ptr<KeyFrame>> current =
        depth_anchor_ ? depth_anchor_->keyframes : std::vector<std::shared_ptr<KeyFrame>>{};
    const auto surface = [&](size_t k) { return unpacked_surface(*near[k].second); };
    const auto try_anchor = [&](const std::vector<size_t>& members) {
        DepthAnchor anchor;
        for (size_t k : members) {
            anchor.keyframes.push_back(near[k].second);
            anchor.surfaces.push_back(surface(k));
        }
        if (anchor.keyframes == current) return false;  // the fit that just weakened
        const std::vector<DepthTarget> targets = anchor.targets();
        const SE3 T_first_w = anchor.keyframes.front()->T_c_w();
        // How much of the frame the keyframes see is set by where they are, known to
        // centimetres: one step tells it (1/15 of a whole fit), and most candidates end here.
        DepthAlignmentConfig one_step;
        one_step.iterations = 1;
        if (align_depth(*frame.surface, targets, T_first_w * T_w_c, one_step).overlap() < kTieOverlap) return false;
        const DepthAlignment fit = align_depth(*frame.surface, targets, T_first_w * T_w_c);
        if (!ties_to_keyframe(fit, anchor.keyframes.size())) return false;
        const SE3 T_c_w = fit.T_target_source.inverse() * T_first_w;
        if (!agrees_with(T_c_w, frame.T_c_w)) return false;
        // The correction on the world side: the last frame moves with it, so the velocity
        // (camera to camera) carries the motion, not the correction.
        const SE3 T_w_corrected = frame.T_c_w.inverse() * T_c_w;
        if (log_enabled(LogLevel::Debug)) {
            std::string ids;
            for (const auto& kf : anchor.keyframes) ids += (ids.empty() ? "" : "+") + std::to_string(kf->id());
            const double moved = (T_c_w.inverse().translation() - T_w_c.translation()).norm();
            log(LogLevel::Debug, "frame " + std::to_string(frame.id) + ": depth anchored to keyframe " + ids +
                                     " (overlap " + std::to_string(fit.overlap()) + "), the pose moves " +
                                     std::to_string(100 * moved) + " cm");
        }
        frame.T_c_w = T_c_w;
        last_.T_c_w = last_.T_c_w * T_w_corrected;
        // The frames from here hang from the first keyframe: stored relative to it, and moved
        // with it by loop corrections and merges (follow_correction), as the anchor is.
        reference_ = anchor.keyframes.front();
        depth_anchor_ = std::move(anchor);
        return true;
    };
    // Up to three keyframes alone, nearest first, other than the one whose fit just weakened.
    constexpr size_t kTries = 3;
    for (size_t k = 0, tried = 0; k < near.size() && tried < kTries; ++k) {
        if (current.size() == 1 && near[k].second == current.front()) continue;
        ++tried;
        if (try_anchor({k})) return true;
    }
    // The view lies between keyframes, none of which sees enough of it alone: the union of
    // up to three that together see most of it may (chosen greedily, by the part of the view
    // each adds, among the nearest eight).
    constexpr size_t kCandidates = 8, kUnion = 3;
    if (near.size() < 2) return false;
    std::vector<std::vector<bool>> in_view;
    for (size_t k = 0; k < std::min(kCandidates, near.size()); ++k)
        in_view.push_back(cells_in_view(*frame.surface, *surface(k), near[k].second->T_c_w() * T_w_c));
    size_t covered = 0;
    const std::vector<size_t> members = greedy_cover(in_view, kUnion, covered);
    const size_t cells = in_view.front().size();
    if (members.size() < 2 || covered < kTieOverlap * cells) return false;
    return try_anchor(members);
}

int Tracker::with_depth(const Frame& frame) {
    int count = 0;
    for (float d : frame.features->depth)
        if (d > 0) ++count;
    return count;
}

bool Tracker::relocalize_from_depth(Frame& frame) {
    // On a copy: where it fails (or lands implausibly far), the depth pose stands.
    if (frame.size() < static_cast<size_t>(config_.min_inliers_after_relocal)) return false;
    Frame copy = frame;
    copy.clear_matches();
    const LocalState before = save_local_state();
    const uint32_t map_before = map_id_;
    std::string ignored;
    if (relocalize(copy, ignored) && reference_ && reference_->resolved_map_id() == map_before &&
        agrees_with(copy.T_c_w, frame.T_c_w)) {
        frame = std::move(copy);
        log(LogLevel::Info, "frame " + std::to_string(frame.id) + ": relocalised against " + relocalized_against_);
        return true;
    }
    restore_local_state(before);
    return false;
}

bool Tracker::rejoin_local_map(Frame& frame) {
    rejoin_in_view_ = 0;
    if (local_points_.empty() || frame.size() < static_cast<size_t>(config_.min_inliers_after_relocal)) return false;
    const SE3 depth_pose = frame.T_c_w;
    const LocalState before = save_local_state();
    int in_view = 0;
    for (const auto& point : local_points_) {
        point->in_view = false;
        if (!point->is_bad() && matcher_.is_in_frustum(*point, frame, 0.5)) ++in_view;
    }
    rejoin_in_view_ = in_view;
    bool ok = in_view > 0 && matcher_.search_local_points(frame, before.points, 2 * config_.local_radius) >= 20;
    if (ok) {
        optimize_pose(frame, camera_, pyramid_);
        ok = discard_outliers(frame) >= 10 && track_local_map(frame, config_.min_inliers_after_relocal);
    }
    // The depth pose is trusted (its drift is centimetres); features that pull the camera far
    // from it matched the wrong places (repeated texture), so they do not take over.
    if (ok) ok = agrees_with(frame.T_c_w, depth_pose);
    if (!ok) {
        frame.T_c_w = depth_pose;
        frame.clear_matches();
        restore_local_state(before);
    }
    return ok;
}

Tracker::LocalState Tracker::save_local_state() const {
    return {reference_, local_keyframes_, local_points_, inliers_, last_relocalization_frame_};
}

void Tracker::restore_local_state(const LocalState& state) {
    reference_ = state.reference;
    local_keyframes_ = state.keyframes;
    local_points_ = state.points;
    inliers_ = state.inliers;
    last_relocalization_frame_ = state.last_relocalization;
}

void Tracker::recognise_other_maps(const Frame& frame) {
    // A copy is relocalised against the other maps; the tracker's own state (reference,
    // local map, counters) is put back afterwards, so tracking in this map is untouched.
    const LocalState before = save_local_state();
    Frame copy = frame;
    copy.clear_matches();
    std::string reason;
    if (relocalize(copy, reason, true) && reference_ && reference_->resolved_map_id() != map_id_ && before.reference)
        recognition_ = MapRecognition{before.reference, reference_, copy.T_c_w.inverse() * frame.T_c_w, inliers_};
    restore_local_state(before);
}

bool Tracker::relocalize(Frame& frame, std::string& reason, bool other_maps_only) {
    // Candidates: keyframes that look like this frame in any map (place recognition over the
    // whole atlas), then the most recent keyframes (a brief blackout, or no vocabulary).
    std::vector<std::pair<std::shared_ptr<KeyFrame>, bool>> candidates;  // (keyframe, by BoW)
    if (vocabulary_ && config_.relocalization_candidates > 0) {
        frame.compute_bow(*vocabulary_);
        const uint32_t own = map_id_;
        const auto accept = [own, other_maps_only](const KeyFrame& kf) { return !other_maps_only || kf.map_id() != own; };
        for (const auto& c : map_->places().query(frame.bow, accept, 0.0, config_.relocalization_candidates))
            candidates.emplace_back(c.keyframe, true);
    }
    const size_t by_place = candidates.size();
    std::vector<std::shared_ptr<KeyFrame>> recent = other_maps_only ? std::vector<std::shared_ptr<KeyFrame>>{}
                                                                    : map_->keyframes();
    std::reverse(recent.begin(), recent.end());
    int added = 0;
    for (const auto& kf : recent) {
        if (added >= config_.relocalization_keyframes) break;
        const auto same = [&kf](const auto& c) { return c.first == kf; };
        if (std::any_of(candidates.begin(), candidates.end(), same)) continue;
        candidates.emplace_back(kf, false);
        ++added;
    }
    const LocalState before = save_local_state();
    for (const auto& [kf, by_bow] : candidates) {
        if (kf->is_bad()) continue;
        // BoW-guided matching is fast but misses matches under strong viewpoint change; the
        // brute-force search (verified by RANSAC) is the fallback for a recognised place.
        const bool posed = track_reference_keyframe(frame, kf.get(), true, by_bow) ||
                           (by_bow && track_reference_keyframe(frame, kf.get(), true, false));
        if (!posed || !track_local_map(frame, config_.min_inliers_after_relocal)) continue;
        if (!depth_confirms(frame, *kf, "relocalisation")) {
            restore_local_state(before);  // not left pointing into a wrong place
            continue;
        }
        last_relocalization_frame_ = frame.id;
        relocalized_against_ = "keyframe " + std::to_string(kf->id()) + " of map " + std::to_string(kf->map_id()) +
                               (by_bow ? " (place recognition)" : " (recent keyframe)");
        return true;
    }
    append_reason(reason, "relocalisation failed against " + std::to_string(by_place) +
                              (by_place == 1 ? " recognised place and " : " recognised places and ") +
                              std::to_string(added) + (added == 1 ? " recent keyframe" : " recent keyframes"));
    return false;
}

bool Tracker::depth_confirms(const Frame& frame, const KeyFrame& keyframe, const char* how) const {
    if (frame.depth.empty()) return true;
    std::vector<Vec3> positions;
    positions.reserve(local_points_.size());
    for (const auto& point : local_points_)
        if (point && !point->is_bad()) positions.push_back(point->position());
    const DepthAgreement agreement = depth_agreement(CoarseDepth::sample(frame.depth, camera_), frame.T_c_w,
                                                     positions, std::max(min_depth_, kAgreementMinDepth), max_depth_);
    const bool refuted = agreement.refutes();
    if (refuted) ++refused_by_depth_;
    if (refuted || log_enabled(LogLevel::Debug))
        log(refuted ? LogLevel::Info : LogLevel::Debug,
            "frame " + std::to_string(frame.id) + ": pose from keyframe " + std::to_string(keyframe.id()) + " of map " +
                std::to_string(keyframe.map_id()) + " (" + how + "): depth confirms " + std::to_string(agreement.confirmed) +
                " map points and sees through " + std::to_string(agreement.seen_through) +
                (refuted ? " (a wrong place that looks the same: refused)" : ""));
    return !refuted;
}

std::string Tracker::initialization_failure(const Frame& frame) const {
    // Fixed phrases (no numbers), so a run can count frames by reason and say why it failed.
    const int with_depth = Tracker::with_depth(frame);
    if (frame.size() == 0) return "no features in the image (blank, dark or textureless)";
    if (frame.size() < static_cast<size_t>(config_.min_init_features)) return "too few features to start the map";
    if (with_depth == 0) return "no valid depth at any feature (check depth_scale and the depth range)";
    return "not enough features with valid depth to start the map";
}

bool Tracker::initialize(Frame& frame, bool new_map) {
    const int with_depth = Tracker::with_depth(frame);
    if (with_depth < config_.min_init_features) return false;
    // The id only once the map is made: each lost frame that tries would otherwise use one
    // up (a new map after 30 dark frames was "map 27").
    const uint32_t map_id = new_map ? map_->new_map_id() : 0;
    frame.T_c_w = SE3::Identity();  // the map's world frame is its first camera's
    auto kf = map_->create_keyframe(frame.id, frame.timestamp, frame.T_c_w, frame.features, map_id);
    kf->set_origin();
    keep_depth(frame, *kf);
    if (vocabulary_) {
        frame.compute_bow(*vocabulary_);
        kf->set_bow(frame.bow, frame.feature_vector);
    }
    map_id_ = map_id;
    velocity_.reset();
    for (size_t i = 0; i < frame.size(); ++i) {
        Vec3 p_w;
        if (!frame.unproject(i, camera_, p_w)) continue;
        auto point = map_->create_point(p_w, kf.get(), i, pyramid_);
        kf->set_point(i, point);
        frame.points[i] = point;
    }
    reference_ = kf;
    last_keyframe_frame_ = frame.id;
    frame.reference_keyframe = kf;
    local_keyframes_ = {kf.get()};
    inliers_ = with_depth;
    if (map_id == 0) log(LogLevel::Info, "map initialised with " + std::to_string(with_depth) + " points");
    return true;
}

void Tracker::keep_depth(Frame& frame, KeyFrame& kf) const {
    kf.set_coarse_depth(CoarseDepth::sample(frame.depth, camera_));
    if (const auto surface = surface_of(frame)) kf.set_depth_surface(PackedDepthSurface::pack(*surface));
}

int Tracker::discard_outliers(Frame& frame) {
    int kept = 0;
    for (size_t i = 0; i < frame.size(); ++i) {
        if (!frame.points[i]) continue;
        if (frame.outlier[i]) {
            frame.points[i] = nullptr;
            frame.outlier[i] = false;
        } else {
            ++kept;
        }
    }
    return kept;
}

bool Tracker::track_with_motion_model(Frame& frame) {
    frame.T_c_w = *velocity_ * last_.T_c_w;
    frame.clear_matches();
    int matches = matcher_.search_by_projection(frame, last_, config_.projection_radius, true);
    if (matches < 20) {  // wider window before giving up
        frame.clear_matches();
        matches = matcher_.search_by_projection(frame, last_, 2 * config_.projection_radius, true);
    }
    if (matches < 20) return false;
    optimize_pose(frame, camera_, pyramid_);
    const int inliers = discard_outliers(frame);
    if (log_enabled(LogLevel::Debug))
        log(LogLevel::Debug, "frame " + std::to_string(frame.id) + ": motion model " + std::to_string(matches) +
                                 " matches, " + std::to_string(inliers) + " inliers");
    return inliers >= 10;
}

bool Tracker::track_reference_keyframe(Frame& frame, KeyFrame* keyframe, bool relocalizing, bool by_bow) {
    if (!keyframe) return false;
    frame.clear_matches();
    std::vector<std::pair<int, int>> pairs;
    const float ratio = static_cast<float>(config_.descriptor_ratio);
    const int matches =
        by_bow ? matcher_.search_by_bow(*keyframe, frame, ratio, config_.descriptor_max_distance, &pairs)
               : matcher_.search_by_descriptors(*keyframe, frame, ratio, config_.descriptor_max_distance, &pairs);
    if (matches < 15) return false;
    // Initial pose from 3D-3D correspondences (the current frame has depth), which copes with
    // large motion where the last pose is a poor starting point.
    std::vector<Vec3> world, camera;
    std::vector<double> tolerance;
    std::vector<int> frame_index;
    for (const auto& [kf_index, index] : pairs) {
        const float z = frame.features->depth[index];
        if (z <= 0) continue;
        frame_index.push_back(index);
        const cv::Point2f& pt = frame.features->keypoints[index].pt;
        world.push_back(keyframe->point(kf_index)->position());
        camera.push_back(camera_.unproject(pt.x, pt.y, z));
        tolerance.push_back(0.03 + 0.02 * z);  // Kinect depth noise grows with distance
    }
    RigidRansacOptions ransac_options;
    ransac_options.min_inliers = kMinRigidConsensus;
    ransac_options.seed = config_.seed + static_cast<uint32_t>(frame.id);
    const RigidRansacResult ransac = ransac_rigid(world, camera, tolerance, ransac_options);
    if (log_enabled(LogLevel::Debug))
        log(LogLevel::Debug, "frame " + std::to_string(frame.id) + ": keyframe " + std::to_string(keyframe->id()) + " " +
                                 std::to_string(matches) + " descriptor matches, " + std::to_string(world.size()) +
                                 " with depth, RANSAC " + (ransac.success ? std::to_string(ransac.inliers.size()) : std::string("failed")) +
                                 " in " + std::to_string(ransac.draws) + " draws");
    if (!ransac.success) {
        if (relocalizing) return false;
        // Too few pairs with depth for a 3D consensus (or, rarely, RANSAC's draws missed it):
        // the matches are fitted from the last pose instead. Where the view jumped, that fit can
        // keep the camera where it was; so where enough pairs have depth, as many as RANSAC
        // needs must agree with the fitted pose in 3D.
        frame.T_c_w = last_.T_c_w;
        optimize_pose(frame, camera_, pyramid_);
        if (discard_outliers(frame) < 10) return false;
        if (world.size() < static_cast<size_t>(kMinRigidConsensus)) return true;
        return rigid_inliers(frame.T_c_w, world, camera, tolerance) >= kMinRigidConsensus;
    }
    // Keep the RANSAC-consistent matches. With few of them (large motion, low texture) the
    // pixel-level optimisation may reject too many; then the 3D-3D pose stands and the local
    // map search that follows, with its own inlier bar, has the final word.
    std::vector<std::shared_ptr<MapPoint>> consistent(frame.size());
    for (int k : ransac.inliers) consistent[frame_index[k]] = frame.points[frame_index[k]];
    frame.points = std::move(consistent);
    frame.T_c_w = ransac.T_dst_src;
    const std::vector<std::shared_ptr<MapPoint>> kept = frame.points;
    optimize_pose(frame, camera_, pyramid_);
    if (discard_outliers(frame) >= 10) return true;
    frame.T_c_w = ransac.T_dst_src;
    frame.points = kept;
    frame.outlier.assign(frame.size(), false);
    return true;
}

void Tracker::update_local_map(Frame& frame) {
    // A fresh token per attempt: a frame may be tried against several keyframes.
    const uint64_t token = ++local_map_token_;
    // Keyframes that observe the frame's points, weighted by how many they share.
    std::map<KeyFrame*, int, KeyFrameIdLess> counts;
    for (size_t i = 0; i < frame.size(); ++i) {
        if (!frame.points[i] || frame.outlier[i] || frame.points[i]->is_bad()) continue;
        for (const auto& [kf, index] : frame.points[i]->observations()) ++counts[kf];
    }
    if (counts.empty()) {
        local_keyframes_.clear();
        local_points_.clear();
        return;
    }
    local_keyframes_.clear();
    KeyFrame* best = nullptr;
    int best_count = 0;
    for (const auto& [kf, count] : counts) {
        local_keyframes_.push_back(kf);
        kf->local_map_frame = token;
        if (count > best_count) {
            best_count = count;
            best = kf;
        }
    }
    // Their best covisible neighbours widen the window (ORB-SLAM's local keyframes).
    const size_t direct = local_keyframes_.size();
    for (size_t k = 0; k < direct && local_keyframes_.size() < static_cast<size_t>(config_.local_keyframes); ++k) {
        for (KeyFrame* neighbour : local_keyframes_[k]->best_covisible(10)) {
            if (neighbour->local_map_frame == token) continue;
            neighbour->local_map_frame = token;
            local_keyframes_.push_back(neighbour);
            if (local_keyframes_.size() >= static_cast<size_t>(config_.local_keyframes)) break;
        }
    }
    if (best) {
        reference_ = best->shared_from_this();
        frame.reference_keyframe = reference_;
    }
    local_points_.clear();
    for (KeyFrame* kf : local_keyframes_) {
        for (const auto& point : kf->points()) {
            if (!point || point->is_bad() || point->local_map_frame == token) continue;
            point->local_map_frame = token;
            local_points_.push_back(point);
        }
    }
}

bool Tracker::track_local_map(Frame& frame, int min_inliers) {
    update_local_map(frame);
    for (size_t i = 0; i < frame.size(); ++i) {
        if (!frame.points[i]) continue;
        if (frame.points[i]->is_bad()) {
            frame.points[i] = nullptr;
            continue;
        }
        frame.points[i]->last_frame_seen = local_map_token_;
        frame.points[i]->increase_visible();
    }
    int to_match = 0;
    for (const auto& point : local_points_) {
        point->in_view = false;
        if (point->last_frame_seen == local_map_token_) continue;
        if (matcher_.is_in_frustum(*point, frame, 0.5)) {
            point->increase_visible();
            ++to_match;
        }
    }
    const int found = to_match > 0 ? matcher_.search_local_points(frame, local_points_, config_.local_radius) : 0;
    optimize_pose(frame, camera_, pyramid_);
    inliers_ = 0;
    for (size_t i = 0; i < frame.size(); ++i) {
        if (!frame.points[i] || frame.outlier[i]) continue;
        frame.points[i]->increase_found();
        ++inliers_;
    }
    if (log_enabled(LogLevel::Debug))
        log(LogLevel::Debug, "frame " + std::to_string(frame.id) + ": local map " + std::to_string(local_keyframes_.size()) +
                                 " keyframes, " + std::to_string(local_points_.size()) + " points, " +
                                 std::to_string(to_match) + " in view, " + std::to_string(found) + " new matches, " +
                                 std::to_string(inliers_) + " inliers");
    return inliers_ >= min_inliers;
}

bool Tracker::need_keyframe(const Frame& frame, const MapperStatus& mapper) const {
    // The current map's keyframes, not the atlas's: a map started after being lost is young
    // (its first keyframe's points have one observation) whatever the older maps hold.
    const size_t keyframes = map_->num_keyframes_of(reference_ ? reference_->resolved_map_id() : map_id_);  // after relocalising into another map too
    if (last_relocalization_frame_ > 0 &&
        frame.id < last_relocalization_frame_ + config_.max_frames_between_keyframes &&
        keyframes > static_cast<size_t>(config_.max_frames_between_keyframes))
        return false;
    const int min_observations = keyframes <= 2 ? 2 : 3;
    const int reference_matches = reference_ ? reference_->tracked_points(min_observations) : 0;
    const double close_depth = config_.close_depth_factor * camera_.baseline;
    int tracked_close = 0, untracked_close = 0;
    for (size_t i = 0; i < frame.size(); ++i) {
        const float z = frame.features->depth[i];
        if (z <= 0 || z > close_depth) continue;
        if (frame.points[i] && !frame.outlier[i]) ++tracked_close;
        else ++untracked_close;
    }
    const bool need_close = tracked_close < 100 && untracked_close > 70;
    const double ratio = keyframes < 2 ? 0.4 : config_.keyframe_tracked_ratio;
    const bool timeout = frame.id >= last_keyframe_frame_ + config_.max_frames_between_keyframes;
    const bool weak = inliers_ < 0.25 * reference_matches || need_close;
    const bool coverage = (inliers_ < ratio * reference_matches || need_close) && inliers_ > 15;
    if (!((timeout || mapper.idle || weak) && coverage)) return false;
    // A busy mapper still takes a keyframe while its queue is short (ORB-SLAM's RGB-D rule).
    return mapper.idle || mapper.queued < 3;
}

std::shared_ptr<KeyFrame> Tracker::insert_keyframe() {
    Frame& frame = last_;
    auto kf = map_->create_keyframe(frame.id, frame.timestamp, frame.T_c_w, frame.features, map_id_);
    keep_depth(frame, *kf);
    if (vocabulary_) {
        frame.compute_bow(*vocabulary_);
        kf->set_bow(frame.bow, frame.feature_vector);
    }
    for (size_t i = 0; i < frame.size(); ++i) {
        const auto& point = frame.points[i];
        if (!point || frame.outlier[i] || point->is_bad()) continue;
        kf->set_point(i, point);
        point->add_observation(kf.get(), i);
        point->update_normal_and_depth(pyramid_);
        point->update_descriptor();
    }
    // New points from depth, nearest first: all close ones, and at least 100 (ORB-SLAM).
    std::vector<std::pair<float, size_t>> by_depth;
    for (size_t i = 0; i < frame.size(); ++i)
        if (frame.features->depth[i] > 0) by_depth.emplace_back(frame.features->depth[i], i);
    std::sort(by_depth.begin(), by_depth.end());
    const double close_depth = config_.close_depth_factor * camera_.baseline;
    int considered = 0;
    for (const auto& [z, i] : by_depth) {
        if (!frame.points[i] || frame.outlier[i] || frame.points[i]->is_bad()) {
            Vec3 p_w;
            frame.unproject(i, camera_, p_w);
            auto point = map_->create_point(p_w, kf.get(), i, pyramid_);
            kf->set_point(i, point);
            frame.points[i] = point;
            frame.outlier[i] = false;
        }
        if (++considered > 100 && z > close_depth) break;
    }
    kf->update_connections();
    // A keyframe made at a depth pose shares no points with the map: its spanning-tree parent
    // is the keyframe the depth poses hang from, so loop correction and the pose graph keep
    // the two parts together (local BA holds it fixed, the first of its window).
    if (!kf->parent() && reference_ && reference_ != kf) {
        KeyFrame* parent = reference_.get();
        while (parent && parent->is_bad()) parent = parent->parent();  // culled while in the dark
        if (parent) kf->set_parent(parent->shared_from_this());
    }
    reference_ = kf;
    frame.reference_keyframe = kf;
    last_keyframe_frame_ = frame.id;
    if (depth_frames_ > 0)
        log(LogLevel::Info, "frame " + std::to_string(frame.id) + ": keyframe " + std::to_string(kf->id()) +
                                " at the depth pose after " + std::to_string(depth_frames_) +
                                " frames tracked by depth: mapping goes on from here");
    depth_frames_ = 0;  // features from here on
    depth_anchor_.reset();
    return kf;
}

}  // namespace semnav
