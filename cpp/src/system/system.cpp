#include "semnav/system/system.hpp"

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "semnav/core/error.hpp"

namespace semnav {

void SystemConfig::validate() const {
    camera.validate();
    orb.validate();
    tracking.validate();
    if (!(depth.min_depth > 0 && depth.max_depth > depth.min_depth))
        throw InputError("depth: need 0 < min_depth < max_depth");
    if (!(depth.edge_tolerance >= 0)) throw InputError("depth.edge_tolerance must be >= 0");
    if (!(depth.border_fraction >= 0 && depth.border_fraction < 0.5))
        throw InputError("depth.border_fraction must be in [0, 0.5)");
}

System::System(const SystemConfig& config)
    : config_(config), extractor_((config.validate(), config.orb)), pyramid_(config.orb),
      map_(std::make_shared<Map>()) {
    tracker_ = std::make_unique<Tracker>(map_, config_.camera, pyramid_, config_.tracking);
    if (config_.deterministic) cv::setNumThreads(1);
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
    last_timestamp_ = timestamp;

    ScopedTimer total(timings_, "track_total");
    cv::Mat gray;
    std::shared_ptr<const FrameFeatures> features;
    {
        ScopedTimer timer(timings_, "orb");
        cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
        features = FrameFeatures::build(gray, depth_m, config_.camera, extractor_, config_.depth);
    }
    Frame frame(next_frame_id_++, timestamp, std::move(features));
    TrackResult result = tracker_->track(std::move(frame), timings_);

    FrameRecord record{next_frame_id_ - 1, timestamp, result.state, nullptr, SE3::Identity()};
    if (result.state == TrackingState::Ok) {
        const KeyFrame* reference = tracker_->last_frame().reference_keyframe;
        record.reference = reference;
        record.T_c_r = result.T_w_c.inverse() * reference->T_w_c();
    }
    records_.push_back(record);
    return result;
}

void System::skip_frame(double timestamp) { ++skipped_; }

std::vector<StampedPose> System::trajectory() const {
    std::vector<StampedPose> out;
    for (const FrameRecord& r : records_)
        if (r.reference) out.push_back({r.timestamp, r.reference->T_w_c() * r.T_c_r.inverse()});
    return out;
}

std::vector<StampedPose> System::keyframe_trajectory() const {
    std::vector<StampedPose> out;
    for (const auto& kf : map_->keyframes()) out.push_back({kf->timestamp(), kf->T_w_c()});
    return out;
}

RunStats System::stats() const {
    RunStats s;
    s.frames = records_.size() + skipped_;
    s.skipped = skipped_;
    for (const FrameRecord& r : records_) {
        if (r.state == TrackingState::Ok) ++s.tracked;
        else if (r.state == TrackingState::Lost) ++s.lost;
        else ++s.not_initialized;
    }
    s.keyframes = map_->num_keyframes();
    s.map_points = map_->num_points();
    s.timings_ms = timings_.samples();
    return s;
}

}  // namespace semnav
