// semnav._core: the compiled core. Images cross as numpy arrays without copies; poses as
// 4x4 float64 arrays (T_w_c). Tracking releases the GIL.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/map.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cstring>
#include <deque>
#include <mutex>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>

#include "semnav/core/error.hpp"
#include "semnav/core/log.hpp"
#include "semnav/io/image_io.hpp"
#include "semnav/dense/semantic_octree.hpp"
#include "semnav/semantics/floor_plane.hpp"
#include "semnav/semantics/labelled_objects.hpp"
#include "semnav/semantics/navigation_map.hpp"
#include "semnav/system/system.hpp"

#include <opencv2/imgcodecs.hpp>

namespace nb = nanobind;
using namespace nb::literals;
using namespace semnav;

namespace {

/// f() with the GIL released (it reads files or waits for the map lock, and other Python
/// threads, speech among them, keep running); its C++ result is converted once the GIL is back.
template <typename F>
auto without_gil(F&& f) {
    nb::gil_scoped_release release;
    return f();
}

using Pose4 = nb::ndarray<nb::numpy, double, nb::shape<4, 4>>;

Pose4 to_numpy(const SE3& T) {
    auto* data = new double[16];
    const Mat4 m = T.matrix();
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) data[r * 4 + c] = m(r, c);
    nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<double*>(p); });
    return Pose4(data, {4, 4}, owner);
}

// Copies a cv::Mat into a numpy array that owns its data.
template <typename T>
nb::ndarray<nb::numpy, T> mat_to_numpy(const cv::Mat& m) {
    const size_t count = m.total() * m.channels();
    auto* data = new T[count];
    std::memcpy(data, m.data, count * sizeof(T));
    nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<T*>(p); });
    if (m.channels() == 1) return nb::ndarray<nb::numpy, T>(data, {size_t(m.rows), size_t(m.cols)}, owner);
    return nb::ndarray<nb::numpy, T>(data, {size_t(m.rows), size_t(m.cols), size_t(m.channels())}, owner);
}

nb::tuple poses_to_numpy(const std::vector<StampedPose>& poses) {
    const size_t n = poses.size();
    auto* stamps = new double[n];
    auto* mats = new double[n * 16];
    for (size_t i = 0; i < n; ++i) {
        stamps[i] = poses[i].timestamp;
        const Mat4 m = poses[i].T_w_c.matrix();
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) mats[i * 16 + r * 4 + c] = m(r, c);
    }
    nb::capsule own_stamps(stamps, [](void* p) noexcept { delete[] static_cast<double*>(p); });
    nb::capsule own_mats(mats, [](void* p) noexcept { delete[] static_cast<double*>(p); });
    return nb::make_tuple(nb::ndarray<nb::numpy, double>(stamps, {n}, own_stamps),
                          nb::ndarray<nb::numpy, double>(mats, {n, 4, 4}, own_mats));
}

nb::dict stats_to_dict(const RunStats& s) {
    nb::dict d;
    d["frames"] = s.frames;
    d["tracked"] = s.tracked;
    d["lost"] = s.lost;
    d["not_initialized"] = s.not_initialized;
    d["skipped"] = s.skipped;
    d["keyframes"] = s.keyframes;
    d["map_points"] = s.map_points;
    d["keyframes_created"] = s.keyframes_created;
    d["keyframes_culled"] = s.mapping.keyframes_culled;
    d["points_created"] = s.points_created;
    d["points_triangulated"] = s.mapping.points_triangulated;
    d["points_culled"] = s.mapping.points_culled;
    d["points_fused"] = s.mapping.points_fused;
    d["ba_outliers"] = s.mapping.ba_outliers;
    d["ba_interrupted"] = s.mapping.ba_interrupted;
    d["ba_skipped"] = s.mapping.ba_skipped;
    d["max_mapper_queue"] = s.max_queue;
    d["mapper_wait_timeouts"] = s.mapper_wait_timeouts;
    d["tracked_by_depth"] = s.tracked_by_depth;
    d["tracked_by_depth_on_keyframes"] = s.tracked_by_depth_on_keyframes;
    d["places_refused_by_depth"] = s.places_refused_by_depth;
    d["loops_refused_beyond_drift"] = s.loops_refused_beyond_drift;
    d["frames_refined"] = s.frames_refined;
    d["refinement_matches"] = s.refinement_matches;
    d["keyframes_labelled"] = s.keyframes_labelled;
    d["label_votes"] = s.label_votes;
    d["labelled_points"] = s.labelled_points;
    d["maps_created"] = s.maps_created;
    d["maps_merged"] = s.maps_merged;
    d["relocalisations"] = s.relocalisations;
    d["times_lost"] = s.times_lost;
    d["loops_closed"] = s.loops_closed;
    d["vocabulary"] = s.vocabulary;
    d["vocabulary_load_ms"] = s.vocabulary_load_ms;
    d["timings_ms"] = s.timings_ms;
    return d;
}

nb::dict map_info_to_dict(const MapFileInfo& info) {
    nb::dict d;
    d["version"] = info.version;
    d["vocabulary"] = info.vocabulary;
    d["camera"] = info.camera;
    d["keyframes"] = info.keyframes;
    d["points"] = info.points;
    d["bytes"] = info.bytes;
    return d;
}

std::vector<cv::Mat> orb_descriptors(const std::vector<std::string>& paths, const OrbConfig& config) {
    OrbExtractor extractor(config);
    std::vector<cv::Mat> out;
    for (const std::string& path : paths) {
        const cv::Mat gray = cv::imread(path, cv::IMREAD_GRAYSCALE);
        if (gray.empty()) throw InputError(path + ": not a readable image");
        std::vector<cv::KeyPoint> keypoints;
        cv::Mat descriptors;
        extractor.extract(gray, keypoints, descriptors);
        out.push_back(descriptors);
    }
    return out;
}

// C++ log lines wait here until Python drains them (after each tracked frame): calling into
// Python from the mapping thread would need the GIL while that thread may hold map locks.
struct LogBuffer {
    std::mutex mutex;
    std::deque<std::pair<int, std::string>> lines;
    size_t dropped = 0;
    static constexpr size_t kMaxLines = 10000;
};
LogBuffer& log_buffer() {
    static LogBuffer buffer;
    return buffer;
}

nb::dict points_to_dict(const std::vector<PointSnapshot>& points) {
    const size_t n = points.size();
    auto* xyz = new double[n * 3];
    auto* labels = new uint8_t[n];
    auto* votes = new float[n];
    auto* share = new float[n];
    auto* map_ids = new uint32_t[n];
    auto* ids = new uint64_t[n];
    auto* observations = new int32_t[n];
    for (size_t i = 0; i < n; ++i) {
        for (int k = 0; k < 3; ++k) xyz[i * 3 + k] = points[i].p_w[k];
        labels[i] = points[i].label;
        votes[i] = points[i].votes;
        share[i] = points[i].share;
        map_ids[i] = points[i].map_id;
        ids[i] = points[i].id;
        observations[i] = points[i].observations;
    }
    auto own = [](auto* p) {
        using T = std::remove_pointer_t<decltype(p)>;
        return nb::capsule(p, [](void* q) noexcept { delete[] static_cast<T*>(q); });
    };
    nb::dict d;
    d["id"] = nb::ndarray<nb::numpy, uint64_t>(ids, {n}, own(ids));
    d["xyz"] = nb::ndarray<nb::numpy, double>(xyz, {n, 3}, own(xyz));
    d["label"] = nb::ndarray<nb::numpy, uint8_t>(labels, {n}, own(labels));
    d["votes"] = nb::ndarray<nb::numpy, float>(votes, {n}, own(votes));
    d["share"] = nb::ndarray<nb::numpy, float>(share, {n}, own(share));
    d["map_id"] = nb::ndarray<nb::numpy, uint32_t>(map_ids, {n}, own(map_ids));
    d["observations"] = nb::ndarray<nb::numpy, int32_t>(observations, {n}, own(observations));
    return d;
}

using Points = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;

std::vector<Vec3> to_points(const Points& a) {
    std::vector<Vec3> out(a.shape(0));
    for (size_t i = 0; i < out.size(); ++i) out[i] = Vec3(a(i, 0), a(i, 1), a(i, 2));
    return out;
}

}  // namespace

NB_MODULE(_core, m) {
    m.doc() = "semnav compiled core: RGB-D tracking, ORB features, maps";
    nb::exception<InputError>(m, "InputError", PyExc_ValueError);

    m.def("set_log_level", [](int level) { set_log_level(static_cast<LogLevel>(level)); }, "level"_a,
          "0 debug, 1 info, 2 warning, 3 error");
    set_log_sink([](LogLevel level, const std::string& message) {
        LogBuffer& b = log_buffer();
        std::lock_guard<std::mutex> lock(b.mutex);
        if (b.lines.size() >= LogBuffer::kMaxLines) {
            b.lines.pop_front();
            ++b.dropped;
        }
        b.lines.emplace_back(static_cast<int>(level), message);
    });
    m.def("drain_log", []() {
        LogBuffer& b = log_buffer();
        std::lock_guard<std::mutex> lock(b.mutex);
        std::vector<std::pair<int, std::string>> out(b.lines.begin(), b.lines.end());
        if (b.dropped) out.emplace_back(2, std::to_string(b.dropped) + " earlier log lines were dropped");
        b.lines.clear();
        b.dropped = 0;
        return out;
    }, "C++ log lines (level, message) since the last call; semnav.System forwards them to logging.");

    m.def("read_rgb", [](const std::string& path) {
        const cv::Mat rgb = without_gil([&] { return read_rgb(path); });
        return mat_to_numpy<uint8_t>(rgb);
    }, "path"_a, "Reads a colour image as HxWx3 uint8 RGB; raises InputError naming the file.");
    m.def("read_depth_raw", [](const std::string& path) -> nb::object {
        const cv::Mat depth = without_gil([&] { return read_depth_raw(path); });
        if (depth.type() == CV_16UC1) return nb::cast(mat_to_numpy<uint16_t>(depth));
        return nb::cast(mat_to_numpy<float>(depth));
    }, "path"_a, "Reads a depth image as stored (uint16 or float32); raises InputError naming the file.");

    nb::class_<PinholeCamera>(m, "PinholeCamera")
        .def(nb::init<>())
        .def_rw("width", &PinholeCamera::width)
        .def_rw("height", &PinholeCamera::height)
        .def_rw("fx", &PinholeCamera::fx)
        .def_rw("fy", &PinholeCamera::fy)
        .def_rw("cx", &PinholeCamera::cx)
        .def_rw("cy", &PinholeCamera::cy)
        .def_rw("distortion", &PinholeCamera::distortion)
        .def_rw("baseline", &PinholeCamera::baseline)
        .def_rw("depth_noise", &PinholeCamera::depth_noise)
        .def_rw("depth_spread_noise", &PinholeCamera::depth_spread_noise)
        .def("validate", &PinholeCamera::validate)
        .def("project", [](const PinholeCamera& c, double x, double y, double z) {
            const Vec2 uv = c.project(Vec3(x, y, z));
            return std::array<double, 2>{uv.x(), uv.y()};
        }, "x"_a, "y"_a, "z"_a);

    nb::class_<OrbConfig>(m, "OrbConfig")
        .def(nb::init<>())
        .def_rw("num_features", &OrbConfig::num_features)
        .def_rw("num_levels", &OrbConfig::num_levels)
        .def_rw("scale_factor", &OrbConfig::scale_factor)
        .def_rw("fast_threshold", &OrbConfig::fast_threshold)
        .def_rw("fast_min_threshold", &OrbConfig::fast_min_threshold);

    nb::class_<DepthConfig>(m, "DepthConfig")
        .def(nb::init<>())
        .def_rw("min_depth", &DepthConfig::min_depth)
        .def_rw("max_depth", &DepthConfig::max_depth)
        .def_rw("edge_tolerance", &DepthConfig::edge_tolerance)
        .def_rw("border_fraction", &DepthConfig::border_fraction);

    nb::class_<TrackingConfig>(m, "TrackingConfig")
        .def(nb::init<>())
        .def_rw("min_init_features", &TrackingConfig::min_init_features)
        .def_rw("min_inliers", &TrackingConfig::min_inliers)
        .def_rw("min_inliers_after_relocal", &TrackingConfig::min_inliers_after_relocal)
        .def_rw("close_depth_factor", &TrackingConfig::close_depth_factor)
        .def_rw("max_frames_between_keyframes", &TrackingConfig::max_frames_between_keyframes)
        .def_rw("keyframe_tracked_ratio", &TrackingConfig::keyframe_tracked_ratio)
        .def_rw("local_keyframes", &TrackingConfig::local_keyframes)
        .def_rw("projection_radius", &TrackingConfig::projection_radius)
        .def_rw("local_radius", &TrackingConfig::local_radius)
        .def_rw("relocalization_keyframes", &TrackingConfig::relocalization_keyframes)
        .def_rw("descriptor_ratio", &TrackingConfig::descriptor_ratio)
        .def_rw("descriptor_max_distance", &TrackingConfig::descriptor_max_distance)
        .def_rw("relocalization_candidates", &TrackingConfig::relocalization_candidates)
        .def_rw("new_map_after_s", &TrackingConfig::new_map_after_s)
        .def_rw("new_map_after_frames", &TrackingConfig::new_map_after_frames)
        .def_rw("depth_tracking_max_s", &TrackingConfig::depth_tracking_max_s)
        .def_rw("depth_min_overlap", &TrackingConfig::depth_min_overlap)
        .def_rw("depth_max_rmse", &TrackingConfig::depth_max_rmse)
        .def_rw("depth_min_constraint", &TrackingConfig::depth_min_constraint)
        .def_rw("seed", &TrackingConfig::seed);

    nb::class_<MappingConfig>(m, "MappingConfig")
        .def(nb::init<>())
        .def_rw("local_ba", &MappingConfig::local_ba)
        .def_rw("final_global_ba", &MappingConfig::final_global_ba)
        .def_rw("refine_frames", &MappingConfig::refine_frames)
        .def_rw("refine_max_matches", &MappingConfig::refine_max_matches)
        .def_rw("refine_min_inliers", &MappingConfig::refine_min_inliers)
        .def_rw("ba_extra_keyframes", &MappingConfig::ba_extra_keyframes)
        .def_rw("triangulation_neighbours", &MappingConfig::triangulation_neighbours)
        .def_rw("min_found_ratio", &MappingConfig::min_found_ratio)
        .def_rw("min_observations", &MappingConfig::min_observations)
        .def_rw("redundant_ratio", &MappingConfig::redundant_ratio)
        .def_rw("close_depth", &MappingConfig::close_depth)
        .def_rw("wait_for_mapper_gap_s", &MappingConfig::wait_for_mapper_gap_s)
        .def_rw("wait_for_mapper_max_s", &MappingConfig::wait_for_mapper_max_s);

    nb::class_<LabelFusionConfig>(m, "LabelFusionConfig")
        .def(nb::init<>())
        .def_rw("min_votes", &LabelFusionConfig::min_votes)
        .def_rw("min_ratio", &LabelFusionConfig::min_ratio)
        .def_rw("min_confidence", &LabelFusionConfig::min_confidence)
        .def_rw("confidence_weighted", &LabelFusionConfig::confidence_weighted);

    nb::class_<PlaceConfig>(m, "PlaceConfig")
        .def(nb::init<>())
        .def_rw("merge", &PlaceConfig::merge)
        .def_rw("loop_closing", &PlaceConfig::loop_closing)
        .def_rw("merge_candidates", &PlaceConfig::merge_candidates)
        .def_rw("merge_min_inliers", &PlaceConfig::merge_min_inliers);

    nb::class_<Vocabulary>(m, "Vocabulary")
        .def_static("load", [](const std::string& path) {
            nb::gil_scoped_release release;
            return Vocabulary::load(path);
        }, "path"_a, "Reads a vocabulary file; raises ValueError naming the problem.")
        .def_static("train", [](const std::vector<std::string>& images, const OrbConfig& orb, int branching, int depth,
                                int iterations, uint32_t seed) {
            nb::gil_scoped_release release;
            Vocabulary::TrainOptions options;
            options.branching = branching;
            options.depth = depth;
            options.iterations = iterations;
            options.seed = seed;
            return Vocabulary::train(orb_descriptors(images, orb), options);
        }, "images"_a, "orb"_a, "branching"_a = 10, "depth"_a = 5, "iterations"_a = 10, "seed"_a = 1,
           "Trains on the ORB descriptors of image files (k-majority tree, idf weights).")
        .def("save", [](const Vocabulary& v, const std::string& path) {
            nb::gil_scoped_release release;
            v.save(path);
        }, "path"_a)
        .def_prop_ro("num_words", &Vocabulary::num_words)
        .def_prop_ro("branching", &Vocabulary::branching)
        .def_prop_ro("depth", &Vocabulary::depth)
        .def_prop_ro("fingerprint", &Vocabulary::fingerprint)
        .def("image_bow", [](const Vocabulary& v, const std::string& path, const OrbConfig& orb) {
            const BowVector bow = without_gil([&] {
                BowVector words;
                v.transform(orb_descriptors({path}, orb).front(), words);
                return words;
            });
            std::map<uint32_t, float> out(bow.begin(), bow.end());
            return out;
        }, "path"_a, "orb"_a, "The BoW vector (word -> weight, L1 = 1) of an image file.");
    m.def("bow_score", [](const std::map<uint32_t, float>& a, const std::map<uint32_t, float>& b) {
        return bow_score(BowVector(a.begin(), a.end()), BowVector(b.begin(), b.end()));
    }, "a"_a, "b"_a, "L1 similarity of two BoW vectors, in [0, 1].");

    nb::class_<SystemConfig>(m, "SystemConfig")
        .def(nb::init<>())
        .def_rw("camera", &SystemConfig::camera)
        .def_rw("orb", &SystemConfig::orb)
        .def_rw("depth", &SystemConfig::depth)
        .def_rw("tracking", &SystemConfig::tracking)
        .def_rw("mapping", &SystemConfig::mapping)
        .def_rw("semantics", &SystemConfig::semantics)
        .def_rw("places", &SystemConfig::places)
        .def_rw("vocabulary", &SystemConfig::vocabulary)
        .def_rw("local_mapping", &SystemConfig::local_mapping)
        .def_rw("localization_only", &SystemConfig::localization_only)
        .def_rw("deterministic", &SystemConfig::deterministic)
        .def("validate", &SystemConfig::validate);

    nb::class_<TrackResult>(m, "TrackResult")
        .def_prop_ro("state", [](const TrackResult& r) { return std::string(to_string(r.state)); })
        .def_prop_ro("T_w_c", [](const TrackResult& r) { return to_numpy(r.T_w_c); }, nb::rv_policy::move)
        .def_ro("new_keyframe", &TrackResult::new_keyframe)
        .def_ro("inliers", &TrackResult::inliers)
        .def_ro("keyframe_id", &TrackResult::keyframe_id)
        .def_ro("reason", &TrackResult::reason)
        .def_ro("map_id", &TrackResult::map_id)
        .def_ro("new_map", &TrackResult::new_map)
        .def_ro("relocalized", &TrackResult::relocalized)
        .def_ro("by_depth", &TrackResult::by_depth)
        .def_ro("depth_on_keyframe", &TrackResult::depth_on_keyframe);

    nb::class_<System>(m, "System")
        .def(nb::init<const SystemConfig&>(), "config"_a)
        .def("track",
             [](System& s, double timestamp,
                nb::ndarray<const uint8_t, nb::ndim<3>, nb::c_contig, nb::device::cpu> rgb,
                nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu> depth) {
                 if (rgb.shape(2) != 3) throw InputError("rgb must have shape (H, W, 3)");
                 const cv::Mat rgb_mat(int(rgb.shape(0)), int(rgb.shape(1)), CV_8UC3, const_cast<uint8_t*>(rgb.data()));
                 const cv::Mat depth_mat(int(depth.shape(0)), int(depth.shape(1)), CV_32FC1, const_cast<float*>(depth.data()));
                 nb::gil_scoped_release release;
                 return s.track(timestamp, rgb_mat, depth_mat);
             },
             "timestamp"_a, "rgb"_a, "depth"_a,
             "Tracks one frame: rgb uint8 (H, W, 3), depth float32 metres (H, W).")
        .def("add_labels",
             [](System& s, uint64_t keyframe_id,
                nb::ndarray<const uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> labels,
                std::optional<nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>> confidence) {
                 const cv::Mat label_mat(int(labels.shape(0)), int(labels.shape(1)), CV_8UC1, const_cast<uint8_t*>(labels.data()));
                 cv::Mat confidence_mat;
                 if (confidence)
                     confidence_mat = cv::Mat(int(confidence->shape(0)), int(confidence->shape(1)), CV_32FC1,
                                              const_cast<float*>(confidence->data()));
                 nb::gil_scoped_release release;
                 return s.add_labels(keyframe_id, label_mat, confidence_mat);
             },
             "keyframe_id"_a, "labels"_a, "confidence"_a = nb::none(),
             "Label fusion for a keyframe: labels uint8 (H, W) (255 = none), confidence float32 "
             "(H, W) or None. False if the keyframe is gone.")
        .def("set_dynamic_classes", &System::set_dynamic_classes, "classes"_a,
             "Class ids that move; their labelled points are kept out of tracking and BA.")
        .def("map_points", [](const System& s) {
            return points_to_dict(without_gil([&] { return s.map_points(); }));
        }, "Map points: dict of id (N,), xyz (N, 3), label (N,) uint8 (255 = none), votes, share (the label's share of them), map_id, observations.")
        .def("skip_frame", &System::skip_frame, "timestamp"_a,
             "Counts a frame the source could not deliver.")
        .def("trajectory", [](const System& s, std::optional<uint32_t> map_id) {
            return poses_to_numpy(without_gil([&] { return s.trajectory(map_id); }));
        },
             "map_id"_a = nb::none(),
             "(timestamps (N,), T_w_c (N, 4, 4)) of the tracked frames posed in a map (default: the main map).")
        .def("keyframe_trajectory", [](const System& s, std::optional<uint32_t> map_id) {
            return poses_to_numpy(without_gil([&] { return s.keyframe_trajectory(map_id); }));
        }, "map_id"_a = nb::none())
        .def("main_map", &System::main_map, nb::call_guard<nb::gil_scoped_release>(),
             "The map with most tracked frames.")
        .def("maps", [](const System& s) {
            nb::list out;
            for (const MapSummary& m : without_gil([&] { return s.maps(); })) {
                nb::dict d;
                d["id"] = m.id;
                d["keyframes"] = m.keyframes;
                d["frames"] = m.frames;
                out.append(d);
            }
            return out;
        }, "Maps of the atlas (main map first): dicts of id, keyframes, frames.")
        .def("events", [](const System& s) {
            nb::list out;
            for (const SystemEvent& e : s.events()) {
                nb::dict d;
                d["kind"] = to_string(e.kind);
                d["timestamp"] = e.timestamp;
                d["frame"] = e.frame_id;
                d["map"] = e.map_id;
                if (e.kind == SystemEvent::Kind::MapsMerged) d["merged_map"] = e.other_map;
                if (!e.detail.empty()) d["detail"] = e.detail;
                out.append(d);
            }
            return out;
        }, "Tracking and atlas events in order: dicts of kind, timestamp, frame, map, ...")
        .def("frame_states", [](const System& s) {
            std::vector<std::string> out;
            for (TrackingState state : without_gil([&] { return s.frame_states(); }))
                out.emplace_back(to_string(state));
            return out;
        })
        .def("save_trajectory", [](const System& s, const std::string& path, std::optional<uint32_t> map_id) {
            write_tum_trajectory(path, s.trajectory(map_id));
        }, nb::call_guard<nb::gil_scoped_release>(), "path"_a, "map_id"_a = nb::none())
        .def("save_keyframe_trajectory", [](const System& s, const std::string& path) {
            write_tum_trajectory(path, s.keyframe_trajectory());
        }, nb::call_guard<nb::gil_scoped_release>(), "path"_a)
        .def("finish", &System::finish, nb::call_guard<nb::gil_scoped_release>(),
             "Waits until local mapping has processed every queued keyframe.")
        .def("stats",
             [](const System& s) {
                 // It waits for the map lock (held through the frame refinement and by the
                 // mapper's write-backs) and copies every map point.
                 return stats_to_dict(without_gil([&] { return s.stats(); }));
             })
        .def("save_map", [](const System& s, const std::string& path) {
            const MapFileInfo info = without_gil([&] { return s.save_map(path); });
            return map_info_to_dict(info);
        }, "path"_a, "Saves the atlas atomically (call finish first); returns its header.")
        .def("load_map", [](System& s, const std::string& path) {
            const MapFileInfo info = without_gil([&] { return s.load_map(path); });
            return map_info_to_dict(info);
        }, "path"_a, "Loads a saved atlas before the first frame; raises ValueError naming the problem.");
    m.def("read_map_info", [](const std::string& path) { return map_info_to_dict(read_map_info(path)); }, "path"_a);

    nb::class_<FloorFitConfig>(m, "FloorFitConfig")
        .def(nb::init<>())
        .def_rw("max_tilt_deg", &FloorFitConfig::max_tilt_deg)
        .def_rw("inlier_distance", &FloorFitConfig::inlier_distance)
        .def_rw("iterations", &FloorFitConfig::iterations)
        .def_rw("min_inlier_share", &FloorFitConfig::min_inlier_share)
        .def_rw("level_tolerance_deg", &FloorFitConfig::level_tolerance_deg)
        .def_rw("level_gap_m", &FloorFitConfig::level_gap_m)
        .def_rw("min_camera_height", &FloorFitConfig::min_camera_height)
        .def_rw("max_camera_height", &FloorFitConfig::max_camera_height)
        .def_rw("seed", &FloorFitConfig::seed);
    m.def("fit_floor", [](Points points, std::array<double, 3> up, std::array<double, 3> camera, const FloorFitConfig& config)
              -> std::optional<std::pair<std::array<double, 3>, double>> {
        const std::vector<Vec3> p = to_points(points);
        const Vec3 up_w(up[0], up[1], up[2]), camera_w(camera[0], camera[1], camera[2]);
        const std::optional<Plane> plane = without_gil([&] { return fit_floor(p, up_w, camera_w, config); });
        if (!plane) return std::nullopt;
        return std::make_pair(std::array<double, 3>{plane->normal.x(), plane->normal.y(), plane->normal.z()}, plane->d);
    }, "points"_a, "up"_a, "camera"_a, "config"_a = FloorFitConfig(),
       "Floor plane (unit normal pointing up, d) with n.p + d = 0, or None.");

    nb::class_<NavigationConfig>(m, "NavigationConfig")
        .def(nb::init<>())
        .def_rw("voxel", &NavigationConfig::voxel)
        .def_rw("floor_tolerance", &NavigationConfig::floor_tolerance)
        .def_rw("drop", &NavigationConfig::drop)
        .def_rw("step_max", &NavigationConfig::step_max)
        .def_rw("body_height", &NavigationConfig::body_height)
        .def_rw("overhang_min", &NavigationConfig::overhang_min)
        .def_rw("wall_extent", &NavigationConfig::wall_extent)
        .def_rw("table_min", &NavigationConfig::table_min)
        .def_rw("table_max", &NavigationConfig::table_max)
        .def_rw("seat_min", &NavigationConfig::seat_min)
        .def_rw("seat_max", &NavigationConfig::seat_max)
        .def_rw("min_surface_area", &NavigationConfig::min_surface_area)
        .def_rw("min_obstacle_area", &NavigationConfig::min_obstacle_area)
        .def_rw("door_min", &NavigationConfig::door_min)
        .def_rw("door_max", &NavigationConfig::door_max)
        .def_rw("min_hits", &NavigationConfig::min_hits)
        .def_rw("riser_min", &NavigationConfig::riser_min)
        .def_rw("riser_max", &NavigationConfig::riser_max)
        .def_rw("tread_min", &NavigationConfig::tread_min)
        .def_rw("tread_max", &NavigationConfig::tread_max)
        .def_rw("stair_min_risers", &NavigationConfig::stair_min_risers)
        .def_rw("stair_gap", &NavigationConfig::stair_gap)
        .def("validate", &NavigationConfig::validate);
    m.attr("NAV_CLASSES") = std::vector<std::string>{"unknown", "floor", "wall", "obstacle", "overhang",
                                                     "drop-off", "step up", "above"};

    nb::class_<NavigationMap>(m, "NavigationMap")
        .def("__init__", [](NavigationMap* self, std::array<double, 3> normal, double d, const NavigationConfig& config) {
            new (self) NavigationMap(Plane{Vec3(normal[0], normal[1], normal[2]), d}, config);
        }, "normal"_a, "d"_a, "config"_a = NavigationConfig())
        .def("integrate", [](NavigationMap& map, Points points) {
            const std::vector<Vec3> p = to_points(points);
            nb::gil_scoped_release release;
            map.integrate(p);
        }, "points"_a, "Adds world points (N, 3) to the voxel grid.")
        .def("remove", [](NavigationMap& map, Points points) {
            const std::vector<Vec3> p = to_points(points);
            nb::gil_scoped_release release;
            map.remove(p);
        }, "points"_a, "Takes back world points (N, 3) integrated before, at the same coordinates.")
        .def_prop_ro("occupied", &NavigationMap::occupied, "Occupied voxels (any hits).")
        .def("voxels", [](const NavigationMap& map) {
            const std::vector<NavVoxel> voxels = without_gil([&] { return map.voxels(); });
            const size_t n = voxels.size();
            auto* xyz = new double[n * 3];
            auto* height = new double[n];
            auto* cls = new uint8_t[n];
            for (size_t i = 0; i < n; ++i) {
                for (int k = 0; k < 3; ++k) xyz[i * 3 + k] = voxels[i].centre_w[k];
                height[i] = voxels[i].height;
                cls[i] = static_cast<uint8_t>(voxels[i].cls);
            }
            nb::dict d;
            d["xyz"] = nb::ndarray<nb::numpy, double>(xyz, {n, 3}, nb::capsule(xyz, [](void* p) noexcept { delete[] static_cast<double*>(p); }));
            d["height"] = nb::ndarray<nb::numpy, double>(height, {n}, nb::capsule(height, [](void* p) noexcept { delete[] static_cast<double*>(p); }));
            d["cls"] = nb::ndarray<nb::numpy, uint8_t>(cls, {n}, nb::capsule(cls, [](void* p) noexcept { delete[] static_cast<uint8_t*>(p); }));
            return d;
        }, "Occupied voxels: xyz centres (N, 3), height above the floor, cls (index into NAV_CLASSES).")
        .def("objects", [](const NavigationMap& map) {
            const std::vector<NavObject> objects = without_gil([&] { return map.objects(); });
            nb::list out;
            for (const NavObject& o : objects) {
                nb::dict d;
                d["id"] = o.id;
                d["kind"] = o.kind;
                d["centroid"] = std::array<double, 3>{o.centroid_w.x(), o.centroid_w.y(), o.centroid_w.z()};
                d["extent"] = std::array<double, 3>{o.extent.x(), o.extent.y(), o.extent.z()};
                d["axis"] = std::array<double, 3>{o.axis_w.x(), o.axis_w.y(), o.axis_w.z()};
                d["top"] = o.top;
                d["bottom"] = o.bottom;
                d["cells"] = o.cells;
                d["steps"] = o.steps;
                out.append(d);
            }
            return out;
        }, "Objects from the geometry: dicts of id, kind, centroid, extent, axis, top, bottom, cells, steps (stairs: risers).")
        .def("classify_points", [](const NavigationMap& map, Points points) {
            const std::vector<Vec3> p = to_points(points);
            const std::vector<NavClass> classes = without_gil([&] { return map.classify_points(p); });
            auto* out = new uint8_t[classes.size()];
            for (size_t i = 0; i < classes.size(); ++i) out[i] = static_cast<uint8_t>(classes[i]);
            return nb::ndarray<nb::numpy, uint8_t>(out, {classes.size()}, nb::capsule(out, [](void* q) noexcept { delete[] static_cast<uint8_t*>(q); }));
        }, "points"_a, "Class (index into NAV_CLASSES) of the voxel of each world point (N, 3).")
        .def("to_floor", [](const NavigationMap& map, Points points) {
            const size_t n = points.shape(0);
            auto* out = new double[n * 3];
            for (size_t i = 0; i < n; ++i) {
                const Vec3 f = map.to_floor(Vec3(points(i, 0), points(i, 1), points(i, 2)));
                for (int k = 0; k < 3; ++k) out[i * 3 + k] = f[k];
            }
            return nb::ndarray<nb::numpy, double>(out, {n, 3}, nb::capsule(out, [](void* q) noexcept { delete[] static_cast<double*>(q); }));
        }, "points"_a, "Floor-frame coordinates (x, y along the floor, height above it) of world points (N, 3).");

    m.def("cluster_labelled_points", [](Points xyz, nb::ndarray<const uint8_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> labels,
                                        nb::ndarray<const float, nb::ndim<1>, nb::c_contig, nb::device::cpu> share,
                                        nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> observations,
                                        const std::vector<int>& object_classes, std::array<double, 3> up, double link, int min_points) {
        const size_t n = xyz.shape(0);
        if (labels.shape(0) != n || share.shape(0) != n || observations.shape(0) != n)
            throw InputError("cluster_labelled_points: xyz, label, share and observations differ in length");
        std::vector<LabelledPoint> points(n);
        for (size_t i = 0; i < n; ++i)
            points[i] = {Vec3(xyz(i, 0), xyz(i, 1), xyz(i, 2)), labels(i), share(i), observations(i)};
        std::array<bool, 256> is_object{};
        for (int c : object_classes)
            if (c >= 0 && c < 255) is_object[c] = true;
        LabelledObjectConfig config;
        config.link = link, config.min_points = min_points;
        const Vec3 up_w(up[0], up[1], up[2]);
        const std::vector<LabelledObject> objects =
            without_gil([&] { return cluster_labelled_points(points, is_object, up_w, config); });
        nb::list out;
        for (const LabelledObject& o : objects) {
            nb::dict d;
            d["label"] = o.label;
            d["centroid"] = std::array<double, 3>{o.centroid_w.x(), o.centroid_w.y(), o.centroid_w.z()};
            d["extent"] = std::array<double, 3>{o.extent.x(), o.extent.y(), o.extent.z()};
            d["axis"] = std::array<double, 3>{o.axis_w.x(), o.axis_w.y(), o.axis_w.z()};
            d["points"] = o.points;
            d["observations"] = o.observations;
            d["confidence"] = o.confidence;
            out.append(d);
        }
        return out;
    }, "xyz"_a, "label"_a, "share"_a, "observations"_a, "object_classes"_a, "up"_a, "link"_a = 0.3, "min_points"_a = 5,
       "Objects from labelled map points: same-class points of the object classes lying together (dicts of "
       "label, centroid, extent, axis, points, observations, confidence).");

    nb::class_<SemanticOctree>(m, "SemanticOctree")
        .def(nb::init<double, double>(), "resolution"_a = 0.05, "max_range"_a = 6.0)
        .def("insert", [](SemanticOctree& tree, std::array<double, 3> origin, Points points,
                          nb::ndarray<const uint8_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> classes) {
            const std::vector<Vec3> p = to_points(points);
            const std::vector<uint8_t> c(classes.data(), classes.data() + classes.shape(0));
            nb::gil_scoped_release release;
            tree.insert(Vec3(origin[0], origin[1], origin[2]), p, c);
        }, "origin"_a, "points"_a, "classes"_a,
           "One keyframe: camera position, world points (N, 3), a class per point (255: none).")
        .def("label_at", [](const SemanticOctree& t, std::array<double, 3> p) { return t.label_at(Vec3(p[0], p[1], p[2])); })
        .def("occupied_at", [](const SemanticOctree& t, std::array<double, 3> p) { return t.occupied_at(Vec3(p[0], p[1], p[2])); })
        .def("write", [](const SemanticOctree& t, const std::string& path, const std::vector<std::array<uint8_t, 3>>& palette) {
            nb::gil_scoped_release release;
            t.write(path, palette);
        }, "path"_a, "palette"_a, "Writes a ColorOcTree (.ot) coloured by class, atomically.")
        .def("stats", [](const SemanticOctree& t) {
            const OctreeStats s = t.stats();
            nb::dict d;
            d["scans"] = s.scans;
            d["points"] = s.points;
            d["occupied_leaves"] = s.occupied_leaves;
            d["labelled_voxels"] = s.labelled_voxels;
            d["memory_bytes"] = s.memory_bytes;
            d["insert_ms"] = s.insert_ms;
            return d;
        });
}
