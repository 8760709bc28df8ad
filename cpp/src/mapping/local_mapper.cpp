#include "semnav/mapping/local_mapper.hpp"

#include "semnav/core/timing.hpp"
#include <shared_mutex>

#include "semnav/core/error.hpp"
#include "semnav/geometry/triangulation.hpp"
#include "semnav/optimization/local_bundle_adjustment.hpp"

namespace semnav {

void MappingConfig::validate() const {
    if (triangulation_neighbours < 1) throw InputError("mapping.triangulation_neighbours must be >= 1");
    if (!(min_found_ratio >= 0 && min_found_ratio < 1)) throw InputError("mapping.min_found_ratio must be in [0, 1)");
    if (min_observations < 1) throw InputError("mapping.min_observations must be >= 1");
    if (!(redundant_ratio > 0 && redundant_ratio <= 1)) throw InputError("mapping.redundant_ratio must be in (0, 1]");
    if (!(close_depth > 0)) throw InputError("mapping.close_depth must be positive");
    if (refine_max_matches < 1000) throw InputError("mapping.refine_max_matches must be >= 1000");
    if (refine_min_inliers < 6) throw InputError("mapping.refine_min_inliers must be >= 6");
    if (ba_extra_keyframes < 0) throw InputError("mapping.ba_extra_keyframes must be >= 0");
    if (!(wait_for_mapper_gap_s >= 0)) throw InputError("mapping.wait_for_mapper_gap_s must be >= 0");
    if (!(wait_for_mapper_max_s >= 0 && wait_for_mapper_max_s <= 5))
        throw InputError("mapping.wait_for_mapper_max_s must be in [0, 5]");
}

LocalMapper::LocalMapper(std::shared_ptr<Map> map, const PinholeCamera& camera, const ScalePyramid& pyramid,
                         const MappingConfig& config)
    : map_(std::move(map)), camera_(camera), pyramid_(pyramid), config_(config), matcher_(camera, pyramid) {
    config_.validate();
}

MappingStats LocalMapper::stats() const {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    return stats_;
}

void LocalMapper::process(const std::shared_ptr<KeyFrame>& keyframe, const std::atomic<bool>* abort) {
    auto aborted = [abort] { return abort && abort->load(); };
    StageTimings timings;
    {
        ScopedTimer timer(timings, "mapping_cull_points");
        collect_new_points(*keyframe);
        cull_points(*keyframe);
    }
    {
        ScopedTimer timer(timings, "mapping_triangulate");
        triangulate(*keyframe);
    }
    if (!aborted()) {
        ScopedTimer timer(timings, "mapping_fuse");
        fuse_neighbours(*keyframe);
    }
    if (config_.local_ba && map_->num_keyframes() > 2) {
        if (aborted()) {
            std::lock_guard<std::mutex> lock(stats_mutex_);
            ++stats_.ba_skipped;
        } else {
            ScopedTimer timer(timings, "local_ba");
            const LocalBundleAdjustmentResult ba = local_bundle_adjustment(*map_, *keyframe, camera_, pyramid_, abort,
                                                                                config_.ba_extra_keyframes);
            std::lock_guard<std::mutex> lock(stats_mutex_);
            stats_.ba_outliers += ba.outliers_removed;
            stats_.ba_interrupted += ba.aborted;
        }
    }
    {
        ScopedTimer timer(timings, "mapping_cull_keyframes");
        cull_keyframes(*keyframe);
    }
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.keyframes_processed;
    for (const auto& [stage, values] : timings.samples())
        stats_.stage_ms[stage].insert(stats_.stage_ms[stage].end(), values.begin(), values.end());
}

void LocalMapper::collect_new_points(KeyFrame& keyframe) {
    std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
    for (const auto& p : keyframe.points())
        if (p && !p->is_bad() && p->first_keyframe_id() == keyframe.id()) recent_points_.push_back(p);
}

void LocalMapper::cull_points(const KeyFrame& keyframe) {
    // ORB-SLAM's test for young points: found in at least a quarter of the frames that should
    // have seen them, and seen by enough keyframes two keyframes after their creation.
    std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
    size_t culled = 0;
    for (auto it = recent_points_.begin(); it != recent_points_.end();) {
        const auto& p = *it;
        const uint64_t age = keyframe.id() - p->first_keyframe_id();
        if (p->is_bad()) {
            it = recent_points_.erase(it);
        } else if (p->map_id() != keyframe.map_id()) {
            // Tracking moved to another map: this map's keyframes stopped coming, so its
            // young points can no longer be judged by how many later keyframes see them.
            it = recent_points_.erase(it);
        } else if (p->found_ratio() < config_.min_found_ratio ||
                   (age >= 2 && p->observation_weight() <= config_.min_observations)) {
            map_->erase_point(p);
            ++culled;
            it = recent_points_.erase(it);
        } else if (age >= 3) {
            it = recent_points_.erase(it);  // survived its probation
        } else {
            ++it;
        }
    }
    std::lock_guard<std::mutex> stats_lock(stats_mutex_);
    stats_.points_culled += culled;
}

void LocalMapper::triangulate(KeyFrame& keyframe) {
    struct Candidate {
        KeyFrame* other;
        int index1, index2;
        Vec3 p_w;
    };
    std::vector<Candidate> candidates;
    {
        std::shared_lock<std::shared_mutex> lock(map_->update_mutex());
        const FrameFeatures& f1 = keyframe.features();
        const SE3 T1 = keyframe.T_c_w();
        const Vec3 c1 = keyframe.camera_center();
        for (KeyFrame* other : keyframe.best_covisible(config_.triangulation_neighbours)) {
            // A baseline shorter than the sensor's own adds nothing over depth.
            if ((other->camera_center() - c1).norm() < camera_.baseline) continue;
            const FrameFeatures& f2 = other->features();
            const SE3 T2 = other->T_c_w();
            for (const auto& [i1, i2] : matcher_.search_for_triangulation(keyframe, *other)) {
                const cv::KeyPoint& k1 = f1.keypoints[i1];
                const cv::KeyPoint& k2 = f2.keypoints[i2];
                const Vec2 x1((k1.pt.x - camera_.cx) / camera_.fx, (k1.pt.y - camera_.cy) / camera_.fy);
                const Vec2 x2((k2.pt.x - camera_.cx) / camera_.fx, (k2.pt.y - camera_.cy) / camera_.fy);
                const Vec3 ray1 = T1.linear().transpose() * Vec3(x1.x(), x1.y(), 1.0);
                const Vec3 ray2 = T2.linear().transpose() * Vec3(x2.x(), x2.y(), 1.0);
                const double cos_rays = ray1.dot(ray2) / (ray1.norm() * ray2.norm());
                const double d1 = f1.depth[i1], d2 = f2.depth[i2];
                const double cos_stereo1 = d1 > 0 ? std::cos(2 * std::atan2(camera_.baseline / 2, d1)) : 2.0;
                const double cos_stereo2 = d2 > 0 ? std::cos(2 * std::atan2(camera_.baseline / 2, d2)) : 2.0;
                const double cos_stereo = std::min(cos_stereo1, cos_stereo2);
                // Triangulate where the two views see more parallax than depth offers.
                Vec3 p_w;
                if (cos_rays < cos_stereo && cos_rays > 0 && (d1 > 0 || d2 > 0 || cos_rays < 0.9998)) {
                    if (!semnav::triangulate(x1, x2, T1, T2, p_w)) continue;
                } else if (d1 > 0 && cos_stereo1 < cos_stereo2) {
                    p_w = T1.inverse() * camera_.unproject(k1.pt.x, k1.pt.y, d1);
                } else if (d2 > 0) {
                    p_w = T2.inverse() * camera_.unproject(k2.pt.x, k2.pt.y, d2);
                } else {
                    continue;  // too little parallax and no depth
                }
                // In front of both cameras, consistent reprojection in both, consistent scale.
                const Vec3 p1 = T1 * p_w, p2 = T2 * p_w;
                if (p1.z() <= 0 || p2.z() <= 0) continue;
                auto consistent = [&](const FrameFeatures& f, int i, const Vec3& p) {
                    const Vec2 uv = camera_.project(p);
                    return f.reprojection_consistent(i, uv, uv.x() - camera_.bf() / p.z(), pyramid_);
                };
                if (!consistent(f1, i1, p1) || !consistent(f2, i2, p2)) continue;
                const double dist1 = (p_w - c1).norm(), dist2 = (p_w - other->camera_center()).norm();
                const double ratio_distance = dist2 / dist1;
                const double ratio_octave = pyramid_.scale[k1.octave] / pyramid_.scale[k2.octave];
                const double factor = 1.5 * pyramid_.scale[1];
                if (ratio_distance * factor < ratio_octave || ratio_distance > ratio_octave * factor) continue;
                candidates.push_back({other, i1, i2, p_w});
            }
        }
    }
    std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
    size_t created = 0;
    for (const Candidate& c : candidates) {
        if (keyframe.point(c.index1) || c.other->point(c.index2) || c.other->is_bad()) continue;  // taken meanwhile
        auto point = map_->create_point(c.p_w, &keyframe, c.index1, pyramid_);
        point->add_observation(c.other, c.index2);
        keyframe.set_point(c.index1, point);
        c.other->set_point(c.index2, point);
        point->update_descriptor();
        point->update_normal_and_depth(pyramid_);
        recent_points_.push_back(point);
        ++created;
    }
    std::lock_guard<std::mutex> stats_lock(stats_mutex_);
    stats_.points_triangulated += created;
}

void LocalMapper::fuse_neighbours(KeyFrame& keyframe) {
    std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
    // Targets: the best covisible keyframes and their best neighbours.
    std::vector<KeyFrame*> targets;
    std::set<KeyFrame*, KeyFrameIdLess> seen{&keyframe};
    for (KeyFrame* kf : keyframe.best_covisible(config_.triangulation_neighbours)) {
        if (!seen.insert(kf).second) continue;
        targets.push_back(kf);
        for (KeyFrame* second : kf->best_covisible(5))
            if (seen.insert(second).second) targets.push_back(second);
    }
    size_t fused = 0;
    std::vector<std::shared_ptr<MapPoint>> own;
    for (const auto& p : keyframe.points())
        if (p && !p->is_bad()) own.push_back(p);
    for (KeyFrame* target : targets) fused += matcher_.fuse(*target, own, 3.0, *map_);
    static std::atomic<uint64_t> next_token{1};
    const uint64_t token = next_token++;
    std::vector<std::shared_ptr<MapPoint>> theirs;
    for (KeyFrame* target : targets)
        for (const auto& p : target->points())
            if (p && !p->is_bad() && p->fuse_target != token) {
                p->fuse_target = token;
                theirs.push_back(p);
            }
    fused += matcher_.fuse(keyframe, theirs, 3.0, *map_);
    for (const auto& p : keyframe.points()) {
        if (!p || p->is_bad()) continue;
        p->update_descriptor();
        p->update_normal_and_depth(pyramid_);
    }
    keyframe.update_connections();
    std::lock_guard<std::mutex> stats_lock(stats_mutex_);
    stats_.points_fused += fused;
}

void LocalMapper::cull_keyframes(KeyFrame& keyframe) {
    // A covisible keyframe is redundant when most of its close points are seen by at least
    // three other keyframes at the same or a finer scale (ORB-SLAM).
    std::unique_lock<std::shared_mutex> lock(map_->update_mutex());
    size_t culled = 0;
    for (KeyFrame* kf : keyframe.best_covisible(1000)) {
        if (kf->is_origin() || kf->is_bad()) continue;
        int total = 0, redundant = 0;
        const FrameFeatures& f = kf->features();
        for (size_t i = 0; i < f.size(); ++i) {
            const auto& p = kf->point(i);
            if (!p || p->is_bad()) continue;
            if (f.depth[i] <= 0 || f.depth[i] > config_.close_depth) continue;
            ++total;
            if (p->observation_weight() <= config_.min_observations) continue;
            const int level = f.keypoints[i].octave;
            int others = 0;
            for (const auto& [other, index] : p->observations()) {
                if (other == kf) continue;
                if (other->features().keypoints[index].octave <= level + 1 && ++others >= 3) break;
            }
            if (others >= 3) ++redundant;
        }
        if (total > 0 && redundant > config_.redundant_ratio * total) {
            map_->erase_keyframe(kf->shared_from_this());
            ++culled;
        }
    }
    std::lock_guard<std::mutex> stats_lock(stats_mutex_);
    stats_.keyframes_culled += culled;
}

}  // namespace semnav
