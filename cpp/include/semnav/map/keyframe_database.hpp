#pragma once
#include <functional>
#include <memory>
#include <mutex>
#include <unordered_map>
#include <vector>

#include "semnav/features/vocabulary.hpp"
#include "semnav/map/keyframe.hpp"

namespace semnav {

/// Place recognition index: for each word, the keyframes whose image contains it (an
/// inverted file), so a query touches only keyframes that share words with it.
class KeyFrameDatabase {
public:
    struct Candidate {
        std::shared_ptr<KeyFrame> keyframe;
        double score = 0;        ///< BoW similarity with the query
        double group_score = 0;  ///< summed over the candidate's covisible group
    };

    void add(const std::shared_ptr<KeyFrame>& keyframe);
    void erase(const KeyFrame* keyframe);
    size_t size() const;

    /// Keyframes like `bow`, best first (ORB-SLAM's DetectRelocalizationCandidates): those
    /// sharing at least 80 % of the most words any keyframe shares, scored, then grouped
    /// with their 10 best covisible keyframes; groups within 75 % of the best group give
    /// their best keyframe. `accept` filters keyframes (another map, not a neighbour, ...);
    /// scores below `min_score` are dropped. The caller holds the map's lock shared (the
    /// covisibility graph is read).
    std::vector<Candidate> query(const BowVector& bow, const std::function<bool(const KeyFrame&)>& accept,
                                 double min_score = 0, size_t max_candidates = 10) const;

private:
    mutable std::mutex mutex_;
    std::unordered_map<uint32_t, std::vector<KeyFrame*>> index_;
    std::unordered_map<const KeyFrame*, std::weak_ptr<KeyFrame>> keyframes_;
};

}  // namespace semnav
