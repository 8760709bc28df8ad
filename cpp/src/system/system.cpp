#include "semnav/system/system.hpp"

#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <set>
#include <shared_mutex>

#include "semnav/core/error.hpp"
#include "semnav/core/log.hpp"
#include "semnav/optimization/local_bundle_adjustment.hpp"
#include "semnav/optimization/pose_optimizer.hpp"

namespace semnav {

void SystemConfig::validate() const {
    camera.validate();
    orb.validate_for_image(camera.width, camera.height);
    tracking.validate();
    mapping.validate();
    semantics.validate();
    places.validate();
    // A frame has at most orb.num_features features: a count above it could never be reached.
    const auto at_most_features = [this](const char* key, int value, const char* consequence) {
        if (value > orb.num_features)
            throw InputError(std::string(key) + " (" + std::to_string(value) + ") must not exceed orb.num_features (" +
                             std::to_string(orb.num_features) + ")" + consequence);
    };
    at_most_features("tracking.min_init_features", tracking.min_init_features, ": the map could never start");
    if (mapping.refine_max_matches < orb.num_features)
        throw InputError("mapping.refine_max_matches (" + std::to_string(mapping.refine_max_matches) +
                         ") must be at least orb.num_features (" + std::to_string(orb.num_features) +
                         "): one frame's matches must fit");
    at_most_features("mapping.refine_min_inliers", mapping.refine_min_inliers, ": no frame could be refined");
    at_most_features("tracking.min_inliers", tracking.min_inliers, "");
    if (!(depth.min_depth > 0 && depth.max_depth > depth.min_depth))
        throw InputError("depth: need 0 < min_depth < max_depth");
    if (!(depth.edge_tolerance >= 0)) throw InputError("depth.edge_tolerance must be >= 0");
    if (!std::isfinite(depth.max_depth)) throw InputError("depth.max_depth must be finite");
    if (!(depth.border_fraction >= 0 && depth.border_fraction <= DepthConfig::kMaxBorderFraction))
        throw InputError("depth.border_fraction must be in [0, " + std::to_string(DepthConfig::kMaxBorderFraction) +
                         "]: a larger border leaves too little of the image with depth");
}

namespace {

/// A refined frame moves at most this far from following its keyframe (else it keeps that pose).
/// Not tighter: threaded redkitchen runs need the larger moves (with 2 cm one set of five runs
/// lost the whole gain, mean 0.687 vs 0.688 cm off). The frames that moved 1-2.3 cm for the
/// worse (rendered head turns with loops) had few inliers: mapping.refine_min_inliers.
constexpr double kMaxRefinementMove_m = 0.05;
constexpr double kMaxRefinementTurn_rad = 2.0 * M_PI / 180.0;

/// The inlier matches of a tracked frame, compacted: keypoints and depth without descriptors
/// or grid (a tenth of the frame's features), and the points; none when fewer than
/// `min_count` (such a frame is not refined).
void keep_matches(const Frame& frame, int min_count, FrameRecord& record) {
    auto kept = [&frame](size_t i) {
        return frame.points[i] && !frame.outlier[i] && !frame.points[i]->is_bad();
    };
    size_t count = 0;
    for (size_t i = 0; i < frame.points.size(); ++i) count += kept(i);
    if (count < static_cast<size_t>(min_count)) return;
    auto matched = std::make_shared<FrameFeatures>();
    matched->keypoints.reserve(count);
    matched->depth.reserve(count);
    matched->u_right.reserve(count);
    matched->depth_spread.reserve(count);
    record.matched_points.reserve(count);
    const FrameFeatures& f = *frame.features;
    for (size_t i = 0; i < frame.points.size(); ++i) {
        if (!kept(i)) continue;
        matched->keypoints.push_back(f.keypoints[i]);
        matched->depth.push_back(f.depth[i]);
        matched->u_right.push_back(f.u_right[i]);
        matched->depth_spread.push_back(i < f.depth_spread.size() ? f.depth_spread[i] : 0.f);
        record.matched_points.push_back(frame.points[i]);
    }
    record.matched = std::move(matched);
}

void drop_matches(FrameRecord& record) {
    record.matched.reset();
    record.matched_points = {};
}

}  // namespace

const char* to_string(SystemEvent::Kind kind) {
    switch (kind) {
        case SystemEvent::Kind::TrackingLost: return "tracking_lost";
        case SystemEvent::Kind::Relocalised: return "relocalised";
        case SystemEvent::Kind::MapCreated: return "map_created";
        case SystemEvent::Kind::MapsMerged: return "maps_merged";
        default: return "loop_closed";
    }
}

System::System(const SystemConfig& config)
    : config_(config), extractor_((config.validate(), config.orb)), pyramid_(config.orb),
      map_(std::make_shared<Map>()) {
    if (!config_.vocabulary.empty()) {
        const auto start = std::chrono::steady_clock::now();
        vocabulary_ = std::make_shared<const Vocabulary>(Vocabulary::load(config_.vocabulary));
        vocabulary_load_ms_ =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    }
    tracker_ = std::make_unique<Tracker>(map_, config_.camera, pyramid_, config_.tracking, vocabulary_);
    tracker_->set_depth_range(config_.depth.min_depth, config_.depth.max_depth);
    tracker_->set_localization_only(config_.localization_only);
    if (config_.local_mapping && !config_.localization_only) mapper_ = std::make_unique<LocalMapper>(map_, config_.camera, pyramid_, config_.mapping);
    if (vocabulary_ && mapper_ && config_.places.merge)
        merger_ = std::make_unique<MapMerger>(map_, config_.camera, pyramid_, config_.places);
    if (vocabulary_ && mapper_ && config_.places.loop_closing)
        loop_closer_ = std::make_unique<LoopCloser>(map_, config_.camera, pyramid_, config_.places);
    if (config_.deterministic) cv::setNumThreads(1);
    if (mapper_ && !config_.deterministic) mapping_thread_ = std::thread([this] { mapping_loop(); });
}

System::~System() {
    queue_.close();
    if (mapping_thread_.joinable()) mapping_thread_.join();
}

void System::mapping_loop() {
    while (std::shared_ptr<KeyFrame> keyframe = queue_.pop()) {
        interrupt_mapping_ = false;
        try {
            process_keyframe(keyframe, &interrupt_mapping_);
        } catch (const std::exception& e) {
            log(LogLevel::Error, std::string("local mapping failed on a keyframe: ") + e.what());
        }
        queue_.done();
    }
}

namespace {
/// Marks a correction (merge, loop) as running on the mapping thread for its scope.
struct CorrectionRunning {
    std::atomic<int>& running;
    CorrectionRunning(std::atomic<int>& running, std::atomic<uint64_t>& started) : running(running) {
        ++started;
        ++running;
    }
    ~CorrectionRunning() { --running; }
};
}  // namespace

void System::process_keyframe(const std::shared_ptr<KeyFrame>& keyframe, const std::atomic<bool>* abort) {
    mapper_->process(keyframe, abort);
    if (!merger_ && !loop_closer_) return;
    StageTimings timings;
    struct Publish {  // stage times reach stats() on every way out
        System& system;
        StageTimings& timings;
        ~Publish() {
            for (const auto& [stage, values] : timings.samples())
                for (double ms : values) system.merge_timings_.add(stage, ms);
        }
    } publish{*this, timings};
    std::optional<MergeCandidate> candidate;
    {
        // A recognition tracking made (the frame posed in two maps) comes first. Taken out
        // under the small lock, checked under the map lock: the tracking thread takes them
        // in the other order (map, then merges_mutex_).
        std::vector<MergeCandidate> requests;
        {
            std::lock_guard<std::mutex> lock(merges_mutex_);
            requests.swap(merge_requests_);
        }
        std::shared_lock<std::shared_mutex> map_lock(map_->update_mutex());
        for (const MergeCandidate& request : requests) {
            if (request.query->is_bad() || request.match->is_bad() || request.query->map_id() != request.query_map ||
                request.match->map_id() != request.match_map || request.query_map == request.match_map)
                continue;
            // Confirmed by a second, independent estimate: the two keyframes' own check must
            // find the same transform (a frame relocalised at 50 inliers alone is not enough
            // to put the wearer into another map).
            const Matcher matcher(config_.camera, pyramid_);
            bool refused = false;
            const auto confirmed = verify_place(matcher, config_.camera, pyramid_, request.query, request.match, 0,
                                                config_.places.merge_min_inliers * 3 / 4, &refused);
            if (refused) ++recognitions_refused_by_depth_;
            if (confirmed && same_transform(confirmed->T_match_query, request.T_match_query)) {
                candidate = confirmed;
                break;
            }
        }
    }
    if (merger_ && !candidate) {
        ScopedTimer timer(timings, "merge_detect");
        candidate = merger_->detect(keyframe);
    }
    if (!candidate) {
        if (loop_closer_) close_loop(keyframe, timings);
        return;
    }
    const CorrectionRunning running(corrections_running_, corrections_started_);
    MergeResult merged;
    {
        ScopedTimer timer(timings, "merge_weld");
        merged = merger_->merge(*candidate, [this](const MergeResult& r) { follow_later(r); });
    }
    {
        // Bundle adjustment across the seam, now that both sides share points.
        ScopedTimer timer(timings, "merge_ba");
        local_bundle_adjustment(*map_, *keyframe, config_.camera, pyramid_, nullptr, config_.mapping.ba_extra_keyframes);
    }
    add_event({SystemEvent::Kind::MapsMerged, keyframe->timestamp(), keyframe->frame_id(), merged.anchor, merged.moved,
               "keyframe " + std::to_string(merged.query_keyframe) + " recognised keyframe " +
                   std::to_string(merged.match_keyframe) + " (" + std::to_string(merged.inliers) + " inliers)"});
}

void System::close_loop(const std::shared_ptr<KeyFrame>& keyframe, StageTimings& timings) {
    std::optional<MergeCandidate> loop;
    {
        ScopedTimer timer(timings, "loop_detect");
        loop = loop_closer_->detect(keyframe);
    }
    if (!loop) return;
    const CorrectionRunning running(corrections_running_, corrections_started_);
    LoopCorrection closed;
    {
        ScopedTimer timer(timings, "loop_correct");
        closed = loop_closer_->close(*loop, [this](const LoopCorrection& c) {
            follow_later(c.moves);
        });
    }
    {
        // The pose graph spread the correction over the keyframes; a full bundle adjustment
        // of the map then settles points and poses together.
        ScopedTimer timer(timings, "loop_global_ba");
        GlobalBundleAdjustmentOptions options;
        options.iterations = 10;
        options.on_moved = [this](const KeyframeMoves& moves) { follow_later(moves); };
        const auto adjusted = global_bundle_adjustment(*map_, closed.map_id, config_.camera, pyramid_, options);
        if (adjusted.keyframes_carried > 0)
            log(LogLevel::Info, "global bundle adjustment of map " + std::to_string(closed.map_id) + ": " +
                                    std::to_string(adjusted.keyframes_carried) +
                                    " keyframes made while it solved moved with their parents");
    }
    add_event({SystemEvent::Kind::LoopClosed, keyframe->timestamp(), keyframe->frame_id(), closed.map_id, 0,
               "keyframe " + std::to_string(closed.query_keyframe) + " recognised keyframe " +
                   std::to_string(closed.match_keyframe) + ", corrected " +
                   std::to_string(static_cast<int>(std::round(closed.correction_m * 1000))) + " mm"});
}

void System::follow_later(MapMove move) {
    std::lock_guard<std::mutex> lock(merges_mutex_);
    pending_moves_.push_back(std::move(move));
}

void System::follow_map_moves() {
    std::lock_guard<std::mutex> lock(merges_mutex_);
    for (const auto& move : pending_moves_) {
        if (const auto* merge = std::get_if<MergeResult>(&move))
            tracker_->reanchor(merge->moved, merge->anchor, merge->T_anchor_moved);
        else
            tracker_->follow_correction(std::get<KeyframeMoves>(move));
    }
    pending_moves_.clear();
}

void System::add_event(SystemEvent event) {
    std::lock_guard<std::mutex> lock(events_mutex_);
    events_.push_back(std::move(event));
}

std::vector<SystemEvent> System::events() const {
    std::lock_guard<std::mutex> lock(events_mutex_);
    return events_;
}

void System::hand_to_mapping(const std::shared_ptr<KeyFrame>& keyframe) {
    ++keyframes_created_;
    map_->places().add(keyframe);  // recognisable from now on (relocalisation, merging)
    if (!mapper_) return;
    if (config_.deterministic) {
        process_keyframe(keyframe, nullptr);
        return;
    }
    if (!queue_.idle()) interrupt_mapping_ = true;  // let the mapper get to the newer keyframe
    queue_.push(keyframe);
    max_queue_ = std::max(max_queue_.load(), queue_.size());
}

TrackResult System::track(double timestamp, const cv::Mat& rgb, const cv::Mat& depth_m) {
    if (!std::isfinite(timestamp)) throw InputError("timestamp is not a finite number");
    if (timestamp <= last_timestamp_)
        throw InputError("timestamp " + std::to_string(timestamp) + " does not increase (previous " +
                         std::to_string(last_timestamp_) + ")");
    if (rgb.type() != CV_8UC3) throw InputError("colour image must be 8-bit with 3 channels");
    if (depth_m.type() != CV_32FC1) throw InputError("depth image must be float32 metres");
    if (rgb.size() != depth_m.size())
        throw InputError("depth is " + std::to_string(depth_m.cols) + "x" + std::to_string(depth_m.rows) +
                         " but colour is " + std::to_string(rgb.cols) + "x" + std::to_string(rgb.rows));
    if (config_.localization_only && !map_loaded_)
        throw InputError("localisation-only mode needs a saved map to track against (load one first)");
    const double gap = timestamp - last_timestamp_;
    last_timestamp_ = timestamp;
    if (mapping_thread_.joinable() && config_.mapping.wait_for_mapper_max_s > 0 &&
        gap > config_.mapping.wait_for_mapper_gap_s && !queue_.idle()) {
        // Outside track_total: this is the mapper's time, not tracking's (timed as its own stage).
        ScopedTimer wait(timings_, "wait_for_mapper");
        if (!queue_.wait_idle_for(std::chrono::duration<double>(config_.mapping.wait_for_mapper_max_s)))
            ++mapper_wait_timeouts_;
    }

    ScopedTimer total(timings_, "track_total");
    const uint64_t corrections_before = corrections_started_;
    const bool correcting = corrections_running_ > 0;
    std::shared_ptr<const FrameFeatures> features;
    {
        ScopedTimer timer(timings_, "orb");
        cv::Mat gray;
        cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
        features = FrameFeatures::build(gray, depth_m, config_.camera, extractor_, config_.depth);
    }
    Frame frame(next_frame_id_++, timestamp, std::move(features));
    // The caller's buffer is only lent for this call. Tracking by depth aligns to the last
    // frame's depth; a relocalisation is checked against the current one's (~0.1 ms a copy).
    frame.depth = depth_m.clone();
    const MapperStatus mapper{queue_.idle(), queue_.size()};
    TrackResult result;
    const TrackingState before = tracker_->state();
    if (tracker_->may_create_map(timestamp)) {
        std::unique_lock<std::shared_mutex> lock(map_->update_mutex());  // may create a map
        follow_map_moves();
        result = tracker_->track(std::move(frame), timings_, mapper, true);
    } else {
        std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
        follow_map_moves();
        result = tracker_->track(std::move(frame), timings_, mapper, false);
    }
    const uint64_t frame_id = next_frame_id_ - 1;
    if (std::optional<MapRecognition> seen = tracker_->take_recognition(); seen && merger_) {
        MergeCandidate request;
        request.query = seen->current;
        request.match = seen->other;
        request.query_map = seen->current->map_id();
        request.match_map = seen->other->map_id();
        request.T_match_query = seen->T_other_current;
        request.inliers = seen->inliers;
        std::lock_guard<std::mutex> lock(merges_mutex_);
        merge_requests_.push_back(request);
    }
    if (result.by_depth) ++tracked_by_depth_;
    if (result.depth_on_keyframe) ++tracked_by_depth_on_keyframes_;
    if (result.lost_now)
        add_event({SystemEvent::Kind::TrackingLost, timestamp, frame_id, tracker_->map_id(), 0, result.reason});
    if (result.relocalized)
        add_event({SystemEvent::Kind::Relocalised, timestamp, frame_id, result.map_id, 0, ""});
    if (result.initialized)
        add_event({SystemEvent::Kind::MapCreated, timestamp, frame_id, result.map_id, 0,
                   before == TrackingState::NotInitialized ? "first map" : "after tracking was lost"});
    if (result.initialized) {
        result.keyframe_id = static_cast<int64_t>(tracker_->reference_keyframe()->id());
        hand_to_mapping(tracker_->reference_keyframe());
    }
    if (result.new_keyframe) {
        std::shared_ptr<KeyFrame> keyframe;
        {
            ScopedTimer timer(timings_, "keyframe");
            std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
            follow_map_moves();
            keyframe = tracker_->insert_keyframe();
        }
        result.keyframe_id = static_cast<int64_t>(keyframe->id());
        hand_to_mapping(keyframe);
    }

    FrameRecord record{next_frame_id_ - 1, timestamp, result.state, nullptr, SE3::Identity(), false, nullptr, {}};
    if (result.state == TrackingState::Ok) {
        std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
        follow_map_moves();  // a merge since tracking moved the frame: its pose is in the new coordinates
        record.reference = tracker_->last_frame().reference_keyframe;
        result.T_w_c = tracker_->last_frame().T_c_w.inverse();
        result.map_id = tracker_->map_id();
        // A frame made a keyframe is that keyframe: it takes every correction of it. (Computed
        // from the tracked pose, it kept what local mapping had moved the keyframe by already,
        // 0.4-7 mm on redkitchen.)
        record.keyframe = result.keyframe_id >= 0 && static_cast<uint64_t>(result.keyframe_id) == record.reference->id();
        record.T_c_r = record.keyframe ? SE3::Identity()
                                       : tracker_->last_frame().T_c_w * record.reference->resolved_T_w_c();
    }
    if (record.reference && !record.keyframe && refines_frames())
        keep_for_refinement(record);  // outside the lock above: thinning takes it exclusively
    {
        // Under the lock: main_map() (keyframe_trajectory() from the live navigation map's
        // thread) walks the records; a push_back that reallocates under it hung a run.
        std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
        records_.push_back(record);
    }
    // Tracking while a merge or loop is corrected on the other core (it holds the map lock
    // while it moves the map): the time the wearer waits then, measured apart. Running at the
    // end counts too: a correction counted as started just before the first read above but not
    // yet marked running at the second is seen only there.
    const double ms = total.stop();
    if (correcting || corrections_running_ > 0 || corrections_started_ != corrections_before)
        timings_.add("track_during_correction", ms);
    return result;
}

void System::skip_frame(double timestamp) { ++skipped_; }

bool System::add_labels(uint64_t keyframe_id, const cv::Mat& labels, const cv::Mat& confidence) {
    const std::shared_ptr<KeyFrame> keyframe = map_->keyframe(keyframe_id);
    if (!keyframe || keyframe->is_bad()) return false;
    const cv::Size size(config_.camera.width, config_.camera.height);
    if (labels.type() != CV_8UC1 || labels.size() != size)
        throw InputError("labels must be uint8 " + std::to_string(size.width) + "x" + std::to_string(size.height) +
                         " (the camera's size)");
    if (!confidence.empty() && (confidence.type() != CV_32FC1 || confidence.size() != size))
        throw InputError("confidence must be float32 with the labels' size");
    const auto start = std::chrono::steady_clock::now();
    LabelFusionResult result;
    {
        std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
        result = fuse_labels(*keyframe, labels, confidence, config_.semantics);
        for (const auto& point : keyframe->points())
            if (point && !point->is_bad()) {
                const uint8_t label = point->labels().label(config_.semantics);
                point->set_dynamic(label != kUnclassified && dynamic_classes_[label]);
            }
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    label_timings_.add("label_fusion", ms);
    ++keyframes_labelled_;
    label_votes_ += result.votes;
    return true;
}

void System::set_dynamic_classes(const std::vector<uint8_t>& classes) {
    std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
    dynamic_classes_.fill(false);
    for (uint8_t c : classes)
        if (c != kUnclassified) dynamic_classes_[c] = true;
}

std::vector<PointSnapshot> System::map_points() const {
    std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
    std::vector<PointSnapshot> out;
    for (const auto& p : map_->points()) {
        if (p->is_bad()) continue;
        const LabelVotes& votes = p->labels();
        const uint8_t label = votes.label(config_.semantics);
        const float share = label == kUnclassified || votes.total() <= 0 ? 0.f : votes.weight(label) / votes.total();
        out.push_back({p->id(), p->position(), label, votes.total(), share, p->map_id(),
                       static_cast<int>(p->num_observations())});
    }
    return out;
}

void System::finish() {
    queue_.wait_idle();
    if (!mapper_ || !config_.mapping.final_global_ba || keyframes_created_ == keyframes_at_global_ba_) return;
    keyframes_at_global_ba_ = keyframes_created_;
    // The map is complete: one bundle adjustment over each map's keyframes (the local BA saw
    // only windows of it). Frames follow their reference keyframes.
    std::set<uint32_t> maps;
    for (const auto& kf : map_->keyframes()) maps.insert(kf->map_id());
    for (uint32_t id : maps) {
        ScopedTimer timer(timings_, "global_ba");
        GlobalBundleAdjustmentOptions options;
        options.on_moved = [this](const KeyframeMoves& moves) { follow_later(moves); };
        global_bundle_adjustment(*map_, id, config_.camera, pyramid_, options);
    }
    if (refines_frames()) {
        ScopedTimer timer(timings_, "refine_frames");
        frames_refined_ += refine_frame_poses();
    }
}

void System::keep_for_refinement(FrameRecord& record) {
    if (record.frame_id % refinement_stride_ != 0) return;
    keep_matches(tracker_->last_frame(), config_.mapping.refine_min_inliers, record);
    refinement_matches_ += record.matched_points.size();
    while (refinement_matches_ > static_cast<size_t>(config_.mapping.refine_max_matches)) {
        if (refinement_stride_ > record.frame_id) {  // this frame alone is too many (frame 0)
            refinement_matches_ -= record.matched_points.size();
            drop_matches(record);
            break;
        }
        // Thinned evenly over the run, not cut off at some frame, so that the whole trajectory
        // keeps the same quality. Under the lock: records_ is walked by other threads.
        refinement_stride_ *= 2;
        std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
        refinement_matches_ = 0;
        auto thin = [this](FrameRecord& r) {
            if (r.frame_id % refinement_stride_ != 0) drop_matches(r);
            refinement_matches_ += r.matched_points.size();
        };
        for (FrameRecord& kept : records_) thin(kept);
        thin(record);
    }
}

size_t System::refine_frame_poses() {
    // Each frame was tracked against points as they were then; the final bundle adjustment
    // moved keyframes and points together, and a frame following its reference keyframe
    // rigidly inherits the keyframe's correction, not that of the points it saw.
    std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
    size_t refined = 0;
    for (FrameRecord& record : records_) {
        if (!record.reference || !record.matched) continue;  // keyframes have none: BA fitted them
        Frame frame;
        frame.features = record.matched;
        frame.points.resize(record.matched_points.size());
        frame.outlier.assign(record.matched_points.size(), false);
        int matched = 0;
        for (size_t i = 0; i < frame.points.size(); ++i) {
            std::shared_ptr<MapPoint> point = record.matched_points[i];
            while (point && point->is_bad()) point = point->replaced_by();  // fused: the one kept
            if (point) {
                frame.points[i] = point;
                ++matched;
            }
        }
        if (matched < config_.mapping.refine_min_inliers) continue;
        const SE3 T_w_r = record.reference->resolved_T_w_c();
        const SE3 T_c_w = record.T_c_r * T_w_r.inverse();
        frame.T_c_w = T_c_w;
        const int inliers = optimize_pose(frame, config_.camera, pyramid_);
        if (inliers < config_.mapping.refine_min_inliers) continue;
        // The adjustment moves points by millimetres to centimetres; a larger move is not
        // trusted (see kMaxRefinementMove_m) and the frame keeps following its keyframe.
        const SE3 change = frame.T_c_w * T_c_w.inverse();
        const double moved = (frame.T_c_w.inverse().translation() - T_c_w.inverse().translation()).norm();
        if (moved > kMaxRefinementMove_m || Eigen::AngleAxisd(change.linear()).angle() > kMaxRefinementTurn_rad)
            continue;
        record.T_c_r = frame.T_c_w * T_w_r;
        ++refined;
    }
    // Used: up to refine_max_matches (~110 MB) and the map points they hold freed now, not with
    // the System. A frame is refined once; frames tracked after this keep matches for the next.
    for (FrameRecord& record : records_) drop_matches(record);
    refinement_matches_released_ += refinement_matches_.exchange(0);
    refinement_stride_ = 1;  // the budget is empty again: frames tracked from here all keep theirs
    return refined;
}

MapFileInfo System::save_map(const std::string& path) const {
    std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
    return semnav::save_map(*map_, path, vocabulary_ ? vocabulary_->fingerprint() : 0,
                            camera_fingerprint(config_.camera, config_.orb));
}

MapFileInfo System::load_map(const std::string& path) {
    if (next_frame_id_ != 0 || map_loaded_) throw InputError("map " + path + ": load it before the first frame");
    MapFileInfo info;
    {
        std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
        info = semnav::load_map(*map_, path, vocabulary_.get(), camera_fingerprint(config_.camera, config_.orb),
                                config_.camera, pyramid_);
        uint32_t largest = 0;
        size_t most = 0;
        std::map<uint32_t, size_t> sizes;
        for (const auto& kf : map_->keyframes())
            if (++sizes[kf->map_id()] > most) most = sizes[kf->map_id()], largest = kf->map_id();
        tracker_->start_in_loaded_map(largest);
    }
    map_loaded_ = true;
    log(LogLevel::Info, "map " + path + " loaded: " + std::to_string(info.keyframes) + " keyframes, " +
                            std::to_string(info.points) + " points");
    return info;
}

std::map<uint32_t, size_t> System::frames_per_map() const {
    std::map<uint32_t, size_t> counts;
    for (const auto& kf : map_->keyframes()) counts[kf->map_id()] += 0;  // maps without frames too
    for (const FrameRecord& r : records_)
        if (r.reference) ++counts[r.reference->resolved_map_id()];
    return counts;
}

uint32_t System::main_map() const {
    std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
    uint32_t best = 0;
    size_t most = 0;
    for (const auto& [id, frames] : frames_per_map())
        if (frames > most) {
            most = frames;
            best = id;
        }
    return best;
}

std::vector<MapSummary> System::maps() const {
    const uint32_t main = main_map();
    std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
    std::vector<MapSummary> out;
    for (const auto& [id, frames] : frames_per_map()) {
        MapSummary summary{id, map_->keyframes_of(id).size(), frames};
        if (id == main) out.insert(out.begin(), summary);
        else out.push_back(summary);
    }
    return out;
}

std::vector<StampedPose> System::trajectory(std::optional<uint32_t> map_id) const {
    const uint32_t wanted = map_id ? *map_id : main_map();
    std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
    std::vector<StampedPose> out;
    for (const FrameRecord& r : records_)
        if (r.reference && r.reference->resolved_map_id() == wanted)
            out.push_back({r.timestamp, r.reference->resolved_T_w_c() * r.T_c_r.inverse()});
    return out;
}

std::vector<StampedPose> System::keyframe_trajectory(std::optional<uint32_t> map_id) const {
    const uint32_t wanted = map_id ? *map_id : main_map();
    std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
    std::vector<StampedPose> out;
    for (const auto& kf : map_->keyframes_of(wanted)) out.push_back({kf->timestamp(), kf->T_w_c()});
    return out;
}

std::vector<TrackingState> System::frame_states() const {
    std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
    std::vector<TrackingState> states;
    states.reserve(records_.size());
    for (const FrameRecord& r : records_) states.push_back(r.state);
    return states;
}

RunStats System::stats() const {
    RunStats s;
    {
        // Under the lock: track() appends records (and thins their matches) on its thread.
        std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
        s.skipped = skipped_;
        s.frames = records_.size() + s.skipped;
        s.frames_refined = frames_refined_;
        s.refinement_matches = refinement_matches_ + refinement_matches_released_;
        for (const FrameRecord& r : records_) {
            if (r.state == TrackingState::Ok) ++s.tracked;
            else if (r.state == TrackingState::Lost) ++s.lost;
            else ++s.not_initialized;
        }
    }
    s.mapper_wait_timeouts = mapper_wait_timeouts_;
    s.tracked_by_depth = tracked_by_depth_;
    s.tracked_by_depth_on_keyframes = tracked_by_depth_on_keyframes_;
    s.places_refused_by_depth = recognitions_refused_by_depth_ + (tracker_ ? tracker_->refused_by_depth() : 0) +
                                (merger_ ? merger_->refused_by_depth() : 0) +
                                (loop_closer_ ? loop_closer_->refused_by_depth() : 0);
    s.loops_refused_beyond_drift = loop_closer_ ? loop_closer_->refused_beyond_drift() : 0;
    s.keyframes = map_->num_keyframes();
    s.map_points = map_->num_points();
    s.keyframes_created = keyframes_created_;
    s.points_created = map_->points_created();
    s.max_queue = max_queue_;
    s.timings_ms = timings_.samples();
    for (const auto& [stage, values] : label_timings_.samples()) s.timings_ms[stage] = values;
    {
        std::lock_guard<std::mutex> lock(events_mutex_);
        for (const SystemEvent& e : events_) {
            if (e.kind == SystemEvent::Kind::MapCreated) ++s.maps_created;
            else if (e.kind == SystemEvent::Kind::MapsMerged) ++s.maps_merged;
            else if (e.kind == SystemEvent::Kind::Relocalised) ++s.relocalisations;
            else if (e.kind == SystemEvent::Kind::LoopClosed) ++s.loops_closed;
            else ++s.times_lost;
        }
    }
    s.vocabulary = vocabulary_ != nullptr;
    s.vocabulary_load_ms = vocabulary_load_ms_;
    for (const auto& [stage, values] : merge_timings_.samples()) s.timings_ms[stage] = values;
    s.keyframes_labelled = keyframes_labelled_;
    s.label_votes = label_votes_;
    for (const PointSnapshot& p : map_points())
        if (p.label != kUnclassified) ++s.labelled_points;
    if (mapper_) {
        s.mapping = mapper_->stats();
        for (const auto& [stage, values] : s.mapping.stage_ms) s.timings_ms[stage] = values;
    }
    return s;
}

}  // namespace semnav
