#pragma once
#include <cstdint>
#include <string>

#include "semnav/camera/pinhole_camera.hpp"
#include "semnav/features/orb_config.hpp"
#include "semnav/features/vocabulary.hpp"
#include "semnav/map/map.hpp"

namespace semnav {

/// What a map file says about itself (its header).
struct MapFileInfo {
    uint32_t version = 0;
    uint64_t vocabulary = 0;  ///< fingerprint of the vocabulary the map was made with (0: none)
    uint64_t camera = 0;      ///< fingerprint of camera + ORB settings (see camera_fingerprint)
    uint64_t keyframes = 0, points = 0, bytes = 0;
};

/// Changes whenever a saved map's pixels, depths or pyramid levels would mean something else.
uint64_t camera_fingerprint(const PinholeCamera& camera, const OrbConfig& orb);

/// 2: keypoints carry their depth spread (version 1 maps are read with none).
/// 3: keyframes carry their packed depth surface, for tracking by depth in a loaded map
///    (maps of versions 1 and 2 are read without).
constexpr uint32_t kMapFormatVersion = 3;
constexpr uint32_t kOldestMapFormatVersion = 1;

/// Writes every good keyframe (features, pose, map, parent, label votes, packed depth surface)
/// and point (position, observations, counters) of `map`: a header with magic, version,
/// fingerprints, counts, payload size and checksum, then the payload. Atomic: a temporary
/// file, fsync, rename, so a save killed midway leaves the previous file as it was. The caller holds the map's lock
/// shared. Returns the header written. `version`: an older format (for tests of reading
/// maps saved by earlier builds).
MapFileInfo save_map(const Map& map, const std::string& path, uint64_t vocabulary_fingerprint,
                     uint64_t camera_fingerprint, uint32_t version = kMapFormatVersion);

/// Reads the header only (cheap; for refusing a file before loading it).
MapFileInfo read_map_info(const std::string& path);

/// Loads a saved map into the empty `map`: keyframes with their features (grid rebuilt),
/// points with observations, covisibility and the spanning tree rebuilt, BoW vectors from
/// `vocabulary` and the keyframes put in the place index. Refuses (InputError naming the
/// file and the reason) a file that is not a map, of another version, made with another
/// vocabulary or camera, truncated, or corrupted.
MapFileInfo load_map(Map& map, const std::string& path, const Vocabulary* vocabulary, uint64_t camera_fingerprint,
                     const PinholeCamera& camera, const ScalePyramid& pyramid);

}  // namespace semnav
