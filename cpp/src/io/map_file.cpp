#include "semnav/io/map_file.hpp"

#include <cmath>
#include <fstream>
#include <map>

#include "semnav/core/atomic_file.hpp"
#include "semnav/core/binary.hpp"
#include "semnav/core/error.hpp"

namespace semnav {
namespace {

constexpr char kMagic[8] = {'S', 'N', 'M', 'A', 'P', '\0', '\0', '\0'};
constexpr size_t kHeaderBytes = 8 + 4 + 4 + 8 + 8 + 8 + 8 + 8 + 8;
// Sanity bounds: a map of a long walk has thousands of keyframes, never millions.
constexpr uint64_t kMaxKeyframes = 1u << 20, kMaxPoints = 1u << 26;
constexpr uint32_t kMaxKeypoints = 1u << 16, kMaxObservations = 1u << 20;

void put_depth_surface(std::string& out, const PackedDepthSurface& surface) {
    put(out, static_cast<uint8_t>(!surface.empty()));
    if (surface.empty()) return;
    put(out, static_cast<int32_t>(surface.stride));
    put(out, static_cast<int32_t>(surface.cols));
    put(out, static_cast<int32_t>(surface.rows));
    for (uint16_t depth : surface.depths) put(out, depth);
}

// A keyframe's surface covers the camera's image on its stride's grid, or it is not kept.
PackedDepthSurface get_depth_surface(ByteReader& in, const PinholeCamera& camera, const std::string& what) {
    PackedDepthSurface surface;
    const uint8_t present = in.get<uint8_t>();
    if (present > 1) throw InputError(what + ": a keyframe's depth-surface flag is invalid");
    if (present == 0) return surface;
    surface.stride = in.get<int32_t>();
    surface.cols = in.get<int32_t>();
    surface.rows = in.get<int32_t>();
    const auto cells = [&surface](int pixels) { return (pixels + surface.stride - 1) / surface.stride; };
    if (surface.stride < 1 || surface.stride > 64 || surface.cols != cells(camera.width) ||
        surface.rows != cells(camera.height))
        throw InputError(what + ": a keyframe's depth surface does not fit the camera's image");
    surface.depths.resize(static_cast<size_t>(surface.cols) * surface.rows);
    for (uint16_t& depth : surface.depths) depth = in.get<uint16_t>();
    return surface;
}

void put_pose(std::string& out, const SE3& T) {
    const Mat4 m = T.matrix();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) put(out, m(r, c));
}

SE3 get_pose(ByteReader& in, const std::string& what) {
    Mat4 m = Mat4::Identity();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) m(r, c) = in.get<double>();
    if (!m.allFinite()) throw InputError(what + ": a pose is not finite");
    const Mat3 R = m.topLeftCorner<3, 3>();
    if ((R * R.transpose() - Mat3::Identity()).norm() > 1e-6) throw InputError(what + ": a pose is not a rotation");
    SE3 T;
    T.matrix() = m;
    return normalized(T);
}

struct Header {
    MapFileInfo info;
    uint64_t payload = 0, checksum = 0;
};

Header parse_header(const std::string& data, const std::string& what) {
    if (data.size() < kHeaderBytes || std::memcmp(data.data(), kMagic, 8) != 0)
        throw InputError(what + ": not a semnav map (no SNMAP header)");
    ByteReader in(data.data() + 8, kHeaderBytes - 8, what);
    Header h;
    h.info.version = in.get<uint32_t>();
    if (h.info.version < kOldestMapFormatVersion || h.info.version > kMapFormatVersion)
        throw InputError(what + ": map format version " + std::to_string(h.info.version) + ", this build reads versions " +
                         std::to_string(kOldestMapFormatVersion) + " to " + std::to_string(kMapFormatVersion));
    in.get<uint32_t>();  // flags, none yet
    h.info.vocabulary = in.get<uint64_t>();
    h.info.camera = in.get<uint64_t>();
    h.info.keyframes = in.get<uint64_t>();
    h.info.points = in.get<uint64_t>();
    h.payload = in.get<uint64_t>();
    h.checksum = in.get<uint64_t>();
    h.info.bytes = data.size();
    if (h.info.keyframes > kMaxKeyframes || h.info.points > kMaxPoints)
        throw InputError(what + ": implausible header (" + std::to_string(h.info.keyframes) + " keyframes, " +
                         std::to_string(h.info.points) + " points)");
    return h;
}

std::string read_all(const std::string& path, size_t limit) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError("map " + path + ": cannot open the file");
    std::string data;
    data.resize(limit);
    in.read(data.data(), static_cast<std::streamsize>(limit));
    data.resize(static_cast<size_t>(in.gcount()));
    return data;
}

}  // namespace

uint64_t camera_fingerprint(const PinholeCamera& camera, const OrbConfig& orb) {
    std::string bytes;
    put(bytes, camera.width);
    put(bytes, camera.height);
    for (double v : {camera.fx, camera.fy, camera.cx, camera.cy, camera.baseline}) put(bytes, v);
    for (double d : camera.distortion) put(bytes, d);
    put(bytes, orb.num_levels);
    put(bytes, orb.scale_factor);
    return fnv1a(bytes.data(), bytes.size());
}

MapFileInfo save_map(const Map& map, const std::string& path, uint64_t vocabulary_fingerprint, uint64_t camera,
                     uint32_t version) {
    if (version < kOldestMapFormatVersion || version > kMapFormatVersion)
        throw InputError("map format version " + std::to_string(version) + " cannot be written");
    std::string payload;
    const auto keyframes = map.keyframes();
    const auto points = map.points();
    put(payload, map.maps_created());
    uint64_t kept_keyframes = 0, kept_points = 0;
    std::string kf_bytes, point_bytes;
    for (const auto& kf : keyframes) {
        if (kf->is_bad()) continue;
        ++kept_keyframes;
        put(kf_bytes, kf->id());
        put(kf_bytes, kf->frame_id());
        put(kf_bytes, kf->timestamp());
        put(kf_bytes, kf->map_id());
        put(kf_bytes, static_cast<uint8_t>(kf->is_origin()));
        put_pose(kf_bytes, kf->T_c_w());
        const KeyFrame* parent = kf->parent();
        put(kf_bytes, parent && !parent->is_bad() ? static_cast<int64_t>(parent->id()) : int64_t{-1});
        const FrameFeatures& f = kf->features();
        put(kf_bytes, static_cast<uint32_t>(f.size()));
        const bool labelled = !kf->label_votes().empty();
        put(kf_bytes, static_cast<uint8_t>(labelled));
        for (size_t i = 0; i < f.size(); ++i) {
            const cv::KeyPoint& k = f.keypoints[i];
            for (float v : {k.pt.x, k.pt.y, k.size, k.angle, k.response}) put(kf_bytes, v);
            put(kf_bytes, static_cast<int32_t>(k.octave));
            put(kf_bytes, f.raw_pixels[i].x);
            put(kf_bytes, f.raw_pixels[i].y);
            put(kf_bytes, f.depth[i]);
            put(kf_bytes, f.u_right[i]);
            if (version >= 2) put(kf_bytes, i < f.depth_spread.size() ? f.depth_spread[i] : 0.0f);
            kf_bytes.append(reinterpret_cast<const char*>(f.descriptor(i)), 32);
            if (labelled) {
                const LabelVote vote = kf->label_vote(i);
                put(kf_bytes, vote.label);
                put(kf_bytes, vote.weight);
            }
        }
        if (version >= 3) put_depth_surface(kf_bytes, kf->depth_surface());
    }
    for (const auto& p : points) {
        if (p->is_bad()) continue;
        std::vector<std::pair<uint64_t, uint32_t>> observations;
        for (const auto& [kf, index] : p->observations())
            if (!kf->is_bad()) observations.emplace_back(kf->id(), static_cast<uint32_t>(index));
        if (observations.empty()) continue;
        ++kept_points;
        put(point_bytes, p->id());
        for (int k = 0; k < 3; ++k) put(point_bytes, p->position()[k]);
        put(point_bytes, p->first_keyframe_id());
        put(point_bytes, static_cast<int32_t>(p->found()));
        put(point_bytes, static_cast<int32_t>(p->visible()));
        put(point_bytes, static_cast<uint32_t>(observations.size()));
        for (const auto& [id, index] : observations) {
            put(point_bytes, id);
            put(point_bytes, index);
        }
    }
    payload += kf_bytes;
    payload += point_bytes;

    MapFileInfo info;
    info.version = version;
    info.vocabulary = vocabulary_fingerprint;
    info.camera = camera;
    info.keyframes = kept_keyframes;
    info.points = kept_points;
    std::string header(kMagic, 8);
    put(header, version);
    put(header, uint32_t{0});
    put(header, info.vocabulary);
    put(header, info.camera);
    put(header, info.keyframes);
    put(header, info.points);
    put(header, static_cast<uint64_t>(payload.size()));
    put(header, fnv1a(payload.data(), payload.size()));
    info.bytes = header.size() + payload.size();
    write_file_atomically(path, [&](std::ostream& out) {
        out.write(header.data(), static_cast<std::streamsize>(header.size()));
        out.write(payload.data(), static_cast<std::streamsize>(payload.size()));
    });
    return info;
}

MapFileInfo read_map_info(const std::string& path) {
    return parse_header(read_all(path, kHeaderBytes), "map " + path).info;
}

MapFileInfo load_map(Map& map, const std::string& path, const Vocabulary* vocabulary, uint64_t camera,
                     const PinholeCamera& pinhole, const ScalePyramid& pyramid) {
    const std::string what = "map " + path;
    std::ifstream file(path, std::ios::binary);
    if (!file) throw InputError(what + ": cannot open the file");
    const std::string data((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
    const Header h = parse_header(data, what);
    const uint64_t expected_vocabulary = vocabulary && !vocabulary->empty() ? vocabulary->fingerprint() : 0;
    if (h.info.vocabulary != expected_vocabulary)
        throw InputError(what + ": made with another vocabulary (fingerprint " + std::to_string(h.info.vocabulary) +
                         ", this run's " + std::to_string(expected_vocabulary) +
                         "); run with the vocabulary it was made with");
    if (h.info.camera != camera)
        throw InputError(what + ": made with another camera or ORB settings; its keypoints would mean other rays");
    if (data.size() - kHeaderBytes != h.payload)
        throw InputError(what + (data.size() - kHeaderBytes < h.payload ? ": truncated (the file ends early)"
                                                                        : ": trailing bytes after the payload"));
    if (fnv1a(data.data() + kHeaderBytes, h.payload) != h.checksum)
        throw InputError(what + ": checksum mismatch (the file is corrupted)");
    if (map.num_keyframes() != 0 || map.num_points() != 0) throw InputError(what + ": load into an empty map only");

    ByteReader in(data.data() + kHeaderBytes, h.payload, what);
    const uint32_t maps_created = in.get<uint32_t>();
    std::map<uint64_t, std::shared_ptr<KeyFrame>> keyframes;
    std::map<uint64_t, int64_t> parents;
    std::map<uint64_t, std::vector<LabelVote>> votes;
    for (uint64_t k = 0; k < h.info.keyframes; ++k) {
        const uint64_t id = in.get<uint64_t>(), frame_id = in.get<uint64_t>();
        const double timestamp = in.get<double>();
        const uint32_t map_id = in.get<uint32_t>();
        const bool origin = in.get<uint8_t>() != 0;
        const SE3 T_c_w = get_pose(in, what);
        parents[id] = in.get<int64_t>();
        const uint32_t n = in.get<uint32_t>();
        const bool labelled = in.get<uint8_t>() != 0;
        if (n > kMaxKeypoints || map_id >= maps_created || keyframes.count(id) || !std::isfinite(timestamp))
            throw InputError(what + ": keyframe record " + std::to_string(k) + " is invalid");
        auto f = std::make_shared<FrameFeatures>();
        f->keypoints.resize(n);
        f->raw_pixels.resize(n);
        f->depth.resize(n);
        f->u_right.resize(n);
        f->depth_spread.assign(n, 0.0f);
        f->descriptors.create(static_cast<int>(n), 32, CV_8U);
        std::vector<LabelVote> kf_votes(labelled ? n : 0);
        for (uint32_t i = 0; i < n; ++i) {
            cv::KeyPoint& kp = f->keypoints[i];
            kp.pt.x = in.get<float>();
            kp.pt.y = in.get<float>();
            kp.size = in.get<float>();
            kp.angle = in.get<float>();
            kp.response = in.get<float>();
            kp.octave = in.get<int32_t>();
            f->raw_pixels[i].x = in.get<float>();
            f->raw_pixels[i].y = in.get<float>();
            f->depth[i] = in.get<float>();
            f->u_right[i] = in.get<float>();
            if (h.info.version >= 2) f->depth_spread[i] = in.get<float>();
            in.bytes(f->descriptors.ptr<uint8_t>(static_cast<int>(i)), 32);
            if (labelled) {
                kf_votes[i].label = in.get<uint8_t>();
                kf_votes[i].weight = in.get<float>();
            }
            if (kp.octave < 0 || kp.octave >= static_cast<int>(pyramid.scale.size()) || !std::isfinite(kp.pt.x) ||
                !std::isfinite(kp.pt.y) || !std::isfinite(f->depth[i]) || f->depth[i] < 0 ||
                !std::isfinite(f->u_right[i]) || !std::isfinite(kp.angle) || !std::isfinite(f->depth_spread[i]) ||
                f->depth_spread[i] < 0)
                throw InputError(what + ": keypoint " + std::to_string(i) + " of keyframe " + std::to_string(id) +
                                 " is invalid");
        }
        f->assign_grid(pinhole);
        auto kf = std::make_shared<KeyFrame>(id, frame_id, timestamp, T_c_w, f, map_id);
        if (origin) kf->set_origin();
        if (h.info.version >= 3) kf->set_depth_surface(get_depth_surface(in, pinhole, what));
        if (vocabulary && !vocabulary->empty()) {
            BowVector bow;
            FeatureVector direct;
            vocabulary->transform(f->descriptors, bow, &direct, kBowLevelsUp);
            kf->set_bow(std::move(bow), std::move(direct));
        }
        if (labelled) kf->set_label_votes(std::move(kf_votes));
        keyframes[id] = kf;
    }
    std::vector<std::shared_ptr<MapPoint>> points;
    for (uint64_t k = 0; k < h.info.points; ++k) {
        const uint64_t id = in.get<uint64_t>();
        Vec3 p;
        for (int c = 0; c < 3; ++c) p[c] = in.get<double>();
        const uint64_t first_keyframe = in.get<uint64_t>();
        const int32_t found = in.get<int32_t>(), visible = in.get<int32_t>();
        const uint32_t n = in.get<uint32_t>();
        if (!p.allFinite() || n == 0 || n > kMaxObservations || found < 0 || visible < 0)
            throw InputError(what + ": point record " + std::to_string(k) + " is invalid");
        std::vector<std::pair<KeyFrame*, uint32_t>> observations;
        for (uint32_t o = 0; o < n; ++o) {
            const uint64_t kf_id = in.get<uint64_t>();
            const uint32_t index = in.get<uint32_t>();
            const auto it = keyframes.find(kf_id);
            if (it == keyframes.end() || index >= it->second->features().size() || it->second->point(index))
                throw InputError(what + ": point " + std::to_string(id) + " has an invalid observation");
            observations.emplace_back(it->second.get(), index);
        }
        // The creating keyframe first, as MapPoint expects; it need not have survived culling.
        auto first = std::find_if(observations.begin(), observations.end(),
                                  [&](const auto& o) { return o.first->id() == first_keyframe; });
        if (first == observations.end()) first = observations.begin();
        std::iter_swap(observations.begin(), first);
        auto point = std::make_shared<MapPoint>(id, p, observations[0].first, observations[0].second, pyramid);
        observations[0].first->set_point(observations[0].second, point);
        for (size_t o = 1; o < observations.size(); ++o) {
            auto [kf, index] = observations[o];
            if (point->observed_by(kf)) throw InputError(what + ": point " + std::to_string(id) + " is observed twice");
            point->add_observation(kf, index);
            kf->set_point(index, point);
        }
        for (const auto& [kf, index] : observations) {
            const LabelVote vote = kf->label_vote(index);
            if (vote.label != kUnclassified && vote.weight > 0) point->labels().add(vote.label, vote.weight);
        }
        point->increase_found(std::max(0, found - 1));
        point->increase_visible(std::max(0, visible - 1));
        point->update_descriptor();
        point->update_normal_and_depth(pyramid);
        points.push_back(point);
    }
    if (in.left() != 0) throw InputError(what + ": the payload has bytes no record accounts for");

    for (const auto& [id, kf] : keyframes) map.restore(kf);
    for (const auto& point : points) map.restore(point);
    map.restore_map_ids(maps_created);
    for (const auto& [id, kf] : keyframes) {
        const int64_t parent = parents[id];
        const auto it = parent >= 0 ? keyframes.find(static_cast<uint64_t>(parent)) : keyframes.end();
        if (it != keyframes.end() && it->second->id() < id) kf->set_parent(it->second);
    }
    for (const auto& [id, kf] : keyframes) kf->update_connections();
    for (const auto& [id, kf] : keyframes) map.places().add(kf);
    return h.info;
}

}  // namespace semnav
